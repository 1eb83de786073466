"""Hostile geometry: each case ends in a defined outcome, never an exception.

The table of these cases and their outcomes is in docs/reliability.md.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import with_planner

from uavplan.mesh import Mesh
from uavplan.mission import simulate
from uavplan.planning import Departure, plan_team
from uavplan.scenario import parse_scenario

STATUSES = {"ok", "hold", "timeout", "no_simultaneous_arrival", "infeasible"}


def crossing_pair(**extra) -> dict:
    data = {
        "name": "hostile",
        "region": {"width_km": 20, "height_km": 20, "spacing_km": 1.0},
        "uavs": [
            {"id": "A", "start_km": [2, 2], "target_km": [18, 18], "speed_mps": [200, 300]},
            {"id": "B", "start_km": [18, 2], "target_km": [2, 18], "speed_mps": [200, 300]},
        ],
        "planner": {"ants": 8, "iterations": 8},
    }
    data.update(extra)
    return data


def ring(x, y, r, n=8):
    return [{"center_km": [x + r * np.cos(a), y + r * np.sin(a)], "radius_km": 1.5, "grade": 2}
            for a in np.linspace(0, 2 * np.pi, n + 1)[:-1]]


CASES = {
    "start inside a threat": crossing_pair(
        threats=[{"center_km": [2, 2], "radius_km": 3, "grade": 2}]),
    "target walled in by overlapping threats": crossing_pair(threats=ring(18, 18, 3)),
    "threats cover the whole region": crossing_pair(
        threats=[{"center_km": [10, 10], "radius_km": 30, "grade": 2}]),
    "a 2x2 mesh": {
        "region": {"width_km": 1, "height_km": 1, "spacing_km": 1},
        "uavs": [{"id": "A", "start_km": [0, 0], "target_km": [1, 1], "speed_mps": [200, 300]}],
    },
    "two UAVs with the same start": crossing_pair(uavs=[
        {"id": "A", "start_km": [2, 2], "target_km": [18, 18], "speed_mps": [200, 300]},
        {"id": "B", "start_km": [2, 2], "target_km": [2, 18], "speed_mps": [200, 300]}]),
    "ten UAVs to one target": crossing_pair(uavs=[
        {"id": f"U{k}", "start_km": [1 + 2 * k, 1], "target_km": [10, 19],
         "speed_mps": [200, 300]} for k in range(10)]),
    "a pop-up exactly on a UAV": crossing_pair(popup_threats=[
        {"center_km": [2, 2], "radius_km": 2, "grade": 2, "appears_at_s": 0}]),
    "a pop-up over a target": crossing_pair(popup_threats=[
        {"center_km": [18, 18], "radius_km": 3, "grade": 2, "appears_at_s": 5}]),
    "a pop-up every dt_s": crossing_pair(popup_threats=[
        {"center_km": [float(3 + (k * 7) % 15), float(3 + (k * 11) % 15)], "radius_km": 1,
         "grade": 1, "appears_at_s": float(k)} for k in range(60)]),
    "a threat update that shrinks a threat": crossing_pair(
        threats=[{"center_km": [10, 10], "radius_km": 4, "grade": 2}],
        threat_updates=[{"threat": 0, "at_s": 10, "radius_km": 1}]),
}


@pytest.fixture(scope="module", params=sorted(CASES))
def case(request):
    sc = parse_scenario(CASES[request.param], request.param)
    return request.param, sc, plan_team(sc), simulate(sc)


def test_every_case_gives_a_plan_and_a_finished_mission(case):
    _, sc, plan, mission = case
    for u in plan.uavs:
        assert u.status in STATUSES
        assert u.status == "infeasible" or u.chosen is not None
    assert all(u.status in ("arrived", "aborted") for u in mission.uavs)
    assert all(len(u.track) >= 2 for u in mission.uavs)


def test_case_specific_outcomes(case):
    name, sc, plan, mission = case
    kinds = [e.kind for e in mission.events]
    if name in ("start inside a threat", "target walled in by overlapping threats",
                "threats cover the whole region"):
        # a plan with a warning: it has to cross a threat and says so
        assert plan.status == "ok"
        assert any("cannot keep out of every threat" in n for n in plan.notes)
    if name == "ten UAVs to one target":
        # ten UAVs cannot all come in at least 60 degrees apart, to arrive together, outside
        # the disc about the target where a shared target is exempt: the plan says which
        # pairs come too close, and when
        assert plan.status == "conflict" and plan.violations
        assert any("come within" in n for n in plan.notes)
        nodes = plan_team(with_planner(sc, deconfliction="nodes"))
        # the nodes rule: the eight neighbours of the target are shared, and named
        assert nodes.status == "ok" and nodes.shared_nodes > 0 and nodes.conflict_pairs
    if name == "two UAVs with the same start":
        assert plan.shared_nodes == 0
    if name in ("a pop-up exactly on a UAV", "a pop-up over a target"):
        replan = next(e for e in mission.events if e.kind == "replan")
        assert "inside a threat" in replan.detail
    if name == "a pop-up every dt_s":
        # hysteresis: at most one replan per replan_interval_s
        times = [e.t_s for e in mission.events if e.kind == "replan"]
        gaps = np.diff(times)
        assert np.all(gaps >= sc.simulation.replan_interval_s - 1e-9)
        assert kinds.count("detect") > len(times)
    if name == "a threat update that shrinks a threat":
        assert "update" in kinds


def test_a_start_on_the_edge_facing_out_is_trapped_and_says_so():
    """Replanning from a node on the west edge with a westward heading: the turning rule
    allows only moves off the mesh, so that UAV is infeasible while the other is planned."""
    sc = parse_scenario(crossing_pair(), "edge")
    mesh = Mesh.from_scenario(sc)
    west = 4
    trapped = Departure(mesh.node_at(0, 10), west, (), 0.0)
    free = Departure(mesh.node_at(18, 2), -1, (), 0.0)
    plan = plan_team(sc, mesh, departures=[trapped, free])
    assert plan.uavs[0].status == "infeasible" and plan.uavs[0].chosen is None
    assert plan.uavs[1].status == "ok" and plan.uavs[1].speed_mps is not None
    assert plan.status == "infeasible"
    assert any("A has no path" in n for n in plan.notes)


def test_a_colony_whose_ants_all_die_still_gets_a_plan(paper):
    """Regression: with Eq. 9 and one ant for one iteration some colonies find no path;
    the exact path stands in for their ants, and the plan says so."""
    data = paper.model_dump(mode="json")
    data["planner"].update(heuristic="paper", ants=1, iterations=1, rho=0.9, seed=1)
    plan = plan_team(parse_scenario(data, "paper"))
    assert plan.status == "ok"
    assert all(u.chosen is not None and u.speed_mps for u in plan.uavs)
    assert any("no ant reached the target" in n for n in plan.notes)
