"""Coordination decider (model §4): arrival windows, the team ETA, speeds and deconfliction.

Times are seconds on the mission clock. A candidate of flown length ``L`` (km) of a UAV
that can start it at ``offset_s`` with speeds ``[vmin, vmax]`` (m/s) can arrive at any
time in ``[offset_s + L / vmax, offset_s + L / vmin]`` (Eq. 4). With a bank limit the
flown length depends on the speed (the corners' radius does); the candidate's flight
(:class:`uavplan.flight.FlownPath`) then gives the window, the speed for a time and the
holding loops.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numba import njit

from .flight import FixedLength, Timing, TurnLimit
from .statuses import PlanStatus

__all__ = [
    "Option",
    "Decision",
    "union",
    "intersect",
    "decide",
    "shared_nodes",
    "crossings",
    "team_conflicts",
]

Interval = tuple[float, float]


@dataclass(frozen=True, eq=False)
class Option:
    """One candidate path of one UAV as the decider sees it.

    ``flight`` (a :class:`uavplan.flight.FlownPath`) times the path; without one it is
    timed as ``length_km`` at every speed, holding on loops of the UAV's holding radius
    (:class:`uavplan.flight.FixedLength`). The option can be flown at speeds up to
    ``flyable_below_mps`` (its turns at every slower speed too): an arrival that needs a
    faster speed is chosen only where no set of flyable ones can arrive together.
    """

    nodes: np.ndarray
    cost: float
    length_km: float  # flown (smoothed) length: what the timing uses without a flight
    flight: object | None = None
    flyable_below_mps: float = math.inf


class _Row(NamedTuple):
    """One option of the search: candidate ``a`` over the arrival times ``reach`` (Eq. 4's
    window ``direct`` flown directly, the rest with holding loops), flyable or not."""

    a: int
    unflyable: bool
    direct: Interval
    reach: list[Interval]


@dataclass(frozen=True)
class Decision:
    """The decider's answer.

    ``status`` is ``OK``, ``HOLD`` (some UAVs fly holding loops to arrive together),
    ``NO_SIMULTANEOUS_ARRIVAL`` (``eta_s`` is ``None``; ``windows`` says why) or
    ``INFEASIBLE`` (some UAV has no candidate at all). ``timing`` is how each UAV flies
    its choice: speed, corner radius and holding loops (``speed_mps`` and ``hold`` repeat
    them).
    """

    status: PlanStatus
    eta_s: float | None
    choice: list[int | None]
    speed_mps: list[float | None]
    hold: list[tuple[int, float] | None]  # (loops, radius_km) per UAV
    windows: list[list[Interval]]  # S_i per UAV (Eq. 5)
    common: list[Interval]  # S (Eq. 6)
    conflicts: list[tuple[int, int, int]] = field(default_factory=list)  # (i, j, shared nodes)
    timing: list[Timing | None] = field(default_factory=list)


def union(intervals) -> list[Interval]:
    """Sorted, disjoint union of closed intervals."""
    out: list[list[float]] = []
    for lo, hi in sorted(intervals):
        if out and lo <= out[-1][1]:
            out[-1][1] = max(out[-1][1], hi)
        else:
            out.append([lo, hi])
    return [(a, b) for a, b in out]


def intersect(a: list[Interval], b: list[Interval]) -> list[Interval]:
    """Intersection of two sorted disjoint interval lists."""
    out, i, j = [], 0, 0
    while i < len(a) and j < len(b):
        lo, hi = max(a[i][0], b[j][0]), min(a[i][1], b[j][1])
        if lo <= hi:
            out.append((lo, hi))
        if a[i][1] < b[j][1]:
            i += 1
        else:
            j += 1
    return out


def _flights(options, speeds_mps, hold_radius_km) -> list[list]:
    """What times each option: its flight, or its fixed length (see :class:`Option`)."""
    return [[o.flight if o.flight is not None else
             FixedLength(o.length_km, TurnLimit(tuple(speeds_mps[i]), None, hold_radius_km[i]))
             for o in opts] for i, opts in enumerate(options)]


def _window(flight, offset: float) -> Interval:
    lo, hi = flight.window_s()
    return offset + lo, offset + hi


def _arrivals(flights, offsets_s, allow_hold):
    """``(direct, reach)``: per UAV and option, Eq. 4's window, and the intervals it can
    arrive in (the window, and with ``allow_hold`` every time from one holding loop on)."""
    direct = [[_window(f, offsets_s[i]) for f in fs] for i, fs in enumerate(flights)]
    reach = []
    for i, fs in enumerate(flights):
        ways = []
        for a, f in enumerate(fs):
            w = [direct[i][a]]
            if allow_hold:
                w = union(w + [(offsets_s[i] + f.hold_from_s(), math.inf)])
            ways.append(w)
        reach.append(ways)
    return direct, reach


def _rows(options, flights, offsets_s, direct, reach, allow_hold) -> list[list[_Row]]:
    """The search's options: each candidate, and where it can be flown only below some
    speed, split into the arrival times at that speed or slower (flyable: later, or with
    holding loops) and the earlier ones (not flyable)."""
    rows = []
    for i, opts in enumerate(options):
        mine = []
        for a, o in enumerate(opts):
            f = flights[i][a]
            vmin, vmax = f.limit.speed_mps
            v = o.flyable_below_mps
            if v >= vmax or v < vmin:
                mine.append(_Row(a, bool(v < vmin), direct[i][a], reach[i][a]))
                continue
            by_direct, by_hold = f.slower_than_s(v)
            lo, hi = direct[i][a]
            cut = min(max(lo, offsets_s[i] + by_direct), hi)
            fly, slow = [(cut, hi)], [(lo, cut)]
            if allow_hold:
                start, hold = offsets_s[i] + f.hold_from_s(), offsets_s[i] + by_hold
                fly.append((max(start, hold), math.inf))
                if hold > start:
                    slow.append((start, hold))
            mine.append(_Row(a, False, fly[0], union(fly)))
            mine.append(_Row(a, True, slow[0], union(slow)))
        rows.append(mine)
    return rows


def _first(options) -> np.ndarray:
    """``first[i]``: the row of UAV ``i``'s first option when all options are numbered in
    one run (option ``a`` of UAV ``i`` is row ``first[i] + a``)."""
    return np.concatenate([[0], np.cumsum([len(o) for o in options])]).astype(np.int64)


def _conflict_matrix(options, starts, targets) -> np.ndarray:
    """``conf[p, q]``: the nodes options ``p`` and ``q`` (rows as in :func:`_first`) of
    two different UAVs share, a common start or a common target excepted (0 within a
    UAV)."""
    sizes = [len(o) for o in options]
    nodes = [np.unique(o.nodes) for opts in options for o in opts]
    conf = np.zeros((len(nodes), len(nodes)), dtype=np.int64)
    if nodes:
        node = np.concatenate(nodes).astype(np.int64)
        opt = np.repeat(np.arange(len(nodes)), [len(u) for u in nodes])
        order = np.argsort(node, kind="stable")
        _count_shared(node[order], opt[order], np.repeat(np.arange(len(options)), sizes),
                      np.asarray(starts, dtype=np.int64), np.asarray(targets, dtype=np.int64),
                      conf)
    return conf


@njit(cache=True)
def _count_shared(node, opt, uav, starts, targets, conf):
    """Add one to ``conf[p, q]`` and ``conf[q, p]`` for every node options ``p`` and ``q``
    of different UAVs both pass, unless it is their common start or common target;
    ``node`` sorted, ``opt`` the option of each entry."""
    lo = 0
    while lo < len(node):
        hi = lo + 1
        while hi < len(node) and node[hi] == node[lo]:
            hi += 1
        n = node[lo]
        for x in range(lo, hi):
            p = opt[x]
            i = uav[p]
            for y in range(x + 1, hi):
                q = opt[y]
                j = uav[q]
                if i == j or (starts[i] == n and starts[j] == n) \
                        or (targets[i] == n and targets[j] == n):
                    continue
                conf[p, q] += 1
                conf[q, p] += 1
        lo = hi


@dataclass(frozen=True)
class _Timing:
    """What the search needs to know of every option (row ``first[i] + a``) and UAV."""

    first: np.ndarray  # (n + 1,)
    direct: np.ndarray  # (options, 2): Eq. 4's window at the option's own speeds
    reach: np.ndarray  # (options, 2, 2): at most two sorted intervals it can arrive in
    n_reach: np.ndarray  # (options,)
    cost: np.ndarray  # (options,)
    length_km: np.ndarray  # (options,): flown length at the least speed
    speeds: np.ndarray  # (n, 2): vmin, vmax
    offset_s: np.ndarray  # (n,)
    loop_km: np.ndarray  # (options,): one holding loop at the least speed's radius
    unflyable: np.ndarray  # (options,): 1 where the option is not flyable
    fuel_weight: float

    def cost_at(self, i: int, a: int, t: float) -> float:
        """Cost of option ``a`` of UAV ``i`` arriving at ``t`` (holding loops as fuel)."""
        return float(_cost_at(self.first[i] + a, i, t, self.direct, self.cost,
                              self.length_km, self.speeds, self.offset_s, self.loop_km,
                              self.fuel_weight))


def _timing(options, flights, rows, speeds_mps, offsets_s, fuel_weight) -> _Timing:
    """The search's arrays, one entry per row of ``rows`` (:func:`_rows`)."""
    flat = [(i, r) for i, mine in enumerate(rows) for r in mine]
    n_reach = np.array([len(r.reach) for _, r in flat], dtype=np.int64)
    ways = np.zeros((len(flat), 2, 2))
    for o, (_, r) in enumerate(flat):
        ways[o, : n_reach[o]] = r.reach
    slowest = [flights[i][r.a].limit.speed_mps[0] for i, r in flat]
    return _Timing(
        first=_first(rows),
        direct=np.array([r.direct for _, r in flat], dtype=np.float64).reshape(-1, 2),
        reach=ways,
        n_reach=n_reach,
        cost=np.array([options[i][r.a].cost for i, r in flat], dtype=np.float64),
        length_km=np.array([flights[i][r.a].length_km(v) for (i, r), v in
                            zip(flat, slowest, strict=True)], dtype=np.float64),
        speeds=np.array(speeds_mps, dtype=np.float64).reshape(-1, 2),
        offset_s=np.array(offsets_s, dtype=np.float64),
        loop_km=np.array([2.0 * math.pi * flights[i][r.a].limit.radius_km(v)
                          for (i, r), v in zip(flat, slowest, strict=True)], dtype=np.float64),
        unflyable=np.array([r.unflyable for _, r in flat], dtype=np.int64),
        fuel_weight=float(fuel_weight),
    )


