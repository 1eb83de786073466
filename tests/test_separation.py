"""Space-time separation: motions, exact closest approach, conflicts and their exemptions."""

from __future__ import annotations

import math

import naive
import numpy as np
import pytest

from uavplan import separation as S
from uavplan.planning import plan_team
from uavplan.smoothing import smooth_path

V_MAX_KMPS = 0.3  # the random motions fly at 200-300 m/s


def line(p, q, departure_s=0.0, speed_mps=250.0):
    return S.motion(smooth_path([p, q], 0.5), departure_s, speed_mps)


def random_legs(rng, box_km=6.0, n_legs=1, start=None, target=None):
    """Legs over a small box (so that UAVs meet), with corners, holding loops, speed
    profiles and switch times that cut legs short or leave a wait at their end."""
    legs = []
    t0 = float(rng.uniform(0.0, 20.0))
    for k in range(n_legs):
        pts = rng.uniform(0.0, box_km, (int(rng.integers(2, 6)), 2))
        if k == 0 and start is not None:
            pts[0] = start
        if k > 0:  # where the UAV is at the switch (at the end of its leg if it is done)
            last = legs[-1].trajectory
            at = naive.legs_positions(legs, [t0])[0]
            pts[0] = last.at(last.length_km) if np.isnan(at).any() else at
        if k == n_legs - 1 and target is not None:
            pts[-1] = target
        loops = int(rng.integers(0, 2)) if k == 0 else 0
        traj = smooth_path(pts, rng.uniform(0.3, 1.5), hold_loops=loops,
                           hold_radius_km=rng.uniform(0.5, 2.0), hold_clockwise=rng.random() < 0.5)
        n_speeds = int(rng.integers(1, 4))
        speeds = rng.uniform(200.0, 300.0, n_speeds)
        froms = np.concatenate([[0.0], np.sort(rng.uniform(0.0, traj.length_km, n_speeds - 1))])
        if n_speeds == 1 and rng.random() < 0.5:
            legs.append(S.Leg(traj, t0, float(speeds[0])))
        else:
            legs.append(S.Leg(traj, t0, speeds, froms))
        t0 += float(rng.uniform(5.0, 40.0))
    return legs


def random_motion(rng, **kw):
    legs = random_legs(rng, n_legs=int(rng.integers(1, 4)), **kw)
    return legs, S.mission_motion(legs)


# -- motions and tracks -----------------------------------------------------------------------


def test_positions_follow_the_legs():
    rng = np.random.default_rng(1)
    for _ in range(20):
        legs, m = random_motion(rng)
        t = np.linspace(legs[0].t0_s - 5.0, m[-1, 8] + 5.0, 2001)
        mine, twin = S.positions(m, t), naive.legs_positions(legs, t)
        assert np.array_equal(np.isnan(mine), np.isnan(twin))
        ok = ~np.isnan(twin[:, 0])
        assert np.abs(mine[ok] - twin[ok]).max() < 1e-9
        assert np.allclose(S.positions(m, t[0]), legs[0].trajectory.at(0.0))  # waiting
        assert np.isnan(S.positions(m, m[-1, 8] + 1e-6)).all()  # gone


def test_track_is_on_the_path_at_speed_times_time():
    traj = smooth_path([(0, 0), (6, 0), (6, 6), (0, 9)], 1.0, hold_loops=2, hold_radius_km=1.5)
    tr = S.track(S.motion(traj, 30.0, 240.0), step_s=1.0)
    assert tr[0, 0] == 30.0 and tr[-1, 0] == pytest.approx(30.0 + traj.length_km / 0.24)
    assert np.diff(tr[:, 0]).max() <= 1.0 + 1e-9 and np.diff(tr[:, 0]).min() > 0
    assert np.abs(tr[:, 1:] - traj.at(0.24 * (tr[:, 0] - 30.0))).max() < 1e-9
    # every piece boundary, holding loops included, is a track point
    for s in traj.cum_km:
        assert np.abs(tr[:, 0] - (30.0 + s / 0.24)).min() < 1e-9


