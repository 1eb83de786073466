"""The coordination decider (model §4) on hand-made candidates and intervals."""

from __future__ import annotations

import math

import naive
import numpy as np
import pytest

from uavplan import coordination as C
from uavplan.coordination import Option, crossings, decide, intersect, shared_nodes, union

SPEEDS = (200.0, 300.0)


def opt(nodes, cost, length_km, flyable=True):
    return Option(np.asarray(nodes, dtype=np.int64), cost, length_km,
                  flyable_below_mps=math.inf if flyable else 0.0)


def run(options, offsets=None, allow_hold=True, eta="cheapest", radius_km=0.5):
    n = len(options)
    return decide(
        options, [SPEEDS] * n, [radius_km] * n, offsets or [0.0] * n,
        [int(o[0].nodes[0]) if o else -1 for o in options],
        [int(o[0].nodes[-1]) if o else -1 for o in options],
        allow_hold=allow_hold, eta=eta,
    )


def test_union_and_intersect():
    assert union([(3, 4), (1, 2), (2, 2.5), (5, 6)]) == [(1, 2.5), (3, 4), (5, 6)]
    assert union([]) == []
    assert intersect([(1, 3), (5, 8)], [(2, 6)]) == [(2, 3), (5, 6)]
    assert intersect([(1, 2)], [(2, 3)]) == [(2, 2)]  # closed intervals touch
    assert intersect([(1, 2)], [(2.5, 3)]) == []


def test_eta_is_the_earliest_common_time_and_speeds_fit_it():
    # windows (Eq. 4): 30 km -> [100, 150] s, 45 km -> [150, 225] s; S = {150}
    d = run([[opt([0, 1, 2], 10.0, 30.0)], [opt([10, 11, 12], 10.0, 45.0)]])
    assert d.status == "ok"
    assert d.eta_s == pytest.approx(150.0)
    assert d.speed_mps == pytest.approx([200.0, 300.0])
    assert d.windows == [[(100.0, 150.0)], [(150.0, 225.0)]]
    assert d.common == [(150.0, 150.0)]


def test_window_of_a_uav_is_the_union_of_its_candidates():
    d = run([[opt([0, 1, 2], 10.0, 30.0), opt([0, 3, 2], 12.0, 50.0)],
             [opt([10, 11, 12], 10.0, 36.0)]])
    lo, hi = d.windows[0][1]
    assert d.windows[0][0] == (100.0, 150.0)
    assert (lo, hi) == pytest.approx((50000 / 300, 250.0))
    assert d.common == [(120.0, 150.0), (lo, 180.0)]


@pytest.fixture
def two_rules():
    # UAV 0: A (cost 10, [100, 150] s) or B (cost 12, [66.7, 100] s); UAV 1: C ([80, 120] s)
    return [[opt([0, 1, 2], 10.0, 30.0), opt([0, 3, 2], 12.0, 20.0)],
            [opt([10, 11, 12], 10.0, 24.0)]]


def test_earliest_rule_takes_min_s(two_rules):
    d = run(two_rules, eta="earliest")
    assert d.eta_s == pytest.approx(80.0)  # min S = min([66.7, 150] & [80, 120])
    assert d.choice == [1, 0]
    assert d.speed_mps == pytest.approx([250.0, 300.0])


def test_cheapest_rule_puts_team_cost_first(two_rules):
    d = run(two_rules, eta="cheapest")
    assert d.choice == [0, 0]
    assert d.eta_s == pytest.approx(100.0)  # the earliest time A and C can both make
    assert d.speed_mps == pytest.approx([300.0, 240.0])


def test_offsets_shift_the_windows():
    # UAV 0 starts its path 10 s into the mission: 30 km -> [110, 160] s
    d = run([[opt([0, 1, 2], 10.0, 30.0)], [opt([10, 11, 12], 10.0, 45.0)]],
            offsets=[10.0, 0.0], eta="earliest")
    assert d.eta_s == pytest.approx(150.0)
    assert d.speed_mps[0] * (d.eta_s - 10.0) == pytest.approx(30_000.0)
    assert d.speed_mps[1] * d.eta_s == pytest.approx(45_000.0)


def _disjoint():
    # 30 km -> [100, 150] s and 60 km -> [200, 300] s: S is empty
    return [[opt([0, 1, 2], 10.0, 30.0)], [opt([10, 11, 12], 20.0, 60.0)]]


