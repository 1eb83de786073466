"""Team plans (planner -> smoother -> decider) and the colonies' behaviour over seeds."""

from __future__ import annotations

import math

import naive
import numba
import numpy as np
import pytest
from conftest import cost_to_go_tables, scenario_from, with_planner

from uavplan import repair
from uavplan.aco import AntColonies
from uavplan.exact import optimal_path
from uavplan.generate import crossing_scenario, random_scenario
from uavplan.mesh import Mesh, turn_steps
from uavplan.planning import Departure, plan_team

ALGORITHMS = [("aco", "cost-to-go"), ("aco", "paper"), ("ant-system", "cost-to-go"),
              ("ant-system", "paper"), ("exact", "cost-to-go"), ("prioritized", "cost-to-go")]


def small(scenario, **planner):
    """Fewer ants and iterations: validity does not need the paper's budget."""
    return with_planner(scenario, **{"ants": 10, "iterations": 8, **planner})


def assert_flyable(plan, mesh, scenario, heads=None):
    turn = turn_steps(scenario.planner.max_turn_deg)
    for k, (u, spec) in enumerate(zip(plan.uavs, scenario.uavs, strict=True)):
        start, target = mesh.node_at(*spec.start_km), mesh.node_at(*spec.target_km)
        head = -1 if heads is None else heads[k]
        assert u.candidates, f"{u.id} has no candidate"
        assert any(c is u.chosen for c in u.candidates)
        for c in u.candidates:
            naive.check_path(mesh.neighbor, mesh.nx, c.nodes, start, target, turn, head)


def assert_simultaneous(plan):
    assert plan.eta_s is not None
    for u in plan.uavs:
        lo, hi = u.speed_range_mps
        assert lo - 1e-9 <= u.speed_mps <= hi + 1e-9
        assert u.arrival_s == plan.eta_s
        flown_m = u.speed_mps * (plan.eta_s - u.departure_s)
        assert flown_m == pytest.approx(u.trajectory.length_km * 1000.0, rel=1e-9)


@pytest.mark.parametrize(("algorithm", "heuristic"), ALGORITHMS)
@pytest.mark.parametrize("max_turn_deg", [45, 90])
def test_every_path_of_every_planner_is_flyable(paper, paper_mesh, algorithm, heuristic,
                                                max_turn_deg):
    sc = small(paper, algorithm=algorithm, heuristic=heuristic, max_turn_deg=max_turn_deg)
    plan = plan_team(sc, paper_mesh)
    assert_flyable(plan, paper_mesh, sc)
    assert_simultaneous(plan)


@pytest.mark.parametrize(("algorithm", "heuristic"), ALGORITHMS)
def test_every_path_obeys_the_initial_heading(paper, paper_mesh, algorithm, heuristic):
    """Replanning: each UAV already flies a heading, which constrains its first move."""
    sc = small(paper, algorithm=algorithm, heuristic=heuristic)
    heads = [0, 4, 6]  # east, west, and south (away from every target)
    deps = [Departure(paper_mesh.node_at(*u.start_km), h) for u, h in zip(sc.uavs, heads,
                                                                           strict=True)]
    plan = plan_team(sc, paper_mesh, departures=deps)
    assert_flyable(plan, paper_mesh, sc, heads)


def test_paper_plan(paper, paper_mesh):
    plan = plan_team(paper, paper_mesh)
    assert plan.status == "ok"
    assert [u.id for u in plan.uavs] == ["UAV-1", "UAV-2", "UAV-3"]
    assert_simultaneous(plan)
    assert plan.shared_nodes == 0
    assert plan.conflict_pairs == []
    for u in plan.uavs:
        conv = plan.convergence[u.id]
        assert len(conv) == paper.planner.iterations
        assert all(b <= a for a, b in zip(conv[:-1], conv[1:], strict=True))
        r = u.trajectory.min_radius_km  # None: one straight segment
        assert r is None or r >= 0.5 - 1e-9  # 1 km legs leave room for 0.5 km


def test_costs_are_those_of_the_waypoints():
    """model §2 of the waypoints, exact (off-node) start and target included."""
    threats = [((5.0, 5.0), 2.5, 2.0)]
    sc = scenario_from([((0.3, 0.8), (9.6, 9.2))], threats, width_km=10, height_km=10)
    plan = plan_team(small(sc))
    for c in plan.uavs[0].candidates:
        pts = c.waypoints_km
        assert np.allclose(pts[0], (0.3, 0.8)) and np.allclose(pts[-1], (9.6, 9.2))
        parts = [naive.edge_cost(p, q, threats, 0.75) for p, q in zip(pts[:-1], pts[1:],
                                                                     strict=True)]
        assert c.cost == pytest.approx(sum(x[0] for x in parts), rel=1e-9)
        assert c.threat == pytest.approx(sum(x[1] for x in parts), rel=1e-9)
        assert c.length_km == pytest.approx(naive_length(pts), rel=1e-12)


