"""What a UAV can fly: turn radius at a speed, bank and load factor, timing, the verdict."""

from __future__ import annotations

import math

import naive
import numpy as np
import pytest
from test_smoothing import random_case

from uavplan.flight import (
    G_MPS2,
    FlownPath,
    Timing,
    TurnLimit,
    _Fillets,
    _turn_screen,
    envelope,
    verdict,
)
from uavplan.mesh import Mesh
from uavplan.scenario import ScenarioError, builtin_scenario, parse_scenario
from uavplan.smoothing import smooth_path
from uavplan.threats import ThreatDisc

SMALL = TurnLimit((18.0, 30.0), 30.0, 0.0)
PAPER = TurnLimit((200.0, 300.0), None, 0.5)


def uav_data(**extra):
    return {"id": "A", "start_km": [1, 1], "target_km": [5, 5], "speed_mps": [18, 30], **extra}


def scenario_data(**uav):
    return {"region": {"width_km": 6, "height_km": 6, "spacing_km": 0.1},
            "uavs": [uav_data(**uav)]}


# -- the limit ----------------------------------------------------------------------------------

def test_turn_radius_follows_the_square_of_the_speed():
    assert SMALL.radius_km(30.0) == pytest.approx(0.159, abs=5e-4)
    assert SMALL.radius_km(30.0) == pytest.approx(30.0**2 / (G_MPS2 * math.tan(math.pi / 6)) / 1e3)
    assert SMALL.radius_km(15.0) == pytest.approx(SMALL.radius_km(30.0) / 4)
    assert SMALL.planning_radius_km == SMALL.radius_km(30.0)
    floored = TurnLimit((18.0, 30.0), 30.0, 0.1)
    assert floored.radius_km(18.0) == 0.1 and floored.radius_km(30.0) == SMALL.radius_km(30.0)
    assert PAPER.radius_km(200.0) == PAPER.radius_km(300.0) == 0.5


def test_scenario_bank_limit_and_its_floor():
    sc = builtin_scenario("small_fixed_wing")
    assert [u.max_bank_deg for u in sc.uavs] == [30.0] * 3
    limit = TurnLimit.of(sc.uavs[0])
    assert limit.min_radius_km == 0.0  # not written: no floor
    assert limit.radius_km(30.0) == pytest.approx(0.159, abs=5e-4)
    # a dump read back keeps min_turn_radius_km unwritten, so still no floor
    again = parse_scenario(sc.model_dump(mode="json"))
    assert TurnLimit.of(again.uavs[0]) == limit
    written = parse_scenario(scenario_data(max_bank_deg=30, min_turn_radius_km=0.08))
    assert TurnLimit.of(written.uavs[0]).min_radius_km == 0.08
    assert TurnLimit.of(parse_scenario(written.model_dump()).uavs[0]).min_radius_km == 0.08
    # without a bank limit: today's fixed radius, and the dump as before
    plain = builtin_scenario("paper_three_uav")
    assert TurnLimit.of(plain.uavs[0]) == PAPER
    assert plain.model_dump()["uavs"][0]["min_turn_radius_km"] == 0.5
    assert plain.planner.shortcut is True


@pytest.mark.parametrize(("field", "value", "message"), [
    ("max_bank_deg", 0, "uavs[0].max_bank_deg: Input should be greater than 0 (got 0)"),
    ("max_bank_deg", 90, "uavs[0].max_bank_deg: Input should be less than or equal to 85 "
                         "(got 90)"),
    ("max_bank_deg", "steep", "uavs[0].max_bank_deg: Input should be a valid number"),
])
def test_a_bad_bank_limit_is_one_line_naming_it(field, value, message):
    with pytest.raises(ScenarioError) as err:
        parse_scenario(scenario_data(**{field: value}), "s.yaml")
    assert str(err.value).startswith(f"s.yaml: {message}")
    assert "\n" not in str(err.value)


def test_a_bad_shortcut_switch_is_one_line_naming_it():
    data = scenario_data()
    data["planner"] = {"shortcut": "sometimes"}
    with pytest.raises(ScenarioError, match=r"^s.yaml: planner.shortcut: .*\(got \"sometimes\"\)$"):
        parse_scenario(data, "s.yaml")


# -- bank and load factor -----------------------------------------------------------------------