def test_track_with_a_speed_profile_and_legs():
    rng = np.random.default_rng(2)
    for _ in range(10):
        legs, m = random_motion(rng)
        tr = S.track(m, step_s=0.5)
        assert np.diff(tr[:, 0]).max() <= 0.5 + 1e-9
        assert np.abs(tr[:, 1:] - naive.legs_positions(legs, tr[:, 0])).max() < 1e-9
        bounds = naive.legs_boundaries(legs)
        bounds = bounds[(bounds >= tr[0, 0]) & (bounds <= tr[-1, 0])]
        assert all(np.abs(tr[:, 0] - b).min() < 1e-9 for b in bounds)


def test_bad_motions_are_refused():
    traj = smooth_path([(0, 0), (5, 0)], 0.5)
    with pytest.raises(ValueError, match="speed_mps"):
        S.motion(traj, 0.0, 0.0)
    with pytest.raises(ValueError, match="speed_from_km"):
        S.motion(traj, 0.0, [200.0, 250.0], [1.0, 2.0])
    with pytest.raises(ValueError, match="out of order"):
        S.mission_motion([S.Leg(traj, 10.0, 200.0), S.Leg(traj, 5.0, 200.0)])
    with pytest.raises(ValueError, match="separation_km"):
        S.check_team([line((0, 0), (1, 0))] * 2, 0.0)


# -- closest approach --------------------------------------------------------------------------


def test_closest_approach_agrees_with_dense_sampling():
    rng = np.random.default_rng(3)
    step = 0.01
    # sampling misses the least distance by at most half a step of relative motion
    sampling_km = 2 * V_MAX_KMPS * step / 2
    for _ in range(30):
        legs_a, a = random_motion(rng)
        legs_b, b = random_motion(rng)
        t, pa, pb, d = naive.sampled_distances(legs_a, legs_b, step)
        got = S.closest_approach(a, b)
        assert got.distance_km <= d.min() + 1e-9
        assert got.distance_km >= d.min() - sampling_km
        at_a, at_b = naive.legs_positions(legs_a, [got.t_s])[0], naive.legs_positions(
            legs_b, [got.t_s])[0]
        assert math.dist(at_a, at_b) == pytest.approx(got.distance_km, abs=1e-9)
        assert np.allclose(got.at_km, (at_a + at_b) / 2, atol=1e-9)


def test_crossing_at_the_same_instant_is_a_violation_at_the_crossing():
    a = line((0, 0), (10, 0))
    b = line((5, -5), (5, 5))
    (v,) = S.pair_violations(a, b, 1.0)
    assert v.distance_km < 1e-9 and v.t_s == pytest.approx(20.0)
    assert np.allclose(v.at_km, (5, 0))
    # closing at 250 * sqrt(2) m/s: closer than 1 km for 1 / 0.3536 s either side
    assert v.t_from_s == pytest.approx(20 - 1 / (0.25 * math.sqrt(2)), abs=1e-6)
    assert v.t_to_s == pytest.approx(20 + 1 / (0.25 * math.sqrt(2)), abs=1e-6)


def test_the_same_crossing_60_s_apart_is_no_violation():
    a = line((0, 0), (10, 0))
    b = line((5, -5), (5, 5), departure_s=60.0)
    assert S.pair_violations(a, b, 1.0) == []
    team = S.check_team([a, b], 1.0)
    assert team.violations == ()
    # while A flies, B waits at its start 5 km below the crossing; then A is gone
    assert team.min_separation_km == pytest.approx(5.0)


def test_a_uav_waiting_at_its_start_is_hit():
    waiting = line((5, 0), (5, 10), departure_s=60.0)
    flying = line((0, 0), (10, 0))
    (v,) = S.pair_violations(waiting, flying, 1.0)
    assert v.t_s == pytest.approx(20.0) and v.distance_km < 1e-9
    assert np.allclose(v.at_km, (5, 0))


def test_after_arrival_a_uav_is_gone():
    arrived = line((0, 0), (5, 0))  # at (5, 0) from t = 20 s
    later = line((5, -5), (5, 5), departure_s=20.0)  # over (5, 0) at t = 40 s
    assert S.pair_violations(arrived, later, 1.0) == []
    assert S.closest_approach(arrived, later).t_s <= 20.0


# -- exemptions ----------------------------------------------------------------------------------


