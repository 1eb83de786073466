"""The trajectory smoother (SPEC §5): corner arcs, radii, lengths."""

from __future__ import annotations

import math

import naive
import numpy as np
import pytest

from uavplan.smoothing import merge_collinear, smooth_path

LINE, ARC = 0, 1


def arcs(traj):
    """``(start, centre, radius, sweep, end)`` of every arc, from the documented pieces."""
    out = []
    for kind, x0, y0, cx, cy, r, sweep in traj.pieces:
        if kind == ARC:
            a0 = math.atan2(y0 - cy, x0 - cx)
            end = (cx + r * math.cos(a0 + sweep), cy + r * math.sin(a0 + sweep))
            out.append((np.array([x0, y0]), np.array([cx, cy]), r, sweep, np.array(end)))
    return out


def distance_to_segment(p, a, b):
    a, b, p = (np.asarray(v, dtype=float) for v in (a, b, p))
    t = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
    return float(np.hypot(*(p - (a + t * (b - a)))))


def assert_tangent(traj, pts):
    """Each arc starts on the segment into its corner and ends on the one out of it, with
    the radius to those points perpendicular to the segments (tangency)."""
    corners = arcs(traj)
    assert len(corners) == len(pts) - 2
    for k, (start, centre, r, _, end) in enumerate(corners):
        a, v, b = pts[k], pts[k + 1], pts[k + 2]
        assert distance_to_segment(start, a, v) < 1e-9
        assert distance_to_segment(end, v, b) < 1e-9
        assert abs(np.dot(start - centre, v - a)) < 1e-9 * np.hypot(*(v - a))
        assert abs(np.dot(end - centre, b - v)) < 1e-9 * np.hypot(*(b - v))
        assert np.hypot(*(start - centre)) == pytest.approx(r)
        assert np.hypot(*(end - centre)) == pytest.approx(r)


def assert_continuous(traj):
    """Every piece starts where the one before it ends."""
    for k in range(1, len(traj.pieces)):
        s = traj.cum_km[k]
        before = traj.at(np.nextafter(s, 0.0))
        assert np.hypot(*(traj.at(s) - before)) < 1e-6


def polyline_km(points):
    return float(np.hypot(*np.diff(points, axis=0).T).sum())


def test_straight_path_is_unchanged():
    pts = [(0, 0), (1, 1), (2, 2), (3, 3), (4, 4)]
    traj = smooth_path(pts, 0.5)
    assert traj.min_radius_km is None
    assert traj.length_km == pytest.approx(4 * math.sqrt(2))
    s = traj.sample(0.1)
    assert np.allclose(s[:, 0], s[:, 1])  # every sample on the line y = x
    assert np.allclose(s[0], [0, 0]) and np.allclose(s[-1], [4, 4])
    assert np.allclose(merge_collinear(pts), [(0, 0), (4, 4)])


def test_right_angle_corner_by_hand():
    # 5 km east, then 5 km north, radius 1: tangent points 1 km before and after the corner
    traj = smooth_path([(0, 0), (5, 0), (5, 5)], 1.0)
    (start, centre, r, sweep, end), = arcs(traj)
    assert r == pytest.approx(1.0)
    assert np.allclose(start, [4, 0]) and np.allclose(end, [5, 1])
    assert np.allclose(centre, [4, 1])
    assert sweep == pytest.approx(math.pi / 2)
    assert traj.length_km == pytest.approx(4 + math.pi / 2 + 4)


@pytest.mark.parametrize("radius", [0.3, 0.5, 1.2])
def test_arcs_are_tangent_with_the_minimum_radius_where_there_is_room(radius):
    # a mesh-like path: 45 and 90 degree corners, left and right, legs of 3 km and more
    pts = np.array([(0, 0), (3, 0), (6, 3), (6, 7), (3, 10), (6, 13), (10, 13)], dtype=float)
    traj = smooth_path(pts, radius)
    assert_tangent(traj, pts)
    assert_continuous(traj)
    assert traj.radii_km == pytest.approx([radius] * (len(pts) - 2))
    assert traj.min_radius_km == pytest.approx(radius)
    assert np.allclose(traj.at(0.0), pts[0]) and np.allclose(traj.at(traj.length_km), pts[-1])


def test_short_legs_shrink_the_radius_but_stay_tangent():
    # a 1 km zigzag cannot hold 2 km arcs
    pts = np.array([(0, 0), (1, 1), (2, 1), (3, 2), (4, 2)], dtype=float)
    traj = smooth_path(pts, 2.0)
    assert_tangent(traj, pts)
    assert_continuous(traj)
    assert 0 < traj.min_radius_km < 2.0


