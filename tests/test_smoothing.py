"""The trajectory smoother (model §5): corner arcs, radii, lengths."""

from __future__ import annotations

import math

import naive
import numpy as np
import pytest

from uavplan.mesh import Mesh
from uavplan.smoothing import flown_cost, merge_collinear, shortcut, smooth_path
from uavplan.threats import ThreatDisc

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


# -- shortcuts and the cost on the continuous geometry -----------------------------------------

def mesh_walk(rng, n_steps: int, h: float, start=(5.0, 5.0)) -> np.ndarray:
    """A mesh-like path: 8-connected steps of spacing ``h``, turns of at most 45 degrees,
    no node twice."""
    steps = [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)]
    d = int(rng.integers(8))
    node = (round(start[0] / h), round(start[1] / h))
    path, seen = [node], {node}
    for _ in range(n_steps):
        options = [(d + t) % 8 for t in (-1, 0, 0, 0, 1)]
        rng.shuffle(options)
        for e in options:
            nxt = (node[0] + steps[e][0], node[1] + steps[e][1])
            if nxt not in seen:
                d, node = e, nxt
                path.append(node)
                seen.add(node)
                break
        else:
            break
    return np.array(path, dtype=float) * h


def random_case(seed: int, keep_out: float = 1000.0):
    """A mesh of random threats and a random mesh-like path across it."""
    rng = np.random.default_rng(seed)
    h = float(rng.choice([0.1, 0.5, 1.0]))
    size = 30 * h
    threats = [ThreatDisc(*rng.uniform(0, size, 2), float(rng.uniform(1, 5) * h),
                          float(rng.uniform(0.5, 2.5))) for _ in range(int(rng.integers(0, 7)))]
    mesh = Mesh(size, size, h, threats, 0.75, keep_out, float(rng.uniform(0, 0.3) * h))
    pts = mesh_walk(rng, int(rng.integers(2, 40)), h, (size / 2, size / 2))
    radius = float(rng.uniform(0.05, 1.5) * h)
    return mesh, pts, radius


def as_naive(mesh):
    return [((t.x_km, t.y_km), t.radius_km, t.grade) for t in mesh.threats]


def test_zigzag_with_no_threat_between_becomes_one_straight_segment():
    zig = np.array([(0, 0), (1, 1), (2, 1), (3, 2), (4, 2), (5, 3), (6, 3), (7, 4)], float)
    mesh = Mesh(10, 10, 1.0, [ThreatDisc(3, 7, 1.5, 1.0)], 0.75, 1000.0, 0.04)
    kept = shortcut(zig, mesh, 0.5)
    assert kept.tolist() == [0, 7]
    traj = smooth_path(zig[kept], 0.5)
    assert traj.min_radius_km is None
    assert traj.length_km == pytest.approx(math.hypot(7, 4))


def test_shortcut_goes_round_a_threat_the_path_goes_round():
    # a detour over a threat on the straight line: the shortcut keeps out of it, and costs less
    pts = np.array([(5, 5), (6, 6), (7, 7), (8, 8), (9, 8), (10, 8), (11, 8), (12, 7), (13, 6),
                    (14, 5), (15, 5)], float)
    mesh = Mesh(20, 20, 1.0, [ThreatDisc(10, 5, 2.5, 1.0)], 0.75, 1000.0, 0.04)
    kept = shortcut(pts, mesh, 0.5)
    assert 2 < len(kept) < len(pts)
    flown = pts[kept]
    for p, q in zip(flown[:-1], flown[1:], strict=True):
        assert naive.seg_dist((10, 5), p, q) >= 2.5 + 0.04
    assert flown_cost(flown, mesh).planning < flown_cost(pts, mesh).planning