@njit(cache=True)
def _contains(lo, hi, t):
    tol = 1e-9 * max(1.0, abs(t))
    return lo - tol <= t <= hi + tol


@njit(cache=True)
def _cost_at(o, i, t, direct, cost, length_km, speeds, offset_s, loop_km, fuel_weight):
    """The option's cost, plus its holding loops' length as fuel: exact from the time the
    least speed flies the path and a loop on (``length_km`` and ``loop_km`` are those of
    the least speed), a loop's length just after the first holding time."""
    if _contains(direct[o, 0], direct[o, 1], t):
        return cost[o]
    flight = t - offset_s[i]
    v = min(max(speeds[i, 0], (length_km[o] + loop_km[o]) * 1000.0 / flight), speeds[i, 1])
    return cost[o] + fuel_weight * (v * flight / 1000.0 - length_km[o])


@njit(cache=True)
def _key(mode, conflict_cost, unflyable, conf, t, cost, out):
    """The search's lexicographic objective as four numbers (see :func:`_search`)."""
    out[0] = unflyable
    if mode == 0:
        out[1], out[2], out[3] = conf, t, cost
    elif mode == 1:
        out[1], out[2], out[3] = conf, cost, t
    else:
        out[1], out[2], out[3] = cost + conflict_cost * conf, t, 0.0