def test_a_common_target_is_exempt_only_at_the_target():
    # from the west and from the south, arriving together
    a = line((0, 0), (10, 0))
    b = line((10, -10), (10, 0))
    assert S.pair_violations(a, b, 1.0) == []
    assert S.closest_approach(a, b).distance_km < 1e-9  # they do meet, at the target
    # exempt once both are inside the target's disc: until then at least sqrt(2) km apart
    assert S.min_separation_km([a, b], 1.0) == pytest.approx(math.sqrt(2))
    # sharing the target does not excuse meeting on the way there
    c = S.motion(smooth_path([(5, -5), (5, 5), (10, 5), (10, 0)], 0.5), 0.0, 250.0)
    (v,) = S.pair_violations(a, c, 1.0)
    assert v.t_s == pytest.approx(20.0) and np.allclose(v.at_km, (5, 0), atol=1e-6)


def test_a_common_start_is_exempt_only_at_departure():
    # leaving at right angles: never closer than 1 km once outside the start's disc
    a = line((0, 0), (10, 0))
    b = line((0, 0), (0, 10))
    assert S.pair_violations(a, b, 1.0) == []
    assert S.min_separation_km([a, b], 1.0) == pytest.approx(math.sqrt(2))
    # B waits at the start while A flies a holding loop that leaves the disc and comes back
    loop = S.motion(smooth_path([(0, 0), (10, 0)], 0.5, hold_loops=1, hold_radius_km=2.0),
                    0.0, 250.0)
    waiting = line((0, 0), (0, 10), departure_s=80.0)
    (v,) = S.pair_violations(loop, waiting, 1.0)
    loop_s = 2 * math.pi * 2.0 / 0.25
    assert v.t_s == pytest.approx(loop_s, abs=1e-6) and v.distance_km < 1e-9
    assert v.t_from_s > 0.0


def test_prepared_pairs_agree_with_the_team_check():
    """The repair's check of one motion against many (``Prepared``, ``approach_km``) finds
    the least non-exempt distance the team check finds, shared starts and targets
    included."""
    rng = np.random.default_rng(8)
    sep = 1.0
    for k in range(40):
        start, target = rng.uniform(0.0, 6.0, (2, 2))
        a = random_motion(rng, start=start if k % 2 else None,
                          target=target if k % 4 > 1 else None)[1]
        b = random_motion(rng, start=start, target=target)[1]
        got = S.approach_km(S.Prepared(a, sep), S.Prepared(b, sep))
        want = S.min_separation_km([a, b], sep)
        assert (got is None) == (want is None)
        if got is not None:
            assert got == pytest.approx(want, abs=S.TOL_KM)
            assert got == S.closest_approach(a, b, sep).distance_km


def test_pair_conflicts_agree_with_dense_sampling():
    rng = np.random.default_rng(4)
    step, sep = 0.01, 1.0
    sampling_km = V_MAX_KMPS * step
    seen = 0
    for k in range(24):
        legs_a, a = random_motion(rng)
        shared = {"start": legs_a[0].trajectory.at(0.0)} if k % 3 == 0 else {}
        if k % 2 == 0:
            last = legs_a[-1].trajectory
            shared["target"] = last.at(last.length_km)
        legs_b, b = random_motion(rng, **shared)
        least, runs = naive.sampled_conflicts(legs_a, legs_b, sep, step)
        got = S.pair_violations(a, b, sep)
        exact = S.closest_approach(a, b, sep)
        if least is None:
            assert exact is None
        else:
            assert least - 1.5 * sampling_km <= exact.distance_km <= least + 1e-9
        # every conflicting sample is inside a reported conflict, at least as close
        for t_first, t_last, d, _ in runs:
            (v,) = [v for v in got if v.t_from_s - 1e-6 <= t_first <= v.t_to_s + 1e-6]
            assert t_last <= v.t_to_s + 1e-6 and v.distance_km <= d + 1e-9
        # every conflict deeper than the sampling error shows in the samples
        for v in got:
            if v.distance_km < sep - sampling_km:
                assert any(v.t_from_s - 1e-6 <= r[0] <= v.t_to_s + 1e-6
                           and r[2] <= v.distance_km + sampling_km for r in runs)
        seen += len(got)
    assert seen > 10


# -- the team --------------------------------------------------------------------------------