@pytest.mark.parametrize("keep_out", [1000.0, 0.0])
def test_shortcut_never_enters_a_threat_the_path_keeps_out_of_nor_costs_more(keep_out):
    """Random threats, random mesh-like paths: each segment of the shortcut enters only
    threats the stretch of path it replaces enters (so none the path avoids, even with the
    paper's soft costs alone), and the planning cost never rises."""
    for seed in range(150):
        mesh, pts, radius = random_case(seed, keep_out)
        kept = shortcut(pts, mesh, radius)
        assert kept[0] == 0 and kept[-1] == len(pts) - 1 and np.all(np.diff(kept) > 0)
        for i, j in zip(kept[:-1], kept[1:], strict=True):
            for t in mesh.threats:
                c = (t.x_km, t.y_km)
                if naive.seg_dist(c, pts[i], pts[j]) < t.radius_km:
                    assert any(naive.seg_dist(c, pts[e], pts[e + 1]) < t.radius_km
                               for e in range(i, j)), seed
        before = flown_cost(pts, mesh).planning
        assert flown_cost(pts[kept], mesh).planning <= before * (1 + 1e-9) + 1e-12, seed


def test_shortcut_matches_twin():
    """The compiled greedy keeps the twin's waypoints."""
    shortened = 0
    for seed in range(80):
        mesh, pts, radius = random_case(seed)
        keep_first = seed % 4 == 0
        kept = shortcut(pts, mesh, radius, keep_first)
        twin = naive.shortcut(pts, as_naive(mesh), mesh.threat_weight, mesh.spacing_km,
                              mesh.keep_out_per_km, mesh.keep_out_margin_km, radius, keep_first)
        assert kept.tolist() == twin, seed
        shortened += len(kept) < len(merge_collinear(pts))
    assert shortened > 40


def test_a_heading_keeps_the_first_leg():
    pts = np.array([(0, 0), (1, 0), (2, 0), (3, 1), (4, 2), (5, 3), (6, 3)], float)
    mesh = Mesh(10, 10, 1.0, [], 0.75, 1000.0, 0.04)
    assert shortcut(pts, mesh, 0.3).tolist() == [0, 6]
    kept = shortcut(pts, mesh, 0.3, keep_first_leg=True)
    assert kept[:2].tolist() == [0, 2]


def test_flown_cost_matches_twin_and_the_mesh_on_mesh_edges():
    for seed in range(60):
        mesh, pts, _ = random_case(seed)
        got = flown_cost(pts, mesh)
        twin = naive.flown_cost(pts, as_naive(mesh), mesh.threat_weight, mesh.spacing_km,
                                mesh.keep_out_per_km, mesh.keep_out_margin_km)
        assert (got.total, got.threat, got.fuel, got.keep_out) == pytest.approx(twin, rel=1e-12,
                                                                                 abs=1e-12)
    # an axis step is one sub-segment: Eq. 2 exactly as the mesh has it
    mesh = Mesh(10, 10, 1.0, [ThreatDisc(4.2, 3.1, 2.0, 1.5)], 0.75, 0.0, 0.0)
    for node, d in ((mesh.node_at(3, 3), 0), (mesh.node_at(4, 2), 2)):
        p = mesh.xy(node)
        q = mesh.xy(mesh.neighbor[node, d])
        assert flown_cost([p, q], mesh).threat == pytest.approx(mesh.threat_cost[node, d],
                                                                rel=1e-12)


def test_long_segment_threat_cost_is_integrated_finely():
    """Five samples over a 20 km segment would miss a 1 km threat between them; sub-segments
    of the mesh spacing do not."""
    mesh = Mesh(30, 30, 1.0, [ThreatDisc(11.0, 5.0, 1.0, 2.0)], 0.75, 1000.0, 0.0)
    cost = flown_cost([(0, 5), (20, 5)], mesh)
    assert cost.threat > 0 and cost.keep_out == pytest.approx(2 * 1000.0)
    assert flown_cost([(0, 5), (20, 5)], Mesh(30, 30, 1.0)).threat == 0


