"""Space-time deconfliction end to end: plans and missions keep every non-exempt pair
``separation_km`` apart at the same instant, and leave alone what is already separated."""

from __future__ import annotations

import numba
import numpy as np
import pytest
from conftest import scenario_from, with_planner

from uavplan import repair
from uavplan import separation as S
from uavplan.generate import crossing_scenario, random_scenario
from uavplan.mission import simulate
from uavplan.planning import plan_team
from uavplan.scenario import builtin_scenario


def _arc_length_at(u: dict, t_s: np.ndarray) -> np.ndarray:
    """Where along its flown path (km) a UAV of a result file is at times ``t_s``, from
    its departure and speed, or its speed profile."""
    profile = u["speed_profile"] or [{"from_km": 0.0, "t_s": u["departure_s"],
                                      "speed_mps": u["speed_mps"]}]
    s = np.empty_like(t_s)
    for k, stretch in enumerate(profile):
        end = profile[k + 1]["t_s"] if k + 1 < len(profile) else np.inf
        on = (t_s >= stretch["t_s"] - 1e-9) & (t_s <= end + 1e-9)
        s[on] = stretch["from_km"] + stretch["speed_mps"] / 1000.0 * (t_s[on] - stretch["t_s"])
    return s


def _distance_to_polyline(p: np.ndarray, line: np.ndarray) -> np.ndarray:
    a, b = line[:-1], line[1:]
    ab = b - a
    t = np.clip(np.einsum("kij,ij->ki", p[:, None, :] - a, ab)
                / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18), 0.0, 1.0)
    near = a + t[..., None] * ab
    return np.hypot(*(p[:, None, :] - near).transpose(2, 0, 1)).min(axis=1)


def assert_tracks_follow_the_plan(plan) -> None:
    """Each UAV's ``track`` is its flown trajectory (holding loops first, then the smoothed
    path) at the arc length its speed (profile) gives: on ``smoothed_km``, at distance
    speed x (t - departure), from the departure to the arrival, at most 1 s apart."""
    data = plan.to_dict(include_scenario=False)
    for u, obj in zip(data["uavs"], plan.uavs, strict=True):
        if not u["track"]:
            continue
        tr = np.asarray(u["track"])
        assert tr[0, 0] == pytest.approx(u["departure_s"], abs=1e-9)
        assert tr[-1, 0] == pytest.approx(u["arrival_s"], abs=1e-6)
        assert np.all(np.diff(tr[:, 0]) > 0) and np.diff(tr[:, 0]).max() <= 1.0 + 1e-9
        s = _arc_length_at(u, tr[:, 0])
        assert s[0] == pytest.approx(0.0, abs=1e-9)
        assert s[-1] == pytest.approx(u["flown_length_km"], abs=1e-6)
        assert np.abs(obj.trajectory.at(s) - tr[:, 1:]).max() < 1e-6
        # smoothed_km samples the same path every 0.1 km: chords within a few metres
        assert _distance_to_polyline(tr[:, 1:], np.asarray(u["smoothed_km"])).max() < 0.01
        for stretch in u["speed_profile"] or []:
            lo, hi = u["speed_range_mps"]
            assert lo - 1e-6 <= stretch["speed_mps"] <= hi + 1e-6


def _crossing(north_start_km, size_km):
    """UAV-1 flies east along the middle, UAV-2 north along x = ``north_start_km[0]``."""
    mid = size_km / 2
    return scenario_from([((0.0, mid), (size_km, mid)),
                          (north_start_km, (north_start_km[0], size_km))],
                         width_km=size_km, height_km=size_km)


def _straight(u) -> bool:
    return u.chosen.length_km == pytest.approx(
        float(np.hypot(*(u.chosen.waypoints_km[-1] - u.chosen.waypoints_km[0]))), rel=1e-9)


def test_two_uavs_crossing_at_the_same_instant_are_separated():
    sc = _crossing((15.0, 0.0), 30.0)  # both at (15, 15) half way, at the same time
    unseparated = plan_team(with_planner(sc, deconfliction="none"))
    assert unseparated.min_separation_km < 0.1
    plan = plan_team(sc)
    assert plan.status == "ok" and plan.violations == ()
    assert plan.min_separation_km >= sc.planner.separation_km - 1e-9
    team = S.check_team([u.motion for u in plan.uavs], sc.planner.separation_km)
    assert team.violations == () and team.min_separation_km >= 1.0 - 1e-9
    assert plan.eta_s >= unseparated.eta_s
    assert_tracks_follow_the_plan(plan)


def test_the_same_crossing_60_s_apart_is_left_as_it_is():
    # UAV-1 passes x = 18 a quarter of the way, UAV-2 passes y = 36 half way: both fly
    # 72 km to a common ETA of 240 s, so they pass the crossing 60 s apart
    sc = _crossing((18.0, 0.0), 72.0)
    plan = plan_team(sc)
    free = plan_team(with_planner(sc, deconfliction="none"))
    assert free.eta_s == pytest.approx(240.0)
    assert free.violations == () and free.min_separation_km > 10.0
    assert plan.status == "ok" and plan.eta_s == free.eta_s
    for u, v in zip(plan.uavs, free.uavs, strict=True):
        assert np.array_equal(u.chosen.nodes, v.chosen.nodes) and _straight(u)
        assert u.speed_mps == v.speed_mps and u.hold is None and u.timetable is None
    assert_tracks_follow_the_plan(plan)