@njit(cache=True)
def _less(a, b):
    for k in range(4):
        if a[k] < b[k]:
            return True
        if a[k] > b[k]:
            return False
    return False


@njit(cache=True)
def _branch_and_bound(first, reach, n_reach, order, conf, direct, cost, length_km, speeds,
                      offset_s, loop_km, unflyable, fuel_weight, t0, mode, conflict_cost,
                      budget, best_key, best_choice):
    """Depth-first branch and bound over one option per UAV (see :func:`_search`); UAV
    ``i``'s options are tried in ``order`` (flyable first, then by cost), those sharing
    fewest nodes with the choices above first among the flyable and among the others.
    Improves ``best_key`` / ``best_choice`` in place; returns the best arrival time found,
    or ``nan`` when nothing beat the given best."""
    n = len(first) - 1
    kmax = 0
    for i in range(n):
        kmax = max(kmax, first[i + 1] - first[i])
    rest_min = np.zeros(n + 1)
    for i in range(n - 1, -1, -1):
        m = np.inf
        for o in range(first[i], first[i + 1]):
            m = min(m, cost[o])
        rest_min[i] = rest_min[i + 1] + m
    cap = n + 3  # intersecting i unions of at most two intervals leaves at most i + 1
    win = np.empty((n + 1, cap, 2))
    n_win = np.zeros(n + 1, dtype=np.int64)
    cand = np.empty((n, max(kmax, 1)), dtype=np.int64)
    added = np.empty((n, max(kmax, 1)), dtype=np.int64)
    pos = np.zeros(n, dtype=np.int64)
    conf_at = np.zeros(n + 1, dtype=np.int64)
    bad_at = np.zeros(n + 1, dtype=np.int64)
    cost_at = np.zeros(n + 1)
    stack = np.zeros(n, dtype=np.int64)
    key = np.empty(4)
    best_t = np.nan
    steps = 0
    win[0, 0, 0], win[0, 0, 1] = t0, np.inf
    n_win[0] = 1
    depth = 0
    entering = True
    while depth >= 0 and steps < budget:
        i = depth
        if entering:
            entering = False
            expand = False
            steps += 1
            t_lo = win[i, 0, 0]
            _key(mode, conflict_cost, bad_at[i], conf_at[i], t_lo, cost_at[i] + rest_min[i],
                 key)
            if _less(key, best_key):
                if i == n:
                    total = 0.0
                    for j in range(n):
                        total += _cost_at(first[j] + stack[j], j, t_lo, direct, cost,
                                          length_km, speeds, offset_s, loop_km, fuel_weight)
                    _key(mode, conflict_cost, bad_at[n], conf_at[n], t_lo, total, key)
                    if _less(key, best_key):
                        for q in range(key.shape[0]):  # (slice copies compile slowly)
                            best_key[q] = key[q]
                        for q in range(n):
                            best_choice[q] = stack[q]
                        best_t = t_lo
                else:
                    expand = True
            if not expand:
                depth -= 1
                continue
            k = first[i + 1] - first[i]
            for a in range(k):
                s = 0
                for j in range(i):
                    s += conf[first[i] + a, first[j] + stack[j]]
                added[i, a] = s
            # options flyable first and by cost, then stably by the nodes they share with
            # the choices above (among the flyable, and among the others)
            for r in range(k):
                a = order[first[i] + r]
                q = r
                while q > 0 and unflyable[first[i] + cand[i, q - 1]] == unflyable[first[i] + a] \
                        and added[i, cand[i, q - 1]] > added[i, a]:
                    cand[i, q] = cand[i, q - 1]
                    q -= 1
                cand[i, q] = a
            pos[i] = 0
        if pos[i] == first[i + 1] - first[i]:
            depth -= 1
            continue
        a = cand[i, pos[i]]
        pos[i] += 1
        o = first[i] + a
        # the window of the choices so far, intersected with this option's
        m = 0
        x = 0
        y = 0
        while x < n_win[i] and y < n_reach[o]:
            lo = max(win[i, x, 0], reach[o, y, 0])
            hi = min(win[i, x, 1], reach[o, y, 1])
            if lo <= hi:
                win[i + 1, m, 0], win[i + 1, m, 1] = lo, hi
                m += 1
            if win[i, x, 1] < reach[o, y, 1]:
                x += 1
            else:
                y += 1
        if m == 0:
            continue
        n_win[i + 1] = m
        stack[i] = a
        conf_at[i + 1] = conf_at[i] + added[i, a]
        bad_at[i + 1] = bad_at[i] + unflyable[o]
        cost_at[i + 1] = cost_at[i] + cost[o]
        depth = i + 1
        entering = True
    return best_t