def test_corner_threat_kernel_matches_twin():
    """Whether a fillet reaches a threat its corner keeps out of: the compiled closed form
    against points sampled along the arc."""
    from uavplan.smoothing import _cuts_threat

    rng = np.random.default_rng(11)
    hits = 0
    for _ in range(400):
        turn = float(rng.uniform(0.2, 2.8)) * rng.choice([-1.0, 1.0])
        radius = float(rng.uniform(0.2, 2.0))
        tangent = radius * math.tan(abs(turn) / 2)
        v = np.array([0.0, 0.0])
        u_in = np.array([1.0, 0.0])
        u_out = np.array([math.cos(turn), math.sin(turn)])
        a, b = v - u_in * tangent, v + u_out * tangent
        side = 1.0 if turn > 0 else -1.0
        centre = a + side * radius * np.array([0.0, 1.0])
        # threats about the arc, inside and outside its circle, beyond its ends too
        a0 = math.atan2(a[1] - centre[1], a[0] - centre[0])
        ang = a0 + turn * float(rng.uniform(-0.3, 1.3))
        out = radius / math.cos(turn / 2)  # the corner's distance from the centre
        q = centre + float(rng.uniform(0.8 * radius, out)) * np.array([math.cos(ang),
                                                                       math.sin(ang)])
        r_t = float(rng.uniform(0.02, 0.5)) * (out - radius)
        got = _cuts_threat(q[0], q[1], r_t, a[0], a[1], v[0], v[1], b[0], b[1], centre[0],
                           centre[1], radius, turn)
        want = naive.corner_cuts(tuple(a), tuple(v), tuple(b), tuple(centre), radius, turn,
                                 (tuple(q), r_t, 1.0))
        assert got == want
        hits += got
    assert 20 < hits < 360


def test_cost_of_a_trajectory_is_measured_on_its_arcs():
    mesh = Mesh(20, 20, 1.0, [ThreatDisc(6.0, 1.5, 1.5, 1.0)], 0.75, 1000.0, 0.05)
    traj = smooth_path([(0, 0), (5, 0), (5, 5)], 2.0)
    cost = flown_cost(traj, mesh)
    assert cost.fuel == traj.length_km
    dense = flown_cost(traj.sample(0.01), mesh)
    assert cost.threat == pytest.approx(dense.threat, rel=0.05)
    assert cost.total == pytest.approx(0.75 * cost.threat + 0.25 * cost.fuel)


@pytest.mark.parametrize("hold", [(0, 0.0, False), (3, 0.7, True)])
def test_a_trajectory_as_a_polyline_matches_its_twin_and_stays_on_it(hold):
    for seed in range(40):
        _, pts, radius = random_case(seed)
        traj = smooth_path(pts, radius, *hold)
        got = traj.polyline()
        assert got == pytest.approx(naive.trajectory_polyline(traj.pieces), abs=1e-12)
        # its ends are the trajectory's; chords are shorter than the arcs they span
        assert np.allclose(got[[0, -1]], traj.at([0.0, traj.length_km]), atol=1e-12)
        length = float(np.hypot(*np.diff(got, axis=0).T).sum())
        assert traj.length_km * (1 - 1e-3) <= length <= traj.length_km + 1e-9


def test_shortcut_of_a_path_through_the_same_point_twice():
    """Repeated points, next to each other or not, give no segment of zero length."""
    pts = np.array([(0, 0), (1, 0), (1, 0), (2, 1), (2, 2), (1, 2), (1, 1), (1, 0), (0, 1)],
                   float)
    mesh = Mesh(5, 5, 1.0, [], 0.75, 1000.0, 0.04)
    for keep_first in (False, True):  # with the first leg kept, (1, 0) is a kept waypoint
        kept = shortcut(pts, mesh, 0.2, keep_first)
        assert np.all(np.hypot(*np.diff(pts[kept], axis=0).T) > 0)
        assert kept[0] == 0 and kept[-1] == len(pts) - 1
    assert kept.tolist()[:2] == [0, 1]
