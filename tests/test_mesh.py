"""The mesh (model §1) and its edge costs (model §2, Eqs. 2-3), checked by hand."""

from __future__ import annotations

import math

import naive
import numpy as np
import pytest

from uavplan.costing import MARGIN_SHARE
from uavplan.mesh import DIRS, Mesh
from uavplan.threats import ThreatDisc

F = 0.75  # threat_weight
#: centre, radius, grade
THREATS = [((5.0, 5.0), 3.0, 2.0), ((2.5, 8.0), 1.0, 1.0)]


def hand_edge(p, q, threats=THREATS, f=F):
    return naive.edge_cost(p, q, threats, f)


@pytest.fixture(scope="module")
def mesh():
    return Mesh(10, 10, 1.0, [ThreatDisc(*c, r, g) for c, r, g in THREATS], F)


def edge(mesh, p, q):
    a = mesh.node_at(*p)
    d = mesh.direction(a, mesh.node_at(*q))
    return mesh.cost[a, d], mesh.threat_cost[a, d]


def test_edge_clear_of_threats(mesh):
    cost, threat = edge(mesh, (0, 0), (1, 1))
    assert threat == 0.0
    assert cost == pytest.approx(0.25 * math.sqrt(2), rel=1e-12)


def test_edge_inside_one_threat(mesh):
    # all five samples of (5,6)->(6,6) lie within 3 km of (5,5): d/R from 0.33 to 0.45
    want, want_threat, inside = hand_edge((5, 6), (6, 6))
    assert inside == 5
    g = sum(1 / (math.hypot(x - 5, 1) / 3) ** 4 for x in (5.1, 5.3, 5.5, 5.7, 5.9))
    assert want_threat == pytest.approx(2.0 * g)
    cost, threat = edge(mesh, (5, 6), (6, 6))
    assert threat == pytest.approx(want_threat, rel=1e-12)
    assert cost == pytest.approx(want, rel=1e-12)
    assert cost == pytest.approx(0.75 * 2.0 * g + 0.25 * 1.0, rel=1e-12)


def test_edge_across_a_threat_boundary(mesh):
    # (7,6)->(8,6): samples at x = 7.1, 7.3, 7.5, 7.7 are inside, x = 7.9 (d = 3.07) is not
    want, want_threat, inside = hand_edge((7, 6), (8, 6))
    assert inside == 4
    g = sum(1 / (math.hypot(x - 5, 1) / 3) ** 4 for x in (7.1, 7.3, 7.5, 7.7))
    cost, threat = edge(mesh, (7, 6), (8, 6))
    assert threat == pytest.approx(2.0 * g, rel=1e-12)
    assert cost == pytest.approx(0.75 * 2.0 * g + 0.25, rel=1e-12)
    assert cost == pytest.approx(want, rel=1e-12)


def test_edge_through_a_threat_centre_is_capped(mesh):
    # the middle sample of (2,8)->(3,8) is the centre of threat 1: g = 1 / 1e-3^4
    cost, threat = edge(mesh, (2, 8), (3, 8))
    samples = 2 / 0.4**4 + 2 / 0.2**4 + 1e12
    assert threat == pytest.approx(samples, rel=1e-12)
    assert cost == pytest.approx(hand_edge((2, 8), (3, 8))[0], rel=1e-12)


def test_diagonal_edge_in_two_threats():
    threats = [((5.0, 5.0), 3.0, 2.0), ((6.0, 6.5), 1.5, 1.0)]
    mesh = Mesh(10, 10, 1.0, [ThreatDisc(*c, r, g) for c, r, g in threats], F)
    want, _, inside = hand_edge((5, 6), (6, 7), threats)
    assert inside > 5  # samples in both threats
    assert edge(mesh, (5, 6), (6, 7))[0] == pytest.approx(want, rel=1e-12)