def _search(timing: _Timing, conf, t0, earliest: bool, seeds=(), budget: int | None = None,
            conflict_cost: float = math.inf):
    """One option per UAV minimising (unflyable options, shared nodes, arrival time, cost)
    lexicographically (``earliest``), or (unflyable options, cost + ``conflict_cost`` per
    shared node, arrival time).

    ``conf`` is :func:`_conflict_matrix`'s; ``t0`` the earliest time every UAV can make.
    The best of a greedy choice at ``t0`` and the given ``seeds`` (whole assignments)
    starts a depth-first branch and bound (:func:`_branch_and_bound`) of at most
    ``budget`` steps. Returns the choice and the arrival time.
    """
    first = timing.first
    n = len(first) - 1
    budget = budget or (20_000 if n <= 12 else 4_000)
    mode = 0 if earliest else (1 if math.isinf(conflict_cost) else 2)

    def key(bad, c, t, cost):
        out = np.empty(4)
        _key(mode, conflict_cost, bad, c, t, cost, out)
        return out

    def bad(i, a):
        return int(timing.unflyable[first[i] + a])

    def fits(i, a, t):
        o = first[i] + a
        return any(_contains(*timing.reach[o, y], t) for y in range(timing.n_reach[o]))

    def added(i, a, chosen):
        return int(conf[first[i] + a, first[np.arange(len(chosen))] + chosen].sum()) \
            if chosen else 0

    chosen: list[int] = []
    c = 0
    for i in range(n):
        a = min((a for a in range(first[i + 1] - first[i]) if fits(i, a, t0)),
                key=lambda a, i=i: (bad(i, a), added(i, a, chosen), timing.cost_at(i, a, t0),
                                    a))
        c += added(i, a, chosen)
        chosen.append(a)
    best_key = key(sum(bad(i, a) for i, a in enumerate(chosen)), c, t0,
                   sum(timing.cost_at(i, a, t0) for i, a in enumerate(chosen)))
    best_t, best_choice = t0, np.array(chosen, dtype=np.int64)
    for seed in seeds:
        if any(a is None or not 0 <= a < first[i + 1] - first[i] for i, a in enumerate(seed)):
            continue  # made before this UAV had candidates
        window = [(t0, math.inf)]
        for i, a in enumerate(seed):
            o = first[i] + a
            window = intersect(window, [tuple(w) for w in timing.reach[o, :timing.n_reach[o]]])
        if window:
            t = window[0][0]
            k = key(sum(bad(i, a) for i, a in enumerate(seed)),
                    sum(added(i, a, seed[:i]) for i, a in enumerate(seed)), t,
                    sum(timing.cost_at(i, a, t) for i, a in enumerate(seed)))
            if _less(k, best_key):
                best_key, best_t, best_choice = k, t, np.array(seed, dtype=np.int64)
    order = np.concatenate([np.lexsort((timing.cost[first[i]:first[i + 1]],
                                        timing.unflyable[first[i]:first[i + 1]]))
                            for i in range(n)]).astype(np.int64)
    t = _branch_and_bound(first, timing.reach, timing.n_reach, order, conf, timing.direct,
                          timing.cost, timing.length_km, timing.speeds,
                          timing.offset_s, timing.loop_km, timing.unflyable,
                          timing.fuel_weight, t0, mode, conflict_cost, budget, best_key,
                          best_choice)
    if not math.isnan(t):
        best_t = t
    return [int(a) for a in best_choice], float(best_t)