def naive_length(pts):
    return sum(math.dist(p, q) for p, q in zip(pts[:-1], pts[1:], strict=True))


def test_no_colony_beats_the_exact_optimum(paper, paper_mesh):
    turn = turn_steps(paper.planner.max_turn_deg)
    plan = plan_team(paper, paper_mesh)
    for u, spec in zip(plan.uavs, paper.uavs, strict=True):
        best = optimal_path(paper_mesh, paper_mesh.node_at(*spec.start_km), -1,
                            paper_mesh.node_at(*spec.target_km), turn)
        optimum = naive.path_cost(paper_mesh.cost, best, paper_mesh.nx)
        for c in u.candidates:
            assert naive.path_cost(paper_mesh.cost, c.nodes, paper_mesh.nx) >= optimum - 1e-9


def _fingerprint(plan):
    data = plan.to_dict(include_scenario=False)
    data.pop("timing")
    return data


@pytest.mark.parametrize("heuristic", ["paper", "cost-to-go"])
def test_same_seed_same_plan_bit_for_bit(paper, paper_mesh, heuristic):
    sc = small(paper, heuristic=heuristic)
    a = plan_team(sc, paper_mesh, seed=5)
    before = numba.get_num_threads()
    numba.set_num_threads(1)  # colonies run in parallel: the thread count must not matter
    try:
        b = plan_team(sc, paper_mesh, seed=5)
    finally:
        numba.set_num_threads(before)
    assert _fingerprint(a) == _fingerprint(b)


@pytest.mark.parametrize("heuristic", ["paper", "cost-to-go"])
def test_another_seed_gives_another_run(paper, paper_mesh, heuristic):
    sc = small(paper, heuristic=heuristic)
    runs = [plan_team(sc, paper_mesh, seed=s) for s in (1, 2)]
    conv = [r.convergence for r in runs]
    cands = [[[c.nodes.tolist() for c in u.candidates] for u in r.uavs] for r in runs]
    assert conv[0] != conv[1] or cands[0] != cands[1]


def test_holding_loops_when_windows_do_not_meet():
    # 9 km against 1.4 km: at 200-300 m/s the arrival windows cannot meet
    sc = scenario_from([((1, 1), (3, 10)), ((10, 1), (11, 2))])
    plan = plan_team(small(sc))
    assert plan.status == "ok"
    assert_simultaneous(plan)
    short = plan.uavs[1]
    loops, radius, clockwise = short.hold
    assert loops >= 1 and radius >= sc.uavs[1].min_turn_radius_km - 1e-12
    assert not clockwise  # no threat anywhere: the default way round
    no_hold = plan_team(small(sc, hold=False))
    assert no_hold.status == "no_simultaneous_arrival"
    assert no_hold.eta_s is None


def _loop_points(u):
    """Points along a UAV's holding loops (the start of its trajectory)."""
    loops, radius, _ = u.hold
    return u.trajectory.at(np.linspace(0.0, 2 * math.pi * radius * loops, 400))


def test_holding_loops_go_round_the_way_without_threat():
    legs = [((1, 1), (3, 10)), ((10, 1), (11, 2))]
    free = plan_team(small(scenario_from(legs))).uavs[1]
    _, radius, _ = free.hold
    w = free.chosen.waypoints_km
    left = np.array([w[0][1] - w[1][1], w[1][0] - w[0][0]]) / np.hypot(*(w[1] - w[0]))
    far = {side: w[0] + side * 2 * radius * left for side in (1, -1)}  # far side of each way
    sc = scenario_from(legs, threats=[(tuple(far[1]), 0.3 * radius, 1.0)])
    plan = plan_team(small(sc))
    held = plan.uavs[1]
    assert held.hold[2] is True  # clockwise: the counter-clockwise circle meets the threat
    assert not Mesh.from_scenario(sc).in_threat(*_loop_points(held).T).any()
    assert not any("holding loop passes through" in n for n in plan.notes)
    both = scenario_from(legs, threats=[(tuple(far[s]), 0.3 * radius, 1.0) for s in (1, -1)])
    plan = plan_team(small(both))
    assert plan.uavs[1].hold is not None
    assert "UAV-2: its holding loop passes through a threat either way round" in plan.notes


def _shared_total(paths):
    return sum(naive.shared_nodes(paths[i], paths[j])
               for i in range(len(paths)) for j in range(i + 1, len(paths)))


def _best_paths(heuristic, mesh, starts, targets, idx, seed):
    """Each colony's best path (AntColonies.solve) for the UAVs ``idx``, run together."""
    ctg, slot = cost_to_go_tables(mesh, targets[idx], 1)
    heads = np.full(len(idx), -1, dtype=np.int64)
    results, _ = AntColonies(heuristic=heuristic).solve(
        mesh, starts[idx], heads, targets[idx], 1, np.random.default_rng(seed), ctg, slot)
    return [r.candidates[0] for r in results]


