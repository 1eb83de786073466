"""The dynamic mission: sensing, pop-ups, coordinated replanning and failure cases."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_hardening import _without_timing

from uavplan.mesh import Mesh, allowed_turn
from uavplan.mission import simulate
from uavplan.planning import plan_team
from uavplan.scenario import builtin_scenario, parse_scenario

# small colonies keep the suite fast; the mission logic does not depend on their size
FAST = {"ants": 10, "iterations": 10}


def _scenario(name: str, **changes):
    data = builtin_scenario(name).model_dump(mode="json")
    data["planner"].update(FAST)
    for key, value in changes.items():
        data[key] = value
    return parse_scenario(data, name)


@pytest.fixture(scope="module")
def paper():
    return simulate(_scenario("paper_three_uav"))


@pytest.fixture(scope="module")
def common_target():
    return simulate(_scenario("paper_two_uav_common_target"))


def test_a_prepared_mesh_flies_the_same_mission_and_is_left_as_it_was(paper):
    """``simulate(mesh=...)`` saves building the mesh; the pop-ups it learns go to a copy."""
    sc = paper.scenario
    mesh = Mesh.from_scenario(sc)
    before = [a.copy() for a in (mesh.cost, mesh.threat_cost, mesh.penalty)]
    again = simulate(sc, mesh=mesh)
    assert paper.replans > 0  # the mission learned pop-ups, and changed its mesh
    assert _without_timing(again.to_dict()) == _without_timing(paper.to_dict())
    assert len(mesh.threats) == len(sc.threats)
    for a, b in zip(before, (mesh.cost, mesh.threat_cost, mesh.penalty), strict=True):
        assert np.array_equal(a, b)


def _kinds(mission) -> list[str]:
    return [e.kind for e in mission.events]


def test_no_popups_means_no_detection_and_no_replanning():
    mission = simulate(_scenario("paper_two_uav_one_target"))
    assert "detect" not in _kinds(mission)
    assert "replan" not in _kinds(mission)
    assert mission.replans == 0
    assert all(u.status == "arrived" for u in mission.uavs)


def test_detection_happens_exactly_at_the_sensing_distance(paper, common_target):
    checked = 0
    for mission in (paper, common_target):
        sensor = mission.scenario.simulation.sensor_range_km
        popups = mission.scenario.all_threats()
        for e in mission.events:
            if e.kind != "detect" or e.t_s <= popups[e.threat].appears_at_s:
                continue
            t = popups[e.threat]

            def gap(time, t=t, m=mission):
                return min(
                    math.dist(m.position(u.id, time), t.center_km) - t.radius_km
                    for u in m.uavs
                )

            assert gap(e.t_s) == pytest.approx(sensor, abs=1e-6)
            assert gap(e.t_s - 0.05) > sensor
            checked += 1
    assert checked >= 3


def test_after_detection_no_track_enters_the_popup(paper, common_target):
    for mission in (paper, common_target):
        threats = mission.scenario.all_threats()
        detections = [e for e in mission.events if e.kind == "detect"]
        assert detections
        for e in detections:
            t = threats[e.threat]
            for u in mission.uavs:
                times = np.arange(e.t_s, u.arrival_s, 0.1)
                pos = np.array([mission.position(u.id, s) for s in times])
                dist = np.hypot(pos[:, 0] - t.center_km[0], pos[:, 1] - t.center_km[1])
                assert dist.min() >= t.radius_km, (u.id, e.threat)


def test_all_uavs_arrive_within_one_step_of_the_planned_eta(paper, common_target):
    for mission in (paper, common_target):
        dt = mission.scenario.simulation.dt_s
        eta = mission.plans[-1][2].eta_s
        arrivals = [u.arrival_s for u in mission.uavs]
        assert all(a is not None and abs(a - eta) <= dt for a in arrivals)
        assert mission.arrival_spread_s <= dt
        assert mission.arrival_spread_s == pytest.approx(max(arrivals) - min(arrivals))


def test_closest_approach_is_reported_and_matches_the_tracks(paper):
    """The mission's closest approach is exact: no farther than the tracks' least distance
    at equal times, and nearer by at most what two UAVs can close in half a step."""
    tracks = [{round(p[0], 6): p[1:3] for p in u.track} for u in paper.uavs]
    best = math.inf
    for i in range(len(tracks)):
        for j in range(i + 1, len(tracks)):
            for t in tracks[i].keys() & tracks[j].keys():
                best = min(best, math.dist(tracks[i][t], tracks[j][t]))
    closing_km = 2 * 0.3 * paper.scenario.simulation.dt_s / 2  # two UAVs at 300 m/s
    assert best - closing_km <= paper.min_separation_km <= best + 1e-9


def test_tracks_are_sampled_every_step_and_speeds_stay_in_range(paper):
    dt = paper.scenario.simulation.dt_s
    for u, spec in zip(paper.uavs, paper.scenario.uavs, strict=True):
        track = np.array(u.track)
        steps = np.diff(track[:-1, 0])
        assert np.allclose(steps, dt)
        lo, hi = spec.speed_mps
        assert np.all((track[:, 3] >= lo - 1e-9) & (track[:, 3] <= hi + 1e-9))
        # the flown track moves no faster than the speed it records
        moved = np.hypot(*np.diff(track[:, 1:3], axis=0).T) * 1000.0
        fastest = np.maximum(track[1:, 3], track[:-1, 3])
        assert np.all(moved <= fastest * np.diff(track[:, 0]) + 1e-6)


def test_the_paper_mission_replans_more_than_once(paper):
    replans = [e for e in paper.events if e.kind == "replan"]
    assert len(replans) >= 2
    assert paper.replans == len(replans)
    for e in replans:
        assert e.eta_s is not None and e.compute_s is not None and e.compute_s > 0
    # each replan is a whole-team plan from the divert nodes, later than the one before
    times = [t for t, _, _ in paper.plans]
    assert times == sorted(times) and times[0] == 0.0


def test_replanning_keeps_the_turning_rule_at_the_divert_node(paper):
    mesh = Mesh.from_scenario(paper.scenario)
    checked = 0
    for _, cause, plan in paper.plans[1:]:
        assert cause == "popup"
        for u in plan.uavs:
            nodes = u.chosen.nodes
            if u.start_heading >= 0 and len(nodes) > 1:
                assert allowed_turn(u.start_heading, mesh.direction(nodes[0], nodes[1]), 1)
                checked += 1
    assert checked


def test_a_threat_update_triggers_a_replan():
    mission = simulate(_scenario("threat_update"))
    kinds = _kinds(mission)
    assert "update" in kinds and "replan" in kinds
    upd = next(e for e in mission.events if e.kind == "update")
    assert upd.t_s == pytest.approx(40.0)
    assert all(u.status == "arrived" for u in mission.uavs)


def _with_popup(name: str, popup: dict, **planner):
    data = builtin_scenario(name).model_dump(mode="json")
    data["planner"].update(FAST, **planner)
    data["popup_threats"] = [popup]
    return parse_scenario(data, name)


def test_popup_on_a_uav_position_is_survived_and_explained():
    base = _scenario("paper_two_uav_one_target")
    pre = plan_team(base)
    u = pre.uavs[0]
    where = u.trajectory.at(u.speed_mps * 20.0 / 1000.0)
    sc = _with_popup("paper_two_uav_one_target",
                     {"center_km": [float(where[0]), float(where[1])], "radius_km": 3.0,
                      "grade": 2.0, "appears_at_s": 20.0})
    mission = simulate(sc)
    replan = next(e for e in mission.events if e.kind == "replan")
    assert "inside a threat" in replan.detail
    assert all(x.status in ("arrived", "aborted") for x in mission.uavs)
    assert all(x.arrival_s is not None for x in mission.uavs)


def test_popup_over_a_target_is_reported():
    sc = _with_popup("paper_two_uav_one_target",
                     {"center_km": [40.0, 66.0], "radius_km": 3.0, "grade": 2.0,
                      "appears_at_s": 10.0})
    mission = simulate(sc)
    replans = [e for e in mission.events if e.kind == "replan"]
    assert replans and "target of UAV-1, UAV-2 inside a threat" in replans[0].detail
    assert all(x.status == "arrived" for x in mission.uavs)


def test_impossible_simultaneous_arrival_is_said_and_every_uav_still_flies():
    data = _scenario("paper_two_uav_common_target").model_dump(mode="json")
    data["planner"]["hold"] = False
    for u in data["uavs"]:
        u["speed_mps"] = [280.0, 300.0]
    # UAV-1's target is moved close, so that after the detour the windows cannot meet
    data["uavs"][0]["target_km"] = [12.0, 60.0]
    mission = simulate(parse_scenario(data, "impossible"))
    statuses = [p.status for _, _, p in mission.plans]
    assert "no_simultaneous_arrival" in statuses
    said = [e for e in mission.events if "simultaneous arrival impossible" in e.detail]
    assert said
    assert all(x.status == "arrived" for x in mission.uavs)
    assert mission.arrival_spread_s > mission.scenario.simulation.dt_s


def test_mission_file_has_the_spec_fields(paper):
    d = paper.to_dict()
    for key in ("scenario", "seed", "plans", "events", "uavs", "arrival_spread_s",
                "min_separation_km"):
        assert key in d
    for e in d["events"]:
        assert set(e) >= {"t_s", "kind", "uav", "threat", "eta_s", "compute_s", "detail"}
        assert e["kind"] in ("detect", "update", "replan", "arrive", "abort")
    for u in d["uavs"]:
        assert set(u) >= {"id", "track", "arrival_s", "threat_flown", "min_turn_radius_km"}
        assert all(len(p) == 4 for p in u["track"])
    assert d["plans"][0]["cause"] == "preplan"
    assert len(d["plans"]) == 1 + paper.replans


def test_replan_policy_waits_out_its_interval_and_acts_on_news_that_hits_a_path():
    from uavplan.mission import ReplanPolicy
    from uavplan.threats import ThreatDisc

    policy = ReplanPolicy(interval_s=5.0)
    assert policy.due_s(-math.inf) == -math.inf and policy.due_s(12.0) == 17.0
    discs = [ThreatDisc(0.0, 0.0, 1.0, 1.0), ThreatDisc(10.0, 0.0, 1.0, 1.0),
             ThreatDisc(5.0, 5.0, 1.0, 1.0)]
    ahead = [np.column_stack([np.linspace(-3, 3, 61), np.zeros(61)]),  # through threat 0
             np.array([[10.0, 2.5], [10.0, 4.0]])]  # passes above threat 1
    news = {2: "update", 0: "popup", 1: "popup"}
    assert policy.threats_hit(news, ahead, discs) == [0]
    assert policy.threats_hit({1: "popup"}, ahead, discs) == []
    assert policy.threats_hit(news, [], discs) == []  # nobody flying
    assert ReplanPolicy.of(builtin_scenario("paper_three_uav").simulation).interval_s == 5.0
    assert not ReplanPolicy(enabled=False).enabled


def test_mission_without_replanning_flies_the_preplan(paper):
    still = simulate(_scenario("paper_three_uav"), replan=False)
    assert still.replans == 0 and paper.replans >= 1
    assert any(e.kind == "detect" for e in still.events)
    pre = still.plans[0].plan
    for u in still.uavs:
        assert u.arrival_s == pytest.approx(pre.uav(u.id).arrival_s)


_COMPILES_IN_REPLANS = """
import json
from numba.core import event
import uavplan.mission as M
from uavplan.scenario import builtin_scenario
inside, seen = [False], []
class Listener(event.Listener):
    def on_start(self, ev):
        f = getattr(ev.data.get("dispatcher"), "py_func", None)
        if inside[0] and f is not None and f.__module__.startswith("uavplan"):
            seen.append(f.__qualname__)
    def on_end(self, ev):
        pass