def test_team_finds_the_pairwise_conflicts():
    rng = np.random.default_rng(5)
    starts = rng.uniform(0.0, 20.0, (6, 2))
    targets = rng.uniform(0.0, 20.0, (6, 2))
    motions = []
    for k in range(30):
        legs = random_legs(rng, box_km=20.0, n_legs=int(rng.integers(1, 3)),
                           start=starts[k % 6] if k % 4 == 0 else None,
                           target=targets[k % 6] if k % 3 == 0 else None)
        motions.append(S.mission_motion(legs))
    ids = [f"UAV-{k}" for k in range(30)]
    team = S.check_team(motions, 1.0, ids=ids)
    pairwise, least = [], math.inf
    for i in range(30):
        for j in range(i + 1, 30):
            for v in S.pair_violations(motions[i], motions[j], 1.0):
                pairwise.append(((ids[i], ids[j]), v))
            c = S.closest_approach(motions[i], motions[j], 1.0)
            if c is not None:
                least = min(least, c.distance_km)
    assert len(pairwise) > 10
    got = sorted(team.violations, key=lambda v: (v.uavs, v.t_from_s))
    want = sorted(pairwise, key=lambda x: (x[0], x[1].t_from_s))
    assert len(got) == len(want)
    for v, (pair, w) in zip(got, want, strict=True):
        assert v.uavs == pair
        assert v.distance_km == pytest.approx(w.distance_km, abs=2e-9)
        assert v.t_from_s == pytest.approx(w.t_from_s, abs=1e-5)
        assert v.t_to_s == pytest.approx(w.t_to_s, abs=1e-5)
    assert team.min_separation_km == pytest.approx(least, abs=2e-9)
    assert team.min_separation_km == pytest.approx(min(v.distance_km for v in got), abs=2e-9)
    assert S.min_separation_km(motions, 1.0) == pytest.approx(least, abs=2e-9)


def test_a_team_far_apart_has_its_least_distance_and_no_conflict():
    rng = np.random.default_rng(6)
    motions = []
    for k in range(8):  # each in its own 4 km box, 4 km from the next one
        pts = rng.uniform(0.0, 4.0, (4, 2)) + [8.0 * k, 0.0]
        motions.append(S.motion(smooth_path(pts, 1.0), rng.uniform(0.0, 20.0), 250.0))
    team = S.check_team(motions, 1.0)
    assert team.violations == ()
    pairs = [(i, j) for i in range(8) for j in range(i + 1, 8)]
    least = min(S.closest_approach(motions[i], motions[j], 1.0).distance_km for i, j in pairs)
    assert team.min_separation_km == pytest.approx(least, abs=2e-9)
    assert team.min_separation_km > 1.0


def test_team_of_planned_uavs(paper, paper_mesh):
    plan = plan_team(paper, paper_mesh)
    motions = [S.plan_motion(u) for u in plan.uavs]
    team = S.check_team(motions, 1.0, ids=[u.id for u in plan.uavs])
    # no shared starts or targets here: the exact least distance bounds the sampled one
    t = np.arange(0.0, max(u.arrival_s for u in plan.uavs), 0.5)
    pos = np.stack([S.positions(m, t) for m in motions])
    approx = min(float(np.nanmin(np.hypot(*(pos[i] - pos[j]).T)))
                 for i in range(len(pos)) for j in range(i + 1, len(pos)))
    assert approx - 2 * 0.3 * 0.25 <= team.min_separation_km <= approx + 1e-9
    assert set(team.closest.uavs) <= {u.id for u in plan.uavs}


def test_holding_loops_are_checked_to_their_full_extent():
    # a 1 km loop; UAVs pass 0.97 km west of its westmost point around the time it is there,
    # which is inside a time bucket, not at one of its ends (the far UAV sets the clock)
    loop = S.motion(smooth_path([(0, 0), (10, 0)], 0.3, hold_loops=4, hold_radius_km=1.0),
                    2.0, 250.0)
    far = line((50, 50), (60, 50))
    passing = [line((-1.97, -5.0), (-1.97, 5.0), departure_s=19.0 + 0.5 * k) for k in range(13)]
    team = S.check_team([loop, far, *passing], 1.0)
    with_loop = [v for v in team.violations if 0 in v.uavs]  # (the others meet each other)
    pairwise = [v for p in passing for v in S.pair_violations(loop, p, 1.0)]
    assert len(pairwise) > 5
    assert all(0.97 - 1e-6 < v.distance_km < 1.0 for v in pairwise)
    assert sorted(v.distance_km for v in with_loop) == pytest.approx(
        sorted(v.distance_km for v in pairwise), abs=2e-9)