def test_bank_and_load_factor_agree_with_curvature_measured_on_the_shape():
    rng = np.random.default_rng(3)
    for k in range(25):
        pts = np.cumsum(rng.uniform(-3, 3, size=(int(rng.integers(3, 7)), 2)), axis=0)
        radius = float(rng.uniform(0.2, 1.0))
        traj = smooth_path(pts, radius, k % 3, 0.8, bool(k % 2))
        if traj.min_radius_km is None:
            continue
        speed = float(rng.uniform(20, 300))
        got = envelope(traj, speed)
        bank, r_min = naive.turn_envelope(traj, lambda s, v=speed: v, 0.002)
        assert got.min_radius_km == pytest.approx(r_min, rel=1e-6)
        assert got.max_bank_deg_flown == pytest.approx(bank, rel=1e-6)
        assert got.max_load_factor == pytest.approx(1 / math.cos(math.radians(bank)), rel=1e-6)
        # a speed profile: each arc judged at its own speed
        per_piece = rng.uniform(20, 300, size=len(traj.pieces))

        def speed_at(s, traj=traj, v=per_piece):
            return v[min(np.searchsorted(traj.cum_km, s, side="right") - 1, len(v) - 1)]

        got = envelope(traj, per_piece)
        bank, _ = naive.turn_envelope(traj, speed_at, 0.002)
        assert got.max_bank_deg_flown == pytest.approx(bank, rel=1e-6)


def test_straight_flight_needs_no_bank():
    got = envelope(smooth_path([(0, 0), (3, 3)], 0.5), 250.0)
    assert (got.max_bank_deg_flown, got.max_load_factor, got.min_radius_km) == (0.0, 1.0, None)


def test_today_s_fixed_radius_at_paper_speeds_needs_many_g():
    traj = smooth_path([(0, 0), (5, 0), (10, 5)], 0.5)
    assert envelope(traj, 300.0).max_load_factor == pytest.approx(
        math.hypot(1, 300.0**2 / (G_MPS2 * 500.0)))
    assert envelope(traj, 300.0).max_load_factor > 18


# -- timing ---------------------------------------------------------------------------------------

def flown(seed, limit=SMALL, shortcuts=True):
    mesh, pts, _ = random_case(seed)
    return mesh, FlownPath.plan(pts, mesh, limit, shortcuts)


def test_speed_times_time_is_the_flown_length():
    """The speed / radius / length circle is closed to 1e-9, and no corner is filleted
    tighter than the speed allows where its legs have room."""
    flyable = 0
    for seed in range(40):
        mesh, path = flown(seed)
        lo, hi = path.window_s()
        assert lo <= hi
        for flight_s in np.linspace(lo, hi, 7):
            timing = path.speed_for(float(flight_s))
            traj = path.trajectory(timing)
            assert timing.speed_mps * flight_s == pytest.approx(traj.length_km * 1000, rel=1e-9)
            assert 18 * (1 - 1e-9) <= timing.speed_mps <= 30 * (1 + 1e-9)
            assert timing.radius_km >= SMALL.radius_km(timing.speed_mps) * (1 - 1e-12)
            if verdict(traj, timing.speed_mps, SMALL).flyable:
                flyable += 1
                assert envelope(traj, timing.speed_mps).max_bank_deg_flown <= 30 + 1e-6
    assert flyable > 0.75 * 40 * 7


def test_window_is_every_time_some_speed_flies():
    mesh, path = flown(5)
    lo, hi = path.window_s()
    times = [path.length_km(v) * 1000 / v for v in np.linspace(18, 30, 50)]
    assert np.all(np.diff(times) < 0)  # L(v) / v decreases
    assert times[0] == pytest.approx(hi) and times[-1] == pytest.approx(lo)
    # outside the window the speed stops at the range's ends, as without a bank limit
    assert path.speed_for(lo * 0.5) == Timing(30.0, SMALL.radius_km(30.0))
    assert path.speed_for(hi * 2.0) == Timing(18.0, SMALL.radius_km(18.0))


def test_holding_loops_use_the_radius_of_their_speed():
    for seed in range(30):
        mesh, path = flown(seed)
        first = path.hold_from_s()
        assert first >= path.window_s()[0]
        for flight_s in (first, first * 1.01, max(first, path.window_s()[1] * 1.5), first * 4):
            timing = path.hold_for(flight_s)
            assert timing.hold_loops >= 1
            assert timing.hold_radius_km >= SMALL.radius_km(timing.speed_mps) * (1 - 1e-9)
            assert timing.radius_km == SMALL.radius_km(timing.speed_mps)
            traj = path.trajectory(timing)
            assert timing.speed_mps * flight_s == pytest.approx(traj.length_km * 1000, rel=1e-9)
            loops = [p for p in verdict(traj, timing.speed_mps, SMALL).problems
                     if p.radius_km == timing.hold_radius_km]
            assert not loops
        with pytest.raises(ValueError):
            path.hold_for(first * 0.9)