def test_length_matches_the_sampled_points():
    pts = np.array([(0, 0), (4, 0), (7, 3), (7, 8), (2, 13)], dtype=float)
    traj = smooth_path(pts, 0.8)
    fine = polyline_km(traj.sample(0.005))
    assert fine <= traj.length_km + 1e-9  # chords are never longer than the arcs
    assert fine == pytest.approx(traj.length_km, abs=1e-4)
    # lines and arcs by hand: each corner of turn theta saves 2 r tan(theta/2) - r theta
    by_hand = polyline_km(pts)
    for theta in (math.pi / 4, math.pi / 4, math.pi / 4):
        by_hand -= 2 * 0.8 * math.tan(theta / 2) - 0.8 * theta
    assert traj.length_km == pytest.approx(by_hand)
    # the smoothed path stays close to the polyline it replaces
    for p in traj.sample(0.05):
        assert min(distance_to_segment(p, a, b) for a, b in zip(pts[:-1], pts[1:],
                                                                  strict=True)) < 0.8


def test_holding_loops_add_whole_circles():
    pts = [(0, 0), (5, 0), (5, 5)]
    plain = smooth_path(pts, 0.5)
    held = smooth_path(pts, 0.5, hold_loops=2, hold_radius_km=0.7)
    assert held.length_km == pytest.approx(plain.length_km + 2 * 2 * math.pi * 0.7)
    assert np.allclose(held.at(0.0), [0, 0])
    # after the loops the UAV is back at the start, flying east
    back = 2 * 2 * math.pi * 0.7
    assert np.allclose(held.at(back), [0, 0], atol=1e-9)
    assert np.allclose(held.at(back + 1.0), [1, 0], atol=1e-9)
    assert held.min_radius_km == pytest.approx(0.5)


@pytest.mark.parametrize(("clockwise", "side"), [(False, 1.0), (True, -1.0)])
def test_holding_loops_turn_left_or_right(clockwise, side):
    """Counter-clockwise loops lie left of the first leg, clockwise ones right of it."""
    held = smooth_path([(0, 0), (5, 0)], 0.5, 1, 0.7, hold_clockwise=clockwise)
    quarter = 0.5 * math.pi * 0.7
    assert np.allclose(held.at(quarter), [0.7, side * 0.7], atol=1e-9)
    assert np.allclose(held.at(2 * quarter), [0.0, side * 1.4], atol=1e-9)
    assert held.length_km == pytest.approx(5 + 2 * math.pi * 0.7)


@pytest.mark.parametrize("hold", [(0, 0.0, False), (1, 0.5, True)])
def test_one_arc_length_gives_the_same_point_as_an_array_of_them(hold):
    """The scalar path of ``at`` (the mission's) and the array path agree exactly,
    clamping included."""
    pts = [(0, 0), (2, 0), (3, 1), (3, 3), (1, 4), (1, 4.5)]
    traj = smooth_path(pts, 0.6, *hold)
    s = np.concatenate([[-1.0, 0.0], traj.cum_km, np.linspace(0.01, traj.length_km, 37),
                        [traj.length_km + 2.0]])
    together = traj.at(s)
    one_by_one = np.array([traj.at(float(x)) for x in s])
    assert np.array_equal(one_by_one, together)
    assert np.array_equal(traj.at(-1.0), traj.at(0.0))
    assert np.array_equal(traj.at(traj.length_km + 2.0), traj.at(traj.length_km))


def _polylines(n_cases: int):
    """Random polylines: points anywhere, and mesh-like steps with straight runs, repeated
    points and reversals (a path that turns back on itself)."""
    rng = np.random.default_rng(7)
    for k in range(n_cases):
        n = int(rng.integers(1, 12))
        if k % 3 == 0:
            yield rng.uniform(0, 10, size=(n, 2)), float(rng.uniform(0.01, 2.0))
        else:
            steps = rng.integers(-1, 2, size=(n, 2)) * 0.5
            yield (np.cumsum(np.vstack([[3.0, 3.0], steps]), axis=0),
                   float(rng.uniform(0.01, 2.0)))


@pytest.mark.parametrize("hold", [(0, 0.0, False), (2, 0.7, False), (1, 0.4, True)])
def test_smoother_matches_twin(hold):
    """The compiled smoother gives the twin's pieces and arc lengths, bit for bit."""
    for pts, radius in _polylines(600):
        assert np.array_equal(merge_collinear(pts), naive.merge_collinear(pts))
        traj = smooth_path(pts, radius, *hold)
        pieces, cum = naive.smooth_pieces(pts, radius, *hold)
        assert np.array_equal(traj.pieces, pieces) and np.array_equal(traj.cum_km, cum)
