"""The baseline planners of the benchmark: valid paths, prioritized deconfliction, and the
Ant System differing from Max-Min ACO only in the rules named."""

from __future__ import annotations

import naive
import numpy as np
import pytest
from conftest import cost_to_go_tables, scenario_from, with_planner

from uavplan.aco import AntColonies
from uavplan.bench import PLANNERS
from uavplan.generate import random_scenario
from uavplan.mesh import Mesh, turn_steps
from uavplan.planning import plan_team

#: Every baseline the benchmark runs, plus the Ant System with the default heuristic.
BASELINES = {**PLANNERS, "ant-system/cost-to-go": {"algorithm": "ant-system"}}

SMALL = {
    "crossing": scenario_from([((2, 2), (10, 10)), ((10, 2), (2, 10)), ((6, 1), (6, 11))],
                              threats=[((6, 6), 2.5, 1.5)]),
    "corridor": scenario_from([((1, 1), (1, 11)), ((2, 1), (2, 11))], width_km=6,
                              threats=[((4, 6), 2.0, 2.0)]),
    "random": random_scenario(4, width_km=20, height_km=24, uavs=3, threats=2,
                              radius_km=(2.0, 4.0)),
}


@pytest.mark.parametrize("max_turn_deg", [45, 90])
@pytest.mark.parametrize("case", sorted(SMALL))
@pytest.mark.parametrize("baseline", sorted(BASELINES))
def test_every_baseline_returns_flyable_paths(baseline, case, max_turn_deg):
    sc = with_planner(SMALL[case], ants=10, iterations=6, max_turn_deg=max_turn_deg,
                      **BASELINES[baseline])
    mesh = Mesh.from_scenario(sc)
    turn = turn_steps(max_turn_deg)
    plan = plan_team(sc, mesh)
    assert plan.status != "infeasible"
    for u, spec in zip(plan.uavs, sc.uavs, strict=True):
        start, target = mesh.node_at(*spec.start_km), mesh.node_at(*spec.target_km)
        assert u.chosen is not None and u.candidates
        for c in u.candidates:
            # 8-connected steps, turns within max_turn_deg, no revisits
            naive.check_path(mesh.neighbor, mesh.nx, c.nodes, start, target, turn)


def _shared(paths) -> int:
    """Nodes two paths share, a common start or target excepted."""
    total = 0
    for i in range(len(paths)):
        for j in range(i + 1, len(paths)):
            a, b = paths[i], paths[j]
            common = set(a.tolist()) & set(b.tolist())
            common -= {int(a[0])} & {int(b[0])}
            common -= {int(a[-1])} & {int(b[-1])}
            total += len(common)
    return total


@pytest.mark.parametrize("case", ["crossing", "corridor", "three-way"])
def test_prioritized_shares_no_node_where_a_conflict_free_plan_exists(case):
    # each case has conflict-free paths (the UAVs can pass side by side or cross
    # diagonally), but the UAVs' optimal paths taken alone share nodes
    cases = {
        "crossing": [((2, 2), (10, 10)), ((10, 2), (2, 10))],
        # the longer trip goes first, straight through the other UAV's start and target
        "corridor": [((1, 1), (1, 11)), ((1, 0), (1, 12))],
        "three-way": [((0, 6), (12, 6)), ((6, 0), (6, 12)), ((1, 1), (11, 11))],
    }
    sc = scenario_from(cases[case], width_km=12, height_km=12)
    mesh = Mesh.from_scenario(sc)
    alone = plan_team(with_planner(sc, algorithm="exact"), mesh)
    assert _shared([u.chosen.nodes for u in alone.uavs]) > 0  # the case is not trivial
    plan = plan_team(with_planner(sc, algorithm="prioritized"), mesh)
    assert plan.shared_nodes == 0
    assert _shared([u.chosen.nodes for u in plan.uavs]) == 0
    for u, spec in zip(plan.uavs, sc.uavs, strict=True):
        naive.check_path(mesh.neighbor, mesh.nx, u.chosen.nodes, mesh.node_at(*spec.start_km),
                         mesh.node_at(*spec.target_km), 1)


def test_prioritized_shares_no_node_on_the_paper_scenario(paper, paper_mesh):
    plan = plan_team(with_planner(paper, algorithm="prioritized"), paper_mesh)
    assert plan.shared_nodes == 0
    assert plan.eta_s is not None