def test_the_closed_form_length_is_the_trajectory_s():
    for seed in range(60):
        _, pts, _ = random_case(seed)
        model = _Fillets.of(pts)
        for r in (0.01, 0.1, 0.3, 1.0, 5.0):
            assert model.length_km(r) == pytest.approx(smooth_path(pts, r).length_km,
                                                       rel=1e-12, abs=1e-12)


def test_the_first_holding_time_is_the_least_over_the_speeds():
    for seed in range(30):
        _, path = flown(seed)
        speeds = np.linspace(18.0, 30.0, 2001)
        dense = min(path._hold_time(float(v)) for v in speeds)
        assert path.hold_from_s() <= dense * (1 + 1e-12)
        assert path.hold_from_s() >= dense * (1 - 1e-6)


def test_without_a_bank_limit_timing_is_today_s():
    """Eq. 4's window, speed L / T clamped to the range, and the holding plan of the fixed
    radius, bit for bit."""
    for seed in range(30):
        mesh, path = flown(seed, PAPER, shortcuts=False)
        length = smooth_path(path.waypoints_km, 0.5).length_km
        m = length * 1000.0
        assert path.window_s() == (m / 300.0, m / 200.0)
        assert path.hold_from_s() == (length + 2.0 * math.pi * 0.5) * 1000.0 / 300.0
        for flight_s in (m / 350, m / 250, m / 150):
            assert path.speed_for(flight_s) == Timing(min(max(m / flight_s, 200.0), 300.0), 0.5)
        flight_s = m / 150
        loop = 2.0 * math.pi * 0.5
        v = min(max(200.0, (length + loop) * 1000.0 / flight_s), 300.0)
        extra = v * flight_s / 1000.0 - length
        loops = max(1, int(math.floor(extra / loop + 1e-12)))
        assert path.hold_for(flight_s) == Timing(v, 0.5, loops, extra / (2.0 * math.pi * loops))


def test_without_bank_limit_or_shortcuts_the_trajectory_is_today_s_bit_for_bit():
    for seed in range(200):
        mesh, pts, radius = random_case(seed)
        limit = TurnLimit((200.0, 300.0), None, radius)
        path = FlownPath.plan(pts, mesh, limit, shortcuts=False)
        for timing, hold in ((path.speed_for(1e3), (0, 0.0, False)),
                             (Timing(250.0, radius, 2, 0.7), (2, 0.7, True))):
            traj = path.trajectory(timing, hold_clockwise=hold[2])
            pieces, cum = naive.smooth_pieces(pts, radius, *hold)
            assert np.array_equal(traj.pieces, pieces) and np.array_equal(traj.cum_km, cum)


# -- the verdict ---------------------------------------------------------------------------------

def test_the_turn_screen_matches_its_twin():
    """Only the arcs it flags are looked at closely: it must miss none the twin finds."""
    rng = np.random.default_rng(7)
    for seed in range(40):
        _, pts, radius = random_case(seed)
        hold = (2, 0.7, bool(seed % 2)) if seed % 3 == 0 else (0, 0.0, False)
        traj = smooth_path(pts, radius, *hold)
        arcs = traj.pieces[traj.pieces[:, 0] == 1]
        need = rng.uniform(0.5, 1.5, len(arcs)) * np.maximum(arcs[:, 5], 1e-3)
        threats = np.column_stack([rng.uniform(0, 10, (12, 2)), rng.uniform(0.1, 2.0, 12)])
        tight, near = _turn_screen(arcs, need, threats, 1e-9)
        want_tight, want_near = naive.turn_screen(arcs, need, threats, 1e-9)
        assert np.array_equal(tight, want_tight)
        # the kernel's reach has a hair of slack (1e-9 relative) for rounding
        assert np.all(near | ~want_near)
        assert near.sum() <= want_near.sum() + 2