def test_empty_s_without_holds_is_reported():
    d = run(_disjoint(), allow_hold=False)
    assert d.status == "no_simultaneous_arrival"
    assert d.eta_s is None
    assert d.common == []
    assert d.windows == [[(100.0, 150.0)], [(200.0, 300.0)]]
    # still flyable: each UAV at the end of its window nearest the other's (150 s, 200 s)
    arrivals = [L * 1000.0 / v for L, v in zip((30.0, 60.0), d.speed_mps, strict=True)]
    assert arrivals == pytest.approx([150.0, 200.0])


@pytest.mark.parametrize("eta", ["cheapest", "earliest"])
@pytest.mark.parametrize("offsets", [[0.0, 0.0], [25.0, 5.0]])
def test_empty_s_with_holds_is_exactly_simultaneous(eta, offsets):
    lengths = [30.0, 60.0]
    radius = 0.5
    d = run(_disjoint(), offsets=offsets, eta=eta, radius_km=radius)
    assert d.status == "hold"
    t = d.eta_s
    assert t is not None
    assert d.hold[1] is None  # the long path flies direct
    loops, r = d.hold[0]
    assert isinstance(loops, int) and loops >= 1 and r >= radius - 1e-12
    for i in range(2):
        v = d.speed_mps[i]
        assert SPEEDS[0] - 1e-9 <= v <= SPEEDS[1] + 1e-9
        flown_km = lengths[i] + (2 * math.pi * r * loops if d.hold[i] else 0.0)
        assert v * (t - offsets[i]) == pytest.approx(flown_km * 1000.0, rel=1e-12)


@pytest.mark.parametrize("eta", ["cheapest", "earliest"])
def test_conflict_free_set_beats_a_cheaper_conflicting_one(eta):
    # UAV 0's cheap path A shares node 5 with UAV 1's only path; B goes round it
    options = [[opt([0, 5, 2], 10.0, 30.0), opt([0, 1, 2], 11.0, 30.0)],
               [opt([10, 5, 12], 10.0, 30.0)]]
    d = run(options, eta=eta)
    assert d.choice == [1, 0]
    assert d.conflicts == []


@pytest.mark.parametrize("eta", ["cheapest", "earliest"])
def test_an_unflyable_candidate_is_chosen_only_when_no_flyable_set_exists(eta):
    # UAV 0: A is cheap and shares no node, but cannot be flown; B shares node 11 with C
    a, b = opt([0, 1, 2], 10.0, 30.0, flyable=False), opt([0, 11, 2], 12.0, 30.0)
    c = opt([10, 11, 12], 10.0, 30.0)
    d = run([[a, b], [c]], eta=eta)
    assert d.choice == [1, 0] and d.conflicts == [(0, 1, 1)]
    assert [x.speed_mps for x in d.timing] == d.speed_mps
    # nothing flyable for UAV 0: the rest of the objective decides, as without the flag
    a2 = opt([0, 11, 2], 12.0, 30.0, flyable=False)
    assert run([[a, a2], [c]], eta=eta).choice == run([[opt([0, 1, 2], 10.0, 30.0),
                                                      opt([0, 11, 2], 12.0, 30.0)], [c]],
                                                     eta=eta).choice == [0, 0]


def test_unavoidable_conflict_names_the_pair():
    d = run([[opt([0, 5, 2], 10.0, 30.0)], [opt([10, 5, 12], 10.0, 30.0)],
             [opt([20, 21, 22], 10.0, 30.0)]])
    assert d.conflicts == [(0, 1, 1)]
    assert d.eta_s == pytest.approx(100.0)


def test_a_common_start_and_target_are_no_conflict():
    d = run([[opt([0, 1, 2], 10.0, 30.0)], [opt([0, 3, 2], 10.0, 30.0)]])
    assert d.conflicts == []


def test_a_uav_without_candidates_is_set_aside():
    d = run([[opt([0, 1, 2], 10.0, 30.0)], [], [opt([10, 11, 12], 10.0, 45.0)]])
    assert d.choice == [0, None, 0]
    assert d.eta_s == pytest.approx(150.0)
    assert d.speed_mps[1] is None
    assert [d.speed_mps[0], d.speed_mps[2]] == pytest.approx([200.0, 300.0])