def test_every_edge_matches_the_hand_formula(mesh):
    h = mesh.spacing_km
    for n in range(mesh.n_nodes):
        p = (n % mesh.nx * h, n // mesh.nx * h)
        for d, (dx, dy) in enumerate(DIRS):
            q = (p[0] + dx * h, p[1] + dy * h)
            if not (0 <= q[0] <= 10 and 0 <= q[1] <= 10):
                assert mesh.neighbor[n, d] == -1 and mesh.cost[n, d] == math.inf
                continue
            want, want_threat, _ = hand_edge(p, q)
            assert mesh.cost[n, d] == pytest.approx(want, rel=1e-12)
            assert mesh.threat_cost[n, d] == pytest.approx(want_threat, rel=1e-12, abs=0)


def test_paper_mesh_shape_and_moves(paper_mesh):
    m = paper_mesh
    assert (m.nx, m.ny, m.n_nodes) == (61, 71, 61 * 71)
    assert np.allclose(m.xy(m.node_at(6, 20)), [6, 20])
    assert m.node_at(6.4, 19.6) == m.node_at(6, 20)  # snapped to the nearest node
    assert sorted(np.round(m.step_km, 12)) == sorted([1.0] * 4 + [round(math.sqrt(2), 12)] * 4)
    # no move leaves the region; every move that stays inside exists
    n = np.arange(m.n_nodes)[:, None]
    ix, iy = n % m.nx + DIRS[:, 0], n // m.nx + DIRS[:, 1]
    inside = (ix >= 0) & (ix < m.nx) & (iy >= 0) & (iy < m.ny)
    assert np.array_equal(m.neighbor >= 0, inside)
    assert np.array_equal(m.neighbor[inside], (iy * m.nx + ix)[inside])
    assert np.all(np.isfinite(m.cost[inside])) and np.all(np.isinf(m.cost[~inside]))


def test_threat_update_in_place_equals_a_fresh_mesh():
    base = [ThreatDisc(5, 5, 3, 2), ThreatDisc(2.5, 8, 1, 1)]
    mesh = Mesh(10, 10, 1.0, base, F)
    cost = mesh.cost  # planners hold this array: it must change in place
    popup = ThreatDisc(8, 2, 2.2, 2.5)
    touched = mesh.set_threat(None, popup)
    assert mesh.cost is cost
    assert np.array_equal(mesh.cost, Mesh(10, 10, 1.0, [*base, popup], F).cost)
    far = mesh.node_at(0, 0)
    assert far not in set(touched.tolist())
    bigger = ThreatDisc(5, 5, 4, 3)
    mesh.set_threat(0, bigger)
    fresh = Mesh(10, 10, 1.0, [bigger, base[1], popup], F)
    assert np.array_equal(mesh.cost, fresh.cost)
    assert np.array_equal(mesh.threat_cost, fresh.threat_cost)


def test_keep_out_term_is_added_to_edges_inside_a_threat_only():
    """Planning cost = Eq. 3 + keep_out_per_km * L on edges that sample inside a threat."""
    threats = [ThreatDisc(*c, r, g) for c, r, g in THREATS]
    plain = Mesh(10, 10, 1.0, threats, F)
    keep = Mesh(10, 10, 1.0, threats, F, keep_out_per_km=1000.0)
    ok = np.isfinite(plain.cost)
    for p, q in [((0, 0), (1, 1)), ((5, 6), (6, 6)), ((7, 6), (8, 6))]:
        want, _, inside = hand_edge(p, q)
        extra = 1000.0 * math.dist(p, q) if inside else 0.0
        assert edge(keep, p, q)[0] == pytest.approx(want + extra, rel=1e-12)
    assert np.array_equal(keep.threat_cost, plain.threat_cost)
    assert np.all(keep.cost[ok] >= plain.cost[ok])


def test_keep_out_margin_covers_the_corner_the_smoother_cuts():
    """An edge that passes just outside a threat, within the fillet's corner cut, pays a
    hundredth of the keep-out term; without the margin it pays nothing, and its Eq. 2 cost
    is zero either way. An edge inside the threat pays it whole."""
    from uavplan.threats import ThreatDisc as Disc

    margin = 0.5 * (1.0 / np.cos(np.radians(22.5)) - 1.0)
    threat = [Disc(5.0, 5.0, 2.0, 1.0)]
    with_margin = Mesh(10, 10, 1.0, threat, 0.75, 100.0, margin)
    without = Mesh(10, 10, 1.0, threat, 0.75, 100.0, 0.0)
    east = 0
    n = with_margin.node_at(4.0, 3.0)  # (4, 3) -> (5, 3): 2.0025 km from the centre at best
    assert with_margin.threat_cost[n, east] == without.threat_cost[n, east] == 0.0
    assert with_margin.penalty[n, east] == pytest.approx(100.0 * MARGIN_SHARE)
    assert without.penalty[n, east] == 0.0
    assert with_margin.cost[n, east] == pytest.approx(0.25 + 100.0 * MARGIN_SHARE)
    assert without.cost[n, east] == pytest.approx(0.25)
    inside = with_margin.node_at(5.0, 4.0)  # (5, 4) -> (6, 4) runs inside the threat
    assert with_margin.penalty[inside, east] == pytest.approx(100.0)


@pytest.mark.parametrize("parallel", [False, True])
def test_edge_kernel_matches_the_numpy_twin_bit_for_bit(monkeypatch, parallel):
    import uavplan.mesh as mesh_mod

    monkeypatch.setattr(mesh_mod, "PARALLEL_REACH", 0 if parallel else 10**12)
    rng = np.random.default_rng(7)
    # overlapping threats, some reaching over the edge of the region, on a spacing that is
    # no power of two; the keep-out term and its margin on
    threats = [ThreatDisc(*rng.uniform(-2.0, 32.0, 2), rng.uniform(0.5, 6.0),
                          rng.uniform(0.5, 3.0)) for _ in range(25)]
    mesh = Mesh(30, 27, 0.7, threats, 0.6, keep_out_per_km=4.0, keep_out_margin_km=0.45)
    got = (mesh._threat_sum, mesh._near, mesh.threat_cost, mesh.penalty, mesh.cost)
    for a, b in zip(got, naive.mesh_edges(mesh, threats), strict=True):
        assert np.array_equal(a, b)
    assert np.any(mesh._near > 1) and np.any((mesh.penalty > 0) & (mesh.threat_cost == 0))
    # an update in place: a threat replaced, one added
    moved = ThreatDisc(15.0, 14.0, 4.0, 2.0)
    mesh.set_threat(3, moved)
    mesh.set_threat(None, ThreatDisc(29.5, 1.0, 2.5, 1.5))
    got = (mesh._threat_sum, mesh._near, mesh.threat_cost, mesh.penalty, mesh.cost)
    for a, b in zip(got, naive.mesh_edges(mesh, mesh.threats), strict=True):
        assert np.array_equal(a, b)
