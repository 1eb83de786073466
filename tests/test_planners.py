"""The planner seam: stop conditions, the registry, the protocol, and the colonies' warm
start by UAV id."""

from __future__ import annotations

import time

import numpy as np
import pytest
from conftest import scenario_from

from uavplan import planners
from uavplan.aco import AntColonies
from uavplan.exact import optimal_path
from uavplan.mesh import Mesh, turn_steps
from uavplan.planners import PLANNER_NAMES, PlannerResult, Query, make_planner
from uavplan.planning import plan_team
from uavplan.scenario import Planner as PlannerSettings
from uavplan.scenario import Scenario
from uavplan.statuses import PlannerStatus
from uavplan.stop import NEVER, AnyOf, Deadline, within


class Count:
    """A stop condition that says yes from its ``n``-th question on."""

    def __init__(self, n: int) -> None:
        self.n, self.asked = n, 0

    def __call__(self) -> bool:
        self.asked += 1
        return self.asked >= self.n


def test_stop_conditions_compose():
    assert not NEVER() and not within(None)()
    assert Deadline(time.perf_counter() - 1.0)()
    assert not Deadline.after(60.0)()
    assert within(-1.0)() and not within(60.0)()
    assert (NEVER | Deadline(0.0))() and not (NEVER | Deadline.after(60.0))()
    assert not AnyOf(())()


def test_colonies_ask_the_stop_condition_between_kernel_calls(paper, paper_mesh):
    colonies = AntColonies(ants=4, iterations=3000)  # many small calls
    q = _query(paper, paper_mesh)
    stop = Count(3)
    results, timed_out = colonies.solve(q.mesh, q.starts, q.headings, q.targets, q.turn,
                                        np.random.default_rng(0), stop=stop)
    assert timed_out and stop.asked == 3
    assert 0 < results[0].iterations < 3000
    full, timed_out = AntColonies(ants=4, iterations=5).solve(
        q.mesh, q.starts, q.headings, q.targets, q.turn, np.random.default_rng(0))
    assert not timed_out and full[0].iterations == 5


def test_the_registry_gives_the_scenario_its_algorithms():
    schema = Scenario.model_json_schema()["$defs"]["Planner"]["properties"]["algorithm"]
    assert tuple(schema["enum"]) == PLANNER_NAMES == tuple(planners.PLANNERS)
    settings = PlannerSettings()
    for name in PLANNER_NAMES:
        p = make_planner(name, settings)
        assert isinstance(p.name, str) and isinstance(p.repairs, bool)
        p.clear()
    assert make_planner("ant-system", settings).name == "ant-system"
    assert make_planner("aco", settings).name == "aco/cost-to-go"
    with pytest.raises(ValueError, match="unknown planner 'nope'"):
        make_planner("nope", settings)


class StraightPlanner:
    """A planner written for the test: each UAV's exact path, nothing else."""

    name = "straight"
    repairs = False

    def __init__(self) -> None:
        self.queries = []

    def plan(self, query: Query, rng, stop) -> PlannerResult:
        self.queries.append(query)
        paths = [optimal_path(query.mesh, s, h, t, query.turn)
                 for s, h, t in zip(query.starts, query.headings, query.targets, strict=True)]
        return PlannerResult(PlannerStatus.EXACT, tuple((q,) for q in paths),
                             tuple((1.0,) for _ in paths), (0,) * len(paths))

    def clear(self) -> None:
        self.queries.clear()


def test_a_new_planner_needs_only_its_class_and_a_registry_line(monkeypatch):
    sc = scenario_from([((1, 1), (9, 9)), ((9, 1), (1, 9))], width_km=10, height_km=10)
    monkeypatch.setitem(planners.PLANNERS, "straight", lambda settings: StraightPlanner())
    plan = plan_team(sc, algorithm="straight")
    assert plan.planner == "straight" and plan.planner_status == "exact"
    exact = plan_team(sc, algorithm="exact")
    for mine, theirs in zip(plan.uavs, exact.uavs, strict=True):
        assert np.array_equal(mine.chosen.nodes, theirs.chosen.nodes)
    given = StraightPlanner()
    plan_team(sc, planner=given)
    (query,) = given.queries
    assert query.ids == ("UAV-1", "UAV-2") and query.turn == turn_steps(45)


def test_passing_colonies_still_works_with_a_warning(paper, paper_mesh):
    with pytest.warns(DeprecationWarning, match="planner="):
        old = plan_team(paper, paper_mesh, colonies=AntColonies.from_planner(paper.planner))
    new = plan_team(paper, paper_mesh, planner=AntColonies.from_planner(paper.planner))
    assert old.convergence == new.convergence


def _query(scenario: Scenario, mesh: Mesh, keep=None) -> Query:
    uavs = [u for u in scenario.uavs if keep is None or u.id in keep]
    return Query(mesh, tuple(u.id for u in uavs),
                 np.array([mesh.node_at(*u.start_km) for u in uavs], dtype=np.int64),
                 np.full(len(uavs), -1, dtype=np.int64),
                 np.array([mesh.node_at(*u.target_km) for u in uavs], dtype=np.int64),
                 turn_steps(scenario.planner.max_turn_deg))


def test_a_warm_replan_starts_from_each_uavs_previous_pheromone(paper, paper_mesh):
    """After UAV-2 leaves the team, UAV-1 and UAV-3 replan from the pheromone they had;
    the same replan from fresh colonies given exactly those rows gives the same result,
    and a cold one does not."""
    warm = AntColonies(ants=8, iterations=3)
    warm.plan(_query(paper, paper_mesh), np.random.default_rng(1))
    rows = [0, 2]  # UAV-1 and UAV-3 in the first query
    te, tp = warm.tau_edge_[rows].copy(), warm.tau_point_[rows].copy()
    assert not np.all(te == warm.tau_max)  # the first plan left pheromone to keep
    two = _query(paper, paper_mesh, keep={"UAV-1", "UAV-3"})
    got = warm.plan(two, np.random.default_rng(2))

    given = AntColonies(ants=8, iterations=3)
    given.warm_start(two.ids, te, tp)
    want = given.plan(two, np.random.default_rng(2))
    cold = AntColonies(ants=8, iterations=3).plan(two, np.random.default_rng(2))
    assert got.convergence == want.convergence
    assert all(np.array_equal(a, b) for ga, wa in zip(got.paths, want.paths, strict=True)
               for a, b in zip(ga, wa, strict=True))
    assert got.convergence != cold.convergence
    # a UAV new to the colonies starts cold, the others keep theirs
    back = warm.plan(_query(paper, paper_mesh), np.random.default_rng(3))
    assert back.status == PlannerStatus.APPROXIMATE
    assert warm.ids_ == ("UAV-1", "UAV-2", "UAV-3")