# -- Ant System against Max-Min ACO ------------------------------------------------------------

TAU_MIN, TAU_MAX, RHO = 0.1, 10.0, 0.7


def _colonies(mesh, max_min, heuristic="cost-to-go", iterations=1, ants=12, seed=3):
    """Three coupled colonies on ``mesh`` after ``iterations``; ``(colonies, results)``."""
    turn = 1
    starts = np.array([0, 3, mesh.nx - 1], dtype=np.int64)
    targets = np.array([mesh.n_nodes - 1, mesh.n_nodes - mesh.nx + 2, mesh.n_nodes - 4],
                       dtype=np.int64)
    heads = np.full(3, -1, dtype=np.int64)
    ctg, slot = cost_to_go_tables(mesh, targets, turn)
    colonies = AntColonies(ants=ants, iterations=iterations, rho=RHO, tau_min=TAU_MIN,
                           tau_max=TAU_MAX, candidates=ants, heuristic=heuristic,
                           max_min=max_min)
    results, _ = colonies.solve(mesh, starts, heads, targets, turn,
                                np.random.default_rng(seed), ctg, slot)
    return colonies, results


@pytest.fixture(scope="module")
def small_mesh():
    return Mesh(10, 10, 1.0, [], 0.75)


@pytest.mark.parametrize("heuristic", ["cost-to-go", "paper"])
def test_ant_system_walks_like_max_min(small_mesh, heuristic):
    # the first iteration's walk comes before any update: with the same draws, the same
    # heuristic and the same Eq. 10 coupling the ants take the same paths
    _, mm = _colonies(small_mesh, True, heuristic)
    _, ant = _colonies(small_mesh, False, heuristic)
    for a, b in zip(mm, ant, strict=True):
        assert a.candidate_costs == b.candidate_costs
        assert all(np.array_equal(p, q) for p, q in zip(a.candidates, b.candidates,
                                                        strict=True))
        assert a.dead_ants == b.dead_ants


def _deposited(colonies, c) -> set[int]:
    """Nodes of colony ``c`` whose point pheromone rose above plain evaporation."""
    base = np.float32(TAU_MAX) * np.float32(1.0 - RHO)
    return set(np.flatnonzero(colonies.tau_point_[c] > base).tolist())


def test_every_living_ant_deposits_in_the_ant_system(small_mesh):
    colonies, results = _colonies(small_mesh, False)
    for c, r in enumerate(results):
        assert r.candidates  # with candidates == ants, every living ant's path is kept
        walked = set(np.concatenate(r.candidates).tolist())
        assert _deposited(colonies, c) == walked


def test_only_ants_at_most_the_mean_deposit_in_max_min(small_mesh):
    checked = 0
    for heuristic in ("cost-to-go", "paper"):
        for seed in range(4):
            colonies, results = _colonies(small_mesh, True, heuristic, seed=seed)
            for c, r in enumerate(results):
                if (len(r.candidates) + r.dead_ants < colonies.ants
                        or len(set(r.candidate_costs)) < 2):
                    continue  # two ants walked one path (the mean is unknown), or all tie
                mean = np.mean(r.candidate_costs)
                good = [p for p, j in zip(r.candidates, r.candidate_costs, strict=True)
                        if j <= mean]
                assert len(good) < len(r.candidates)
                assert _deposited(colonies, c) == set(np.concatenate(good).tolist())
                checked += 1
    assert checked >= 3


def test_ant_system_pheromone_leaves_the_bounds_max_min_stays_in_them(small_mesh):
    ant, _ = _colonies(small_mesh, False, iterations=8)
    # never-walked edges evaporate to 10 * 0.3**8; the starts gather every ant's deposit
    assert ant.tau_edge_.min() < TAU_MIN
    assert ant.tau_point_.max() > TAU_MAX
    mm, _ = _colonies(small_mesh, True, iterations=8)
    for tau in (mm.tau_edge_, mm.tau_point_):
        assert tau.min() >= np.float32(TAU_MIN)
        assert tau.max() <= np.float32(TAU_MAX)
    assert mm.tau_point_.min() == np.float32(TAU_MIN)  # the bound is reached, not just kept