def test_the_fastest_flyable_speed_is_where_the_turns_stop_fitting():
    """Slower, the turns fit; a little faster, they do not (the verdict at both)."""
    inside = 0
    for seed in range(60):
        mesh, path = flown(seed, shortcuts=seed % 2 == 0)
        v = path.fastest_flyable_mps(mesh.threats)

        def ok(speed, path=path, mesh=mesh):
            traj = path.trajectory(Timing(speed, SMALL.radius_km(speed)))
            return verdict(traj, speed, SMALL, mesh.threats).flyable

        if v == 30.0:
            assert ok(30.0)
        elif v == 0.0:
            assert not ok(18.0)
        else:
            inside += 1
            assert ok(v) and ok(0.5 * (18.0 + v) if v > 18.0 else v)
            assert not ok(min(30.0, v * 1.001))
    assert inside >= 5


def test_a_corner_too_tight_for_the_speed_is_reported_with_the_bank_it_needs():
    # 0.1 km zig-zag legs cannot hold the 0.159 km arcs of 30 m/s
    pts = np.array([(0, 0), (0.1, 0.1), (0.2, 0.1), (0.3, 0.2), (0.4, 0.2)])
    traj = smooth_path(pts, SMALL.radius_km(30.0))
    got = verdict(traj, 30.0, SMALL)
    assert not got.flyable
    assert {p.reason for p in got.problems} == {"radius"}
    # the two corners that share a 0.1 km leg; the last one has room
    assert np.allclose([p.corner_km for p in got.problems], pts[1:3])
    for p in got.problems:
        assert p.radius_km < SMALL.radius_km(30.0)
        assert p.needed_bank_deg == pytest.approx(
            math.degrees(math.atan(900 / (G_MPS2 * p.radius_km * 1000))))
        assert p.needed_bank_deg > 30
    # slow enough, the same shape is flyable at the radius that speed allows
    slow = smooth_path(pts, SMALL.radius_km(18.0))
    assert verdict(slow, 18.0, SMALL).flyable
    assert not verdict(slow, 30.0, SMALL).flyable


def test_an_arc_that_cuts_into_a_threat_its_corner_avoids_is_reported():
    corner = np.array([(0, 0), (5, 0), (5, 5)], float)
    # a threat just inside the corner: clear of both legs, not of a 2 km arc
    threat = ThreatDisc(4.6, 0.4, 0.3, 1.0)
    traj = smooth_path(corner, 2.0)
    limit = TurnLimit((200.0, 300.0), None, 2.0)
    got = verdict(traj, 250.0, limit, [threat])
    assert not got.flyable
    (p,) = got.problems
    assert p.reason == "threat" and p.threat == 0
    assert p.corner_km == pytest.approx((5.0, 0.0))
    # the bank it needs: that of the widest arc that misses the threat, which indeed misses
    r_clear = 250.0**2 / (G_MPS2 * math.tan(math.radians(p.needed_bank_deg))) / 1000
    assert 0 < r_clear < 2.0
    assert verdict(smooth_path(corner, r_clear * 0.999), 250.0,
                   TurnLimit((200.0, 300.0), None, r_clear * 0.99), [threat]).flyable
    assert not verdict(smooth_path(corner, r_clear * 1.01), 250.0,
                       TurnLimit((200.0, 300.0), None, r_clear), [threat]).flyable
    # a threat the corner itself crosses is not the arc's fault
    assert verdict(traj, 250.0, limit, [ThreatDisc(5.0, 0.0, 0.3, 1.0)]).flyable


def test_shortcuts_make_small_fixed_wing_paths_flyable_at_any_speed_in_range():
    """Corners are fitted at the top speed's radius, so the flown trajectory takes the
    radius of any slower speed too."""
    flyable = 0
    for seed in range(40):
        mesh, path = flown(seed)
        lo, hi = path.window_s()
        results = []
        for flight_s in (lo, 0.5 * (lo + hi), hi):
            timing = path.speed_for(flight_s)
            results.append(verdict(path.trajectory(timing), timing.speed_mps, SMALL,
                                   mesh.threats).flyable)
        if results[0]:  # flyable at the top speed: at every slower one too
            assert all(results), seed
        flyable += results[0]
    assert flyable >= 30


def test_a_mesh_zigzag_at_small_fixed_wing_size_is_not_flyable_until_shortcut():
    sc = builtin_scenario("small_fixed_wing")
    mesh = Mesh.from_scenario(sc)
    zig = np.array([(1.0 + 0.1 * k, 1.0 + 0.1 * ((k + 1) // 2)) for k in range(12)])
    for shortcuts, ok in ((False, False), (True, True)):
        path = FlownPath.plan(zig, mesh, SMALL, shortcuts)
        timing = path.speed_for(path.window_s()[0])
        assert verdict(path.trajectory(timing), timing.speed_mps, SMALL,
                       mesh.threats).flyable is ok