def test_shared_nodes_and_crossings():
    nx = 10
    assert shared_nodes(np.array([0, 1, 2, 3]), np.array([9, 1, 2, 8])) == 2
    assert shared_nodes(np.array([0, 1, 2, 3]), np.array([9, 2, 1, 3])) == 2  # common target
    assert shared_nodes(np.array([0, 1, 2, 3]), np.array([0, 1, 5, 6])) == 1  # common start
    assert shared_nodes(np.array([0, 1, 2, 3]), np.array([3, 5, 0])) == 2  # ends swapped
    # (0,0)->(1,1) and (1,0)->(0,1) cross in the middle of the square
    assert crossings(np.array([0, 11]), np.array([1, 10]), nx) == 1
    assert crossings(np.array([0, 11]), np.array([10, 1]), nx) == 1
    # parallel diagonals and axis steps do not cross
    assert crossings(np.array([0, 11]), np.array([1, 12]), nx) == 0
    assert crossings(np.array([0, 1, 11]), np.array([10, 0]), nx) == 0
    # a zigzag crossing a diagonal line twice
    line = np.array([0, 11, 22, 33])
    zigzag = np.array([1, 10, 20, 31, 32, 23])  # (1,0) (0,1) (0,2) (1,3) (2,3) (3,2)
    assert crossings(line, zigzag, nx) == 2
    assert crossings(zigzag, line, nx) == 2


# -- the search kernel against its twin ----------------------------------------------------


def _random_team(rng):
    """A small team whose candidates share nodes often: paths drawn from 40 nodes."""
    n = int(rng.integers(2, 8))
    starts = rng.integers(0, 4, n)  # common starts and targets happen
    targets = rng.integers(36, 40, n)
    options = []
    for i in range(n):
        opts = []
        for _ in range(int(rng.integers(1, 5))):
            middle = rng.choice(np.arange(4, 36), int(rng.integers(1, 8)), replace=False)
            nodes = np.concatenate([[starts[i]], middle, [targets[i]]]).astype(np.int64)
            opts.append(opt(nodes, float(rng.uniform(10, 60)), float(rng.uniform(20, 60)),
                            bool(rng.random() > 0.2)))
        options.append(opts)
    speeds = [tuple(sorted(rng.uniform(150, 320, 2))) for _ in range(n)]
    offsets = [float(x) for x in rng.choice([0.0, 5.0, 12.5], n)]
    return options, speeds, [0.5] * n, offsets, starts.tolist(), targets.tolist()


def _twin_inputs(options, speeds, radii, offsets, allow_hold, fuel_weight):
    """The arrival intervals, and the hold cost as the decider's search was first written:
    the path, then loops of the holding radius at the speed that just fits one."""
    flights = C._flights(options, speeds, radii)
    direct, reach = C._arrivals(flights, offsets, allow_hold)

    def hold_cost(i, a, t):
        o = options[i][a]
        flight = t - offsets[i]
        if naive.contains(direct[i][a], t):
            return o.cost
        loop = 2.0 * math.pi * radii[i]
        v = min(max(speeds[i][0], (o.length_km + loop) * 1000.0 / flight), speeds[i][1])
        return o.cost + fuel_weight * (v * flight / 1000.0 - o.length_km)

    return flights, direct, reach, hold_cost


@pytest.mark.parametrize("case", range(60))
def test_search_and_conflicts_match_the_twin(case):
    rng = np.random.default_rng(case)
    options, speeds, radii, offsets, starts, targets = _random_team(rng)
    allow_hold = case % 3 != 0
    fuel_weight = 0.25
    flights, direct, reach, hold_cost = _twin_inputs(options, speeds, radii, offsets,
                                                     allow_hold, fuel_weight)
    rows = C._rows(options, flights, offsets, direct, reach, allow_hold)
    assert [[r.a for r in mine] for mine in rows] == [list(range(len(o))) for o in options]
    table = naive.conflict_table(options, starts, targets)
    conf, first = C._conflict_matrix(options, starts, targets), C._first(options)
    got = {(i, a, j, b): int(conf[first[i] + a, first[j] + b])
           for i in range(len(options)) for j in range(i + 1, len(options))
           for a in range(len(options[i])) for b in range(len(options[j]))
           if conf[first[i] + a, first[j] + b]}
    assert got == table
    assert np.array_equal(conf, conf.T)
    reachable = C._intersect_all([union([w for ws in r for w in ws]) for r in reach])
    if not reachable:
        return
    timing = C._timing(options, flights, rows, speeds, offsets, fuel_weight)
    seeds = [[int(rng.integers(0, len(o))) for o in options] for _ in range(2)]
    earliest = case % 2 == 0
    conflict_cost = [math.inf, 1000.0, 3.0][case % 3]
    budget = [None, 7, 60][case % 4 % 3]
    want = naive.decider_search(reach, [[o.cost for o in opts] for opts in options],
                                hold_cost, table, reachable[0][0], earliest, seeds, budget,
                                conflict_cost, [[r.unflyable for r in mine] for mine in rows])
    assert C._search(timing, conf, reachable[0][0], earliest, seeds, budget,
                     conflict_cost) == (want[0], want[1])