event.register("numba:compile", Listener())
replan = M._MissionRun.replan
def timed(self, *args, **kwargs):
    inside[0] = True
    try:
        return replan(self, *args, **kwargs)
    finally:
        inside[0] = False
M._MissionRun.replan = timed
mission = M.simulate(builtin_scenario("paper_three_uav"))
print(json.dumps({"replans": mission.replans, "compiled": seen}))
"""


@pytest.mark.slow
def test_replan_compute_times_never_include_compilation(tmp_path):
    """With an empty numba cache (a first run), no kernel compiles while a replan's clock
    runs: the mission warms what replans need before it starts."""
    import json
    import os
    import subprocess
    import sys

    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    done = subprocess.run([sys.executable, "-c", _COMPILES_IN_REPLANS], env=env,
                          capture_output=True, text=True, timeout=600, check=True)
    got = json.loads(done.stdout.strip().splitlines()[-1])
    assert got["replans"] >= 1
    assert got["compiled"] == []


def _heading(traj, s_km: float, ds_km: float = 1e-6) -> np.ndarray:
    """The flying direction at ``s_km`` (a chord of 1 mm: on an arc of 0.5 km it turns by
    1e-6 rad)."""
    d = traj.at(s_km + ds_km) - traj.at(s_km)
    return d / np.hypot(*d)


def test_a_replanned_trajectory_leaves_the_old_one_where_it_is_on_its_heading(paper):
    """Shortcut trajectories do not pass every mesh node: the new plan starts where the
    UAV is, flying on as it was, even when its divert node is off its straight line."""
    switches = 0
    for f in paper.uavs:
        for old, new in zip(f.legs, f.legs[1:], strict=False):
            s = float(old.s_at(new.t0_s))
            assert np.allclose(new.trajectory.at(0.0), old.trajectory.at(s), atol=1e-9)
            assert np.allclose(_heading(new.trajectory, 0.0), _heading(old.trajectory, s),
                               atol=1e-5)
            switches += 1
    assert switches >= 3


def test_a_small_fixed_wing_mission_flies_its_turns_and_arrives_together():
    mission = simulate(_scenario("small_fixed_wing"))
    assert mission.status == "ok" and mission.replans >= 1
    assert mission.arrival_spread_s == pytest.approx(0.0, abs=1e-6)
    for f, spec in zip(mission.uavs, mission.scenario.uavs, strict=True):
        assert f.verdict.flyable
        assert f.envelope.max_bank_deg_flown <= spec.max_bank_deg + 1e-6
        d = f.to_dict()
        assert d["flyable"] is True and d["max_bank_deg_flown"] == f.envelope.max_bank_deg_flown
    for replan in mission.plans:
        for u in replan.plan.uavs:
            assert u.speed_mps * (u.arrival_s - u.departure_s) == pytest.approx(
                u.trajectory.length_km * 1000.0, rel=1e-9)