def test_a_common_target_is_exempt_only_at_the_target():
    # converging at 28 degrees, flown straight in the two UAVs would be closer than 1 km
    # from 2 km out; only within 1 km of the target may they be that close
    sc = scenario_from([((0.0, 10.0), (20.0, 15.0)), ((0.0, 20.0), (20.0, 15.0))],
                       width_km=30.0, height_km=30.0)
    straight = plan_team(with_planner(sc, deconfliction="none"))
    assert straight.violations and {u.speed_mps for u in straight.uavs} == {300.0}
    # in conflict until 1 km (at 300 m/s, 10/3 s) before the target, not after
    assert max(v.t_to_s for v in straight.violations) == pytest.approx(
        straight.eta_s - 10.0 / 3.0, abs=1e-6)
    plan = plan_team(sc)
    assert plan.status == "ok" and plan.violations == ()
    a, b = (u.motion for u in plan.uavs)
    t = np.linspace(0.0, plan.eta_s, 40001)
    pa, pb = S.positions(a, t), S.positions(b, t)
    gap = np.hypot(*(pa - pb).T)
    near = np.hypot(*(pa - (20.0, 15.0)).T) <= 1.0
    assert np.nanmin(gap[~near]) >= 1.0 - 1e-6  # apart everywhere but at the target
    assert np.nanmin(gap) < 1.0  # at the target they do come together
    assert_tracks_follow_the_plan(plan)


@pytest.mark.parametrize("scenario", [crossing_scenario(2), random_scenario(3),
                                      builtin_scenario("paper_three_uav")],
                         ids=["crowded", "random", "paper"])
def test_plans_are_separated_and_their_tracks_follow_them(scenario):
    plan = plan_team(scenario)
    assert plan.violations == () and plan.status == "ok"
    team = S.check_team([u.motion for u in plan.uavs], scenario.planner.separation_km)
    assert team.violations == ()
    assert_tracks_follow_the_plan(plan)


def test_later_etas_tried_beside_the_earlier_give_the_same_plan(monkeypatch):
    """A team the earliest ETA cannot separate plans the same whether the later ETAs are
    tried in turn or on a second thread beside the earlier ones (as large teams do): each
    ETA starts from the candidates before the repair."""
    sc = crossing_scenario(1)
    etas = []
    at_eta = repair._at_eta
    monkeypatch.setattr(repair, "_at_eta", lambda *a: etas.append(a[2].eta_s) or at_eta(*a))
    monkeypatch.setattr(numba, "get_num_threads", lambda: 2)
    plans = []
    for nodes in (10 ** 9, 0):  # in turn, then beside each other
        monkeypatch.setattr(repair, "SPECULATE_NODES", nodes)
        etas.clear()
        plans.append(plan_team(sc, seed=1))
        assert len(etas) >= 2 and etas[1] > etas[0]  # it needs a later ETA
    a, b = (p.to_dict(include_scenario=False) for p in plans)
    for d in (a, b):
        d.pop("timing", None)
    assert a == b
    assert plans[1].violations == () and plans[1].eta_s > etas[0]


def test_nodes_mode_does_not_look_at_time():
    """The nodes rule is the pre-space-time planner: the separation distance and the speed
    profiles, which only the space-time rule reads, change nothing in its plans."""
    sc = with_planner(crossing_scenario(1), deconfliction="nodes", shortcut=False)
    plans = [plan_team(with_planner(sc, separation_km=s, speed_profiles=p), seed=3)
             for s, p in ((1.0, True), (3.0, False))]
    a, b = (p.to_dict(include_scenario=False) for p in plans)
    for d in (a, b):
        d.pop("timing", None), d.pop("conflicts"), d.pop("notes")
    assert a == b
    assert plans[0].shared_nodes == 0 and all(u.timetable is None for u in plans[0].uavs)


def _holding_at(plan, t_s) -> list[str]:
    return [u.id for u in plan.uavs if u.hold and u.speed_mps
            and u.departure_s <= t_s < u.departure_s + u.hold[0] * 2 * np.pi * u.hold[1]
            * 1000.0 / u.speed_mps]


def test_a_replan_keeps_separation_with_uavs_that_are_holding():
    sc = random_scenario(13, popups=(1, 3))
    mission = simulate(sc, seed=1)
    held = [t for k, (t, _, _) in enumerate(mission.plans)
            if k and _holding_at(mission.plans[k - 1].plan, t)]
    assert held, "the case needs a replan while a UAV flies its holding loops"
    assert mission.min_separation_km >= sc.planner.separation_km - 1e-9
    for _, _, plan in mission.plans:
        assert plan.violations == ()
        assert_tracks_follow_the_plan(plan)