def decide(
    options: list[list[Option]],
    speeds_mps: list[tuple[float, float]],
    hold_radius_km: list[float],
    offsets_s: list[float],
    starts: list[int],
    targets: list[int],
    allow_hold: bool = True,
    fuel_weight: float = 0.25,
    eta: str = "cheapest",
    seeds: list[list[int]] = (),
    conflict_cost: float = math.inf,
    conflicts: np.ndarray | None = None,
    not_before_s: float | None = None,
) -> Decision:
    """Choose the team ETA ``T_a``, a candidate and a speed per UAV (Eqs. 4-8).

    A candidate fits a time ``T`` directly when ``T`` lies in its window, or, with
    ``allow_hold``, by flying whole holding loops (radius at least the UAV's least turn
    radius at the holding speed) before the path; a loop's length counts as fuel,
    ``fuel_weight`` per km. First of all every chosen option is flyable (an unflyable one
    is chosen only where no flyable set can arrive together).
    Then the chosen paths share no mesh node except a common start or target
    (when no set manages that, the one with the fewest shared nodes is chosen and the
    pairs are named). Then, with ``eta="earliest"`` (the paper's rule), ``T_a`` is the
    earliest such time (``min S`` when a conflict-free set fits it) and each UAV takes its
    cheapest way to fit it; with ``eta="cheapest"`` (the default) the team's total cost
    comes first and ``T_a`` is the earliest time the cheapest set can make. Without
    holding loops an empty ``S`` gives ``NO_SIMULTANEOUS_ARRIVAL``. ``seeds`` are
    whole assignments (one option index per UAV) the search starts from. With a finite
    ``conflict_cost`` the ``cheapest`` rule weighs each shared node at that cost instead
    of avoiding shared nodes at any price. ``conflicts``, when given, replaces the shared
    nodes: ``conflicts[p, q]`` counts the conflicts of options ``p`` and ``q`` (numbered
    UAV by UAV, options in order) of two different UAVs (space-time separation).
    ``not_before_s`` keeps the ETA from being earlier (a later ETA gives the UAVs time to
    separate). ``hold_radius_km`` is the holding radius of options without a flight.
    """
    n = len(options)
    live = [i for i in range(n) if options[i]]
    if len(live) < n:
        return _without_infeasible(live, options, speeds_mps, hold_radius_km, offsets_s,
                                   starts, targets, allow_hold, fuel_weight, eta, seeds,
                                   conflict_cost, conflicts, not_before_s)
    flights = _flights(options, speeds_mps, hold_radius_km)
    direct, reach = _arrivals(flights, offsets_s, allow_hold)
    windows = [union(w) for w in direct]
    common = _intersect_all(windows)
    reachable = _intersect_all([union([w for ws in r for w in ws]) for r in reach])
    if not_before_s is not None:
        reachable = intersect(reachable, [(not_before_s, math.inf)])
    if not reachable:
        return _closest(options, flights, speeds_mps, offsets_s, windows, common)

    rows = _rows(options, flights, offsets_s, direct, reach, allow_hold)
    timing = _timing(options, flights, rows, speeds_mps, offsets_s, fuel_weight)

    def plan_at(i, row: _Row, t) -> Timing:
        """How a row of UAV ``i`` arrives at ``t``: directly or with holding loops."""
        flight = t - offsets_s[i]
        if _contains(*row.direct, t):
            return flights[i][row.a].speed_for(flight)
        return flights[i][row.a].hold_for(flight)

    conf = _conflict_matrix(options, starts, targets) if conflicts is None else conflicts
    # candidate k (numbered UAV by UAV) of each row, and a whole assignment's rows: the
    # flyable one of a split candidate
    cand = _first(options)
    of_row = np.array([cand[i] + r.a for i, mine in enumerate(rows) for r in mine],
                      dtype=np.int64)
    row_of = [{} for _ in rows]
    for i, mine in enumerate(rows):
        for k in range(len(mine) - 1, -1, -1):
            row_of[i][mine[k].a] = k
    picked, t = _search(timing, conf[np.ix_(of_row, of_row)], reachable[0][0],
                        earliest=eta == "earliest",
                        seeds=[[None if a is None else row_of[i].get(a)
                                for i, a in enumerate(seed)] for seed in seeds],
                        conflict_cost=conflict_cost)
    chosen = [rows[i][k].a for i, k in enumerate(picked)]
    timings = [plan_at(i, rows[i][k], t) for i, k in enumerate(picked)]
    holds = [(x.hold_loops, x.hold_radius_km) if x.hold_loops else None for x in timings]
    pairs = []
    for i in range(n):
        for j in range(i + 1, n):
            k = int(conf[cand[i] + chosen[i], cand[j] + chosen[j]])
            if k:
                pairs.append((i, j, k))
    status = PlanStatus.HOLD if any(holds) else PlanStatus.OK
    return Decision(status, t, list(chosen), [x.speed_mps for x in timings], holds, windows,
                    common, pairs, timings)