@pytest.mark.parametrize("heuristic", ["cost-to-go", "paper"])
def test_point_pheromone_coupling_reduces_shared_nodes(heuristic):
    """Eq. 10: colonies run together share fewer nodes than each colony run alone."""
    coupled = alone = 0
    for seed in range(6):
        sc = crossing_scenario(seed)
        mesh = Mesh.from_scenario(sc)
        starts = np.array([mesh.node_at(*u.start_km) for u in sc.uavs], dtype=np.int64)
        targets = np.array([mesh.node_at(*u.target_km) for u in sc.uavs], dtype=np.int64)
        team = _best_paths(heuristic, mesh, starts, targets, np.arange(len(starts)), seed)
        solo = [_best_paths(heuristic, mesh, starts, targets, np.array([i]), seed)[0]
                for i in range(len(starts))]
        coupled += _shared_total(team)
        alone += _shared_total(solo)
    assert coupled < alone, f"coupled colonies share {coupled} nodes, uncoupled {alone}"


@pytest.mark.parametrize(("seed", "algorithm"), [(0, "aco"), (1, "aco"), (0, "exact")])
def test_conflicts_reported_on_a_crowded_scenario(seed, algorithm):
    """Shared nodes and crossings of the chosen paths are counted, and named by pair."""
    sc = small(crossing_scenario(seed), algorithm=algorithm, deconfliction="nodes")
    mesh = Mesh.from_scenario(sc)
    plan = plan_team(sc, mesh)
    paths = [u.chosen.nodes for u in plan.uavs]
    pairs = [(i, j) for i in range(len(paths)) for j in range(i + 1, len(paths))]
    assert plan.shared_nodes == sum(naive.shared_nodes(paths[i], paths[j]) for i, j in pairs)
    assert plan.crossings == sum(naive.crossings(paths[i], paths[j], mesh.nx)
                                 for i, j in pairs)
    named = {(a, b): k for a, b, k in plan.conflict_pairs}
    for i, j in pairs:
        k = naive.shared_nodes(paths[i], paths[j])
        assert named.get((plan.uavs[i].id, plan.uavs[j].id), 0) == k
    if algorithm == "exact":  # independent optima through the centre: conflicts to name
        assert plan.shared_nodes > 0 and plan.conflict_pairs


def test_other_priority_orders_clear_shared_nodes(monkeypatch):
    """Regression (bench random suite, scenario 28, a shared node at 1000): after the
    reroutes and the prioritized plan two UAVs still shared 10 nodes; a prioritized plan
    with one of them put first or last shares none and costs less, and the repair now
    offers it."""
    sc = with_planner(random_scenario(28, uavs=(2, 6), threats=(4, 10)), conflict_cost=1000,
                      shortcut=False, deconfliction="nodes")
    with_orders = plan_team(sc, seed=28)
    monkeypatch.setattr(repair, "EXTRA_ORDERS_UAVS", 0)
    without = plan_team(sc, seed=28)
    assert without.shared_nodes > 0
    assert with_orders.shared_nodes == 0
    cost = [sum(u.chosen.planning_cost for u in p.uavs) for p in (with_orders, without)]
    assert cost[0] < cost[1] + sc.planner.conflict_cost * without.shared_nodes


@pytest.mark.parametrize("pool", [False, True])
def test_candidate_sets_are_make_candidate_on_or_off_the_pool(monkeypatch, pool):
    from uavplan import candidates as C
    from uavplan.flight import TurnLimit

    monkeypatch.setattr(C, "PARALLEL_NODES", 0 if pool else 10**12)
    sc = crossing_scenario(2)
    plan = plan_team(sc, seed=1)
    mesh = Mesh.from_scenario(sc)
    paths = [[c.nodes for c in u.candidates] for u in plan.uavs]
    prefixes = [(u.start_km,) for u in sc.uavs]
    targets = [u.target_km for u in sc.uavs]
    limits = [TurnLimit.of(u) for u in sc.uavs]
    headed = [k % 2 == 1 for k in range(len(sc.uavs))]  # some keep their first leg
    sets = C.CandidateSets(mesh, paths, prefixes, targets, limits, True, headed)
    shortened = 0
    for i, qs in enumerate(paths):
        assert len(sets[i]) == len(qs)
        for q, got in zip(qs, sets[i], strict=True):
            want = C.make_candidate(mesh, q, prefixes[i], targets[i], limits[i], True,
                                    headed[i])
            assert np.array_equal(got.waypoints_km, want.waypoints_km)
            assert np.array_equal(got.flight.kept, want.flight.kept)
            assert (got.cost, got.threat, got.length_km, got.penalty, got.inside_km) == (
                want.cost, want.threat, want.length_km, want.penalty, want.inside_km)
            assert got.flown_planning_cost == want.flown_planning_cost
            assert got.fastest_flyable_mps == want.fastest_flyable_mps
            assert got.trajectory.length_km == want.trajectory.length_km
            shortened += len(got.flight.kept) < len(got.waypoints_km)
    assert shortened  # the shortcuts did drop waypoints
