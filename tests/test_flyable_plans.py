"""Team plans flown as a real aircraft can: turns at the radius of the speed, shortcuts, the
flyable verdict and the decider's preference for flyable candidates."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import scenario_from, with_planner

from uavplan import export
from uavplan.coordination import Option, decide
from uavplan.flight import TurnLimit, verdict
from uavplan.mesh import Mesh
from uavplan.planning import plan_team
from uavplan.scenario import builtin_scenario, parse_scenario
from uavplan.smoothing import smooth_path

FAST = {"ants": 10, "iterations": 8}


def small_class(uavs, threats=(), bank=30.0, **planner):
    """A 6 x 6 km scenario on a 0.1 km mesh of small fixed-wing UAVs (18-30 m/s)."""
    return parse_scenario({
        "name": "small-class",
        "region": {"width_km": 6, "height_km": 6, "spacing_km": 0.1},
        "threats": [{"center_km": list(c), "radius_km": r, "grade": g} for c, r, g in threats],
        "uavs": [{"id": f"UAV-{k + 1}", "start_km": list(s), "target_km": list(t),
                  "speed_mps": [18, 30], "max_bank_deg": bank}
                 for k, (s, t) in enumerate(uavs)],
        "planner": {**FAST, **planner},
    })


#: a long trip and a short one: the short one must hold to arrive with the other
HELD = [((0.5, 0.5), (1.5, 5.5)), ((4.0, 0.5), (4.6, 1.2))]


def flown_ok(plan):
    """speed x time is the flown length (holding loops included), to 1e-9."""
    for u in plan.uavs:
        d = u.to_dict(plan.threat_weight)
        assert d["flown_length_km"] == u.trajectory.length_km
        assert u.speed_mps * (u.arrival_s - u.departure_s) / 1000.0 == pytest.approx(
            d["flown_length_km"], rel=1e-9)


@pytest.fixture(scope="module")
def small():
    return with_planner(builtin_scenario("small_fixed_wing"), **FAST)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_every_uav_of_the_small_fixed_wing_scenario_plans_flyable(small, seed):
    plan = plan_team(small, seed=seed)
    assert plan.status == "ok"
    for u, spec in zip(plan.uavs, small.uavs, strict=True):
        d = u.to_dict(plan.threat_weight)
        assert d["flyable"] is True and d["unflyable"] == []
        assert d["max_bank_deg_flown"] <= spec.max_bank_deg + 1e-6
        assert d["max_load_factor"] <= 1.0 / math.cos(math.radians(spec.max_bank_deg)) + 1e-9
        # every arc at least the radius of the speed it is flown at
        r = u.trajectory.min_radius_km
        assert r is None or r >= TurnLimit.of(spec).radius_km(u.speed_mps) * (1 - 1e-9)
    flown_ok(plan)


def test_speed_times_time_is_the_flown_length_of_plan_team_output(small, paper):
    plans = [plan_team(small), plan_team(with_planner(paper, **FAST)),
             plan_team(small_class(HELD))]
    assert any(u.hold for u in plans[-1].uavs)
    for plan in plans:
        flown_ok(plan)


def test_holding_loops_have_the_radius_of_their_speed_and_are_exported_so():
    sc = small_class(HELD)
    plan = plan_team(sc)
    assert plan.status == "ok"
    long, short = plan.uavs
    assert long.hold is None and short.hold is not None
    loops, radius, _ = short.hold
    limit = TurnLimit.of(sc.uavs[1])
    assert radius >= limit.radius_km(short.speed_mps) * (1 - 1e-9)
    assert short.trajectory.pieces[0, 5] == radius  # the loops are flown first, at that radius
    assert verdict(short.trajectory, short.speed_mps, limit).flyable
    # the mission file's holding radius is the loops'
    rows = [line.split("\t") for line in
            export.wpl_text(plan.to_dict(), short.id).splitlines()[1:]]
    (loiter,) = [r for r in rows if int(r[3]) == export.MAV_CMD_NAV_LOITER_TURNS]
    assert int(float(loiter[4])) == loops
    assert abs(float(loiter[6])) == pytest.approx(radius * 1000.0, abs=1e-6)  # 8 decimals


#: UAV-1 must turn round a threat on its straight line, UAV-2 flies straight
ROUND = [((1.0, 1.0), (1.0, 5.0)), ((3.0, 1.0), (5.0, 5.0))]
ROUND_THREATS = [((1.0, 3.0), 0.6, 1.0)]


def test_a_uav_flies_its_turns_slow_enough_to_take_them():
    """At 3 degrees of bank a 30 m/s turn needs 1.75 km of radius, an 18 m/s one 0.63 km:
    UAV-1's candidates go round the threat on turns that only slower speeds can fly, and
    the decider times the one it takes so that they can."""
    plan = plan_team(small_class(ROUND, ROUND_THREATS, bank=3.0))
    u = plan.uavs[0]
    assert any(18.0 < c.fastest_flyable_mps < 30.0 for c in u.candidates)
    assert plan.status == "ok" and u.verdict.flyable
    assert u.speed_mps <= u.chosen.fastest_flyable_mps * (1 + 1e-9)
    assert not u.chosen.flyable  # the cheaper way round, flown slower


def test_a_team_that_cannot_fly_its_turns_says_so():
    """At 1 degree of bank (5.3 km at 30 m/s) no candidate of UAV-1 goes round the threat."""
    plan = plan_team(small_class(ROUND, ROUND_THREATS, bank=1.0))
    assert plan.status == "unflyable"
    bad = [u for u in plan.uavs if u.status == "unflyable"]
    assert bad
    for u in bad:
        d = u.to_dict(plan.threat_weight)
        assert d["flyable"] is False and d["unflyable"]
        assert all(p["needed_bank_deg"] > 3.0 for p in d["unflyable"])
        assert any(n.startswith(f"{u.id} cannot fly its trajectory") and "bank" in n
                   for n in plan.notes)
        # chosen only because none of its candidates is flyable
        assert not any(c.flyable for c in u.candidates)
    for u in plan.uavs:
        if u.status != "unflyable":
            assert u.verdict.flyable


def test_the_decider_prefers_a_dearer_flyable_set_to_a_cheaper_unflyable_one():
    sc = small_class(HELD)
    plan = plan_team(sc)
    options = [[Option(c.nodes, c.ranking_cost, c.trajectory.length_km, c.flight,
                       c.fastest_flyable_mps) for c in u.candidates] for u in plan.uavs]
    cheapest = [min(range(len(o)), key=lambda a, o=o: o[a].cost) for o in options]
    args = ([tuple(u.speed_mps) for u in sc.uavs], [0.5, 0.5], [0.0, 0.0],
            [int(u.chosen.nodes[0]) for u in plan.uavs],
            [int(u.chosen.nodes[-1]) for u in plan.uavs])
    if len(options[0]) < 2:
        pytest.skip("one candidate only")
    # the first UAV's cheapest candidate made unflyable: another is chosen
    marked = [[Option(o.nodes, o.cost, o.length_km, o.flight,
                      0.0 if (i, a) == (0, cheapest[0]) else o.flyable_below_mps)
               for a, o in enumerate(opts)] for i, opts in enumerate(options)]
    d = decide(marked, *args)
    assert d.choice[0] != cheapest[0]
    # every candidate of it unflyable: the cheapest again
    none = [[Option(o.nodes, o.cost, o.length_km, o.flight,
                    0.0 if i == 0 else o.flyable_below_mps) for o in opts]
            for i, opts in enumerate(options)]
    assert decide(none, *args).choice == decide(options, *args).choice


def test_without_a_bank_limit_or_shortcuts_plans_are_today_s(paper):
    """The trajectory is the smoother's of the waypoints, the windows and speeds Eq. 4's
    on its length, and the decider on flights decides as on lengths alone."""
    # the nodes rule: space-time separation may later the ETA and change speeds on the way
    for sc in (with_planner(paper, shortcut=False, deconfliction="nodes", **FAST),
               with_planner(scenario_from(
                   [((1, 1), (3, 10)), ((10, 1), (11, 2))]), shortcut=False,
                   deconfliction="nodes", **FAST)):
        mesh = Mesh.from_scenario(sc)
        plan = plan_team(sc, mesh)
        for u, spec in zip(plan.uavs, sc.uavs, strict=True):
            r = spec.min_turn_radius_km
            hold = u.hold or (0, 0.0, False)
            today = smooth_path(u.chosen.waypoints_km, r, *hold)
            assert np.array_equal(u.trajectory.pieces, today.pieces)
            vmin, vmax = spec.speed_mps
            for c in u.candidates:
                m = smooth_path(c.waypoints_km, r).length_km * 1000.0
                assert u.window_s(c) == (u.departure_s + m / vmax, u.departure_s + m / vmin)
                assert c.ranking_cost == c.planning_cost
            flight_s = plan.eta_s - u.departure_s
            m = u.chosen.trajectory.length_km * 1000.0
            if u.hold is None:
                assert u.speed_mps == min(max(m / flight_s, vmin), vmax)
            else:
                loop = 2.0 * math.pi * r
                v = min(max(vmin, (m / 1000.0 + loop) * 1000.0 / flight_s), vmax)
                extra = v * flight_s / 1000.0 - m / 1000.0
                loops = max(1, int(math.floor(extra / loop + 1e-12)))
                assert (u.speed_mps, u.hold[:2]) == (v, (loops, extra / (2 * math.pi * loops)))
        lengths_only = [[Option(c.nodes, c.ranking_cost, c.trajectory.length_km)
                         for c in u.candidates] for u in plan.uavs]
        flights = [[Option(c.nodes, c.ranking_cost, c.trajectory.length_km, c.flight)
                    for c in u.candidates] for u in plan.uavs]
        args = ([tuple(u.speed_mps) for u in sc.uavs], [u.min_turn_radius_km for u in sc.uavs],
                [0.0] * len(sc.uavs), [int(u.chosen.nodes[0]) for u in plan.uavs],
                [int(u.chosen.nodes[-1]) for u in plan.uavs])
        a, b = decide(lengths_only, *args), decide(flights, *args)
        assert (a.choice, a.eta_s, a.speed_mps, a.hold, a.windows) == (
            b.choice, b.eta_s, b.speed_mps, b.hold, b.windows)


def test_shortcuts_fly_shorter_and_arrive_no_later(paper):
    on, off = plan_team(paper), plan_team(with_planner(paper, shortcut=False))
    assert on.eta_s <= off.eta_s
    for u in on.uavs:
        d = u.to_dict(on.threat_weight)
        assert d["flown_cost"]["fuel"] == pytest.approx(d["flown_length_km"])
        # the mesh path and its Eq. 3 cost are reported as they are
        assert d["cost"]["fuel"] == u.chosen.length_km
    assert sum(u.trajectory.length_km for u in on.uavs) < sum(
        u.trajectory.length_km for u in off.uavs)


def test_results_carry_what_the_trajectory_asks_of_the_aircraft(paper):
    plan = plan_team(with_planner(paper, **FAST))
    for u in plan.to_dict()["uavs"]:
        assert {"flown_cost", "max_bank_deg_flown", "max_load_factor", "min_turn_radius_km",
                "flyable", "unflyable", "corners_km"} <= set(u)
        assert set(u["flown_cost"]) == {"total", "threat", "fuel", "inside_threat_km"}
        assert 0.0 <= u["flown_cost"]["inside_threat_km"] <= u["flown_cost"]["fuel"]
        if u["min_turn_radius_km"] is not None:  # the paper's 0.5 km at 200-300 m/s
            assert u["max_bank_deg_flown"] > 80 and u["max_load_factor"] > 6
        assert u["corners_km"][0] == u["waypoints_km"][0]
        assert u["corners_km"][-1] == u["waypoints_km"][-1]