def _without_infeasible(live, options, speeds_mps, hold_radius_km, offsets_s, starts, targets,
                        allow_hold, fuel_weight, eta, seeds, conflict_cost,
                        conflicts, not_before_s) -> Decision:
    """Coordinate the UAVs that have candidates; the others get no choice."""
    n = len(options)
    if not live:
        return Decision(PlanStatus.INFEASIBLE, None, [None] * n, [None] * n, [None] * n,
                        [[] for _ in range(n)], [], timing=[None] * n)

    def pick(values):
        return [values[i] for i in live]

    if conflicts is not None:
        rows = np.concatenate([first + np.arange(len(options[i]))
                               for i, first in zip(live, _first(options)[live], strict=True)])
        conflicts = conflicts[np.ix_(rows, rows)]
    sub = decide(pick(options), pick(speeds_mps), pick(hold_radius_km), pick(offsets_s),
                 pick(starts), pick(targets), allow_hold, fuel_weight, eta,
                 [pick(s) for s in seeds if all(s[i] is not None for i in live)],
                 conflict_cost, conflicts, not_before_s)

    def spread(values, empty):
        out = [empty] * n
        for k, i in enumerate(live):
            out[i] = values[k]
        return out

    return Decision(sub.status, sub.eta_s, spread(sub.choice, None),
                    spread(sub.speed_mps, None), spread(sub.hold, None),
                    spread(sub.windows, []), sub.common,
                    [(live[i], live[j], k) for i, j, k in sub.conflicts],
                    spread(sub.timing, None))


