"""Shared inputs of the output tests: a small scenario, its real result and mission,
and a mission made by hand. Made once per test run; a test that changes one deep-copies
it first."""

from __future__ import annotations

import copy
import functools
import json

import numpy as np

from uavplan.mesh import Mesh
from uavplan.planning import Departure, plan_team
from uavplan.results import write_json
from uavplan.scenario import parse_scenario

SMALL = {
    "name": "small",
    "region": {"width_km": 20, "height_km": 20, "spacing_km": 1.0},
    "threats": [{"center_km": [10, 8], "radius_km": 3, "grade": 1.5}],
    "popup_threats": [{"center_km": [6, 13], "radius_km": 2.5, "grade": 2, "appears_at_s": 0}],
    "threat_updates": [{"threat": 0, "at_s": 20, "radius_km": 4}],
    "uavs": [
        {"id": "UAV-1", "start_km": [3, 2], "target_km": [5, 19], "speed_mps": [200, 300]},
        {"id": "UAV-2", "start_km": [15, 2], "target_km": [14, 18], "speed_mps": [200, 300]},
    ],
    "planner": {"ants": 8, "iterations": 6, "seed": 3},
    "simulation": {"dt_s": 1.0, "sensor_range_km": 3},
}


def small_scenario():
    return parse_scenario(copy.deepcopy(SMALL), "small")


def hand_mission(scenario, t_replan_s: float = 10.0) -> dict:
    """A valid mission.json made by hand: a pre-plan, one replan from each UAV's 5th node
    at ``t_replan_s`` (cause: the first pop-up), tracks flown every second, and events."""
    mesh = Mesh.from_scenario(scenario)
    pre = plan_team(scenario, mesh)
    deps = []
    for u in pre.uavs:
        nodes = u.chosen.nodes
        deps.append(Departure(node=int(nodes[4]),
                              heading=mesh.direction(int(nodes[3]), int(nodes[4])),
                              offset_s=t_replan_s))
    re_plan = plan_team(scenario, mesh, departures=deps, seed=scenario.planner.seed + 1)
    popup = len(scenario.threats)
    plans = []
    for k, (t, cause, p) in enumerate([(0.0, "preplan", pre), (t_replan_s, "popup", re_plan)]):
        d = p.to_dict(include_scenario=False)
        d.update({"t_s": t, "cause": cause, "replan": k})
        plans.append(d)
    uavs = []
    for a, b in zip(pre.uavs, re_plan.uavs, strict=True):
        t = np.append(np.arange(0.0, re_plan.eta_s, 1.0), re_plan.eta_s)
        first = t < t_replan_s
        xy = np.where(first[:, None],
                      a.trajectory.at(a.speed_mps * t / 1000.0),
                      b.trajectory.at(b.speed_mps * (t - t_replan_s) / 1000.0))
        speed = np.where(first, a.speed_mps, b.speed_mps)
        uavs.append({"id": a.id, "status": "arrived",
                     "track": np.column_stack([t, xy, speed]).tolist(),
                     "arrival_s": re_plan.eta_s, "threat_flown": 0.0,
                     "min_turn_radius_km": b.trajectory.min_radius_km})
    threats = []
    for k, th in enumerate(scenario.all_threats()):
        threats.append({"index": k, "center_km": list(th.center_km), "radius_km": th.radius_km,
                        "grade": th.grade, "popup": k >= popup,
                        "appears_at_s": 0.0 if k >= popup else None,
                        "detected_s": t_replan_s if k == popup else None, "history": []})
    events = [
        {"t_s": t_replan_s, "kind": "detect", "uav": None, "threat": popup, "eta_s": None,
         "compute_s": None, "detail": f"threat {popup}"},
        {"t_s": t_replan_s, "kind": "replan", "uav": None, "threat": popup,
         "eta_s": re_plan.eta_s, "compute_s": 0.1, "detail": "popup: team replans"},
    ] + [{"t_s": re_plan.eta_s, "kind": "arrive", "uav": u.id, "threat": None,
          "eta_s": re_plan.eta_s, "compute_s": None, "detail": "at its target"}
         for u in re_plan.uavs]
    return {"format": "uavplan-mission/1", "scenario": scenario.name,
            "seed": scenario.planner.seed, "status": "ok", "plans": plans, "events": events,
            "uavs": uavs, "threats": threats, "arrival_spread_s": 0.0,
            "min_separation_km": 1.0, "timing": {"simulate_s": 0.0, "replan_s": [0.1]},
            "scenario_data": scenario.model_dump(mode="json")}


@functools.cache
def real_result() -> dict:
    """A real result.json of the small scenario."""
    return json.loads(json.dumps(plan_team(small_scenario()).to_dict()))


@functools.cache
def real_mission() -> dict:
    """A real mission.json of the small scenario (one update, one pop-up, one replan)."""
    from uavplan.mission import simulate

    return json.loads(json.dumps(simulate(small_scenario()).to_dict()))


@functools.cache
def hand_made_mission() -> dict:
    return hand_mission(small_scenario())


def write_inputs(folder):
    """result.json and mission.json in ``folder``."""
    write_json(folder / "result.json", real_result())
    write_json(folder / "mission.json", real_mission())
    return folder