def _closest(options, flights, speeds_mps, offsets_s, windows, common) -> Decision:
    """No common arrival time: each UAV's cheapest candidate (one it can fly at some speed
    if it has one), timed to arrive as close together as their windows allow (``eta_s`` stays
    ``None``)."""
    chosen = [min(range(len(o)), key=lambda a, o=o, v=v: (o[a].flyable_below_mps < v,
                                                          o[a].cost, a))
              for o, (v, _) in zip(options, speeds_mps, strict=True)]
    w = [_window(flights[i][a], offsets_s[i]) for i, a in enumerate(chosen)]
    lo, hi = max(x[0] for x in w), min(x[1] for x in w)
    target = 0.5 * (lo + hi)
    timings = []
    for i, a in enumerate(chosen):
        t = min(max(target, w[i][0]), w[i][1])
        timings.append(flights[i][a].speed_for(t - offsets_s[i]))
    return Decision(PlanStatus.NO_SIMULTANEOUS_ARRIVAL, None, chosen,
                    [x.speed_mps for x in timings], [None] * len(options), windows, common,
                    timing=timings)


def _intersect_all(lists: list[list[Interval]]) -> list[Interval]:
    out = lists[0]
    for w in lists[1:]:
        out = intersect(out, w)
    return out


def team_conflicts(paths: list[np.ndarray], nx: int) -> tuple[int, int]:
    """Shared nodes and crossings summed over every pair of paths.

    A node counts once per pair of paths through it, except the first node shared by two
    paths that start there and the last one shared by two that end there (a common start
    or target). A crossing is a square whose two diagonals are flown by two paths.
    """
    owners, nodes, squares, slash = [], [], [], []
    for k, p in enumerate(paths):
        p = np.asarray(p, dtype=np.int64)
        if len(p) == 0:
            continue
        u = np.unique(p)
        nodes.append(u)
        owners.append(np.full(len(u), k))
        a, b = p[:-1], p[1:]
        dx, dy = b % nx - a % nx, b // nx - a // nx
        diag = (dx != 0) & (dy != 0)
        sq = np.minimum(a % nx, b % nx) + np.minimum(a // nx, b // nx) * nx
        key = np.unique(2 * sq[diag] + (dx[diag] * dy[diag] > 0))
        squares.append(key)
        slash.append(np.full(len(key), k))
    if not nodes:
        return 0, 0
    _, count = np.unique(np.concatenate(nodes), return_counts=True)
    shared = int((count * (count - 1) // 2).sum())
    for ends in ([p[0] for p in paths if len(p)], [p[-1] for p in paths if len(p)]):
        _, m = np.unique(np.asarray(ends), return_counts=True)
        shared -= int((m * (m - 1) // 2).sum())
    # per square, each path's diagonals are unique: the crossing pairs are (paths up) x
    # (paths down), less the paths that fly both
    key = np.concatenate(squares)
    who = np.concatenate(slash)
    square, at = np.unique(key // 2, return_inverse=True)
    up = np.bincount(at, weights=key % 2, minlength=len(square)).astype(np.int64)
    down = np.bincount(at, minlength=len(square)) - up
    both = np.unique(key // 2 * len(paths) + who, return_counts=True)[1] == 2
    return shared, int((up * down).sum()) - int(both.sum())


def shared_nodes(a: np.ndarray, b: np.ndarray) -> int:
    """Nodes two paths share, except a common start or a common target."""
    return team_conflicts([a, b], 1 << 30)[0]


def crossings(a: np.ndarray, b: np.ndarray, nx: int) -> int:
    """Places where two paths cross between nodes: diagonal steps over the same square."""
    return team_conflicts([a, b], nx)[1]
