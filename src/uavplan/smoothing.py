"""Trajectory smoother (model §5): shortcut mesh steps, merge collinear steps, fillet corners
with circular arcs.

A :class:`Trajectory` is a chain of straight lines and circular arcs, parametrised by
arc length. Holding loops (full circles flown before the path, used when simultaneous
arrival needs a longer route) are arcs too.

The planners' paths move in 45-degree steps between mesh nodes. :func:`shortcut` replaces
runs of them by straight segments wherever that does not raise the path's planning cost
measured on the continuous geometry (:func:`flown_cost`), and :func:`smooth_path` then
fillets the corners that remain.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .costing import MARGIN_SHARE
from .threats import SAMPLE_T

__all__ = ["Trajectory", "smooth_path", "merge_collinear", "FlownCost", "flown_cost",
           "shortcut"]

_LINE, _ARC = 0, 1


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Lines and arcs, end to end.

    ``pieces[k]`` is ``(kind, x0, y0, a, b, c, d)``: a line from ``(x0, y0)`` to
    ``(a, b)``, or an arc of centre ``(a, b)``, radius ``c`` and signed sweep ``d``
    (radians, positive counter-clockwise) starting at ``(x0, y0)``.
    """

    pieces: np.ndarray
    cum_km: np.ndarray  # arc length at the start of each piece, then the total

    @property
    def length_km(self) -> float:
        return float(self.cum_km[-1])

    @property
    def radii_km(self) -> np.ndarray:
        """The radius of every arc flown."""
        return self.pieces[self.pieces[:, 0] == _ARC, 5]

    @property
    def min_radius_km(self) -> float | None:
        """The smallest turn radius flown; ``None`` for a straight trajectory."""
        r = self.radii_km
        return float(r.min()) if r.size else None

    def at(self, s_km) -> np.ndarray:
        """Positions ``(..., 2)`` at arc lengths ``s_km`` (clamped to the trajectory)."""
        s = np.asarray(s_km, dtype=float)
        if s.ndim == 0:
            return self._at_one(float(s))
        s = np.clip(s, 0.0, self.length_km)
        k = np.clip(np.searchsorted(self.cum_km, s, side="right") - 1, 0, len(self.pieces) - 1)
        p = self.pieces[k]
        local = s - self.cum_km[k]
        seg = np.maximum(self.cum_km[k + 1] - self.cum_km[k], 1e-300)
        frac = local / seg
        lx = p[..., 1] + (p[..., 3] - p[..., 1]) * frac
        ly = p[..., 2] + (p[..., 4] - p[..., 2]) * frac
        r = np.where(p[..., 0] == _ARC, p[..., 5], 1.0)
        ang0 = np.arctan2(p[..., 2] - p[..., 4], p[..., 1] - p[..., 3])
        ang = ang0 + np.sign(p[..., 6]) * local / r
        ax = p[..., 3] + r * np.cos(ang)
        ay = p[..., 4] + r * np.sin(ang)
        arc = p[..., 0] == _ARC
        return np.stack([np.where(arc, ax, lx), np.where(arc, ay, ly)], axis=-1)

    def _at_one(self, s: float) -> np.ndarray:
        """:meth:`at` for one arc length, with the same arithmetic and no array overhead
        (the mission asks for one position at a time)."""
        cum = self.cum_km
        s = min(max(s, 0.0), float(cum[-1]))
        k = min(max(bisect.bisect_right(cum, s) - 1, 0), len(self.pieces) - 1)
        kind, x0, y0, a, b, r, sweep = self.pieces[k]
        local = s - cum[k]
        if kind == _ARC:
            ang = np.arctan2(y0 - b, x0 - a) + np.sign(sweep) * local / r
            return np.array([a + r * np.cos(ang), b + r * np.sin(ang)])
        frac = local / max(cum[k + 1] - cum[k], 1e-300)
        return np.array([x0 + (a - x0) * frac, y0 + (b - y0) * frac])

    def sample(self, step_km: float) -> np.ndarray:
        """Points every ``step_km`` along the trajectory, both ends included."""
        n = max(int(np.ceil(self.length_km / step_km)), 1)
        return self.at(np.linspace(0.0, self.length_km, n + 1))

    def polyline(self, chords_per_radian: float = 8.0) -> np.ndarray:
        """The trajectory as a polyline: each line as it is, each arc as equal chords of
        at most ``1 / chords_per_radian`` of its radius (an eighth: a chord's sagitta is
        then under 0.2% of the radius)."""
        return _polyline(self.pieces, float(chords_per_radian))

    def then(self, other: Trajectory) -> Trajectory:
        """This trajectory followed by ``other``."""
        pieces = np.concatenate([self.pieces, other.pieces])
        return _from_pieces(pieces)


@njit(cache=True)
def _cumulative(pieces):
    """The arc length at the start of each piece, then the total."""
    cum = np.empty(pieces.shape[0] + 1)
    cum[0] = 0.0
    for k in range(pieces.shape[0]):
        p = pieces[k]
        step = p[5] * abs(p[6]) if p[0] == _ARC else np.hypot(p[3] - p[1], p[4] - p[2])
        cum[k + 1] = cum[k] + step
    return cum


@njit(cache=True)
def _polyline(pieces, chords_per_radian):
    """:meth:`Trajectory.polyline`: the first point, then each line's end and each arc's
    chord ends."""
    chords = np.ones(pieces.shape[0], dtype=np.int64)
    for k in range(pieces.shape[0]):
        if pieces[k, 0] == _ARC:
            chords[k] = max(int(math.ceil(abs(pieces[k, 6]) * chords_per_radian)), 1)
    out = np.empty((chords.sum() + 1, 2))
    out[0, 0], out[0, 1] = pieces[0, 1], pieces[0, 2]
    m = 1
    for k in range(pieces.shape[0]):
        kind, x0, y0, a, b, r, sweep = pieces[k]
        if kind != _ARC:
            out[m, 0], out[m, 1] = a, b
            m += 1
            continue
        a0 = math.atan2(y0 - b, x0 - a)
        for j in range(1, chords[k] + 1):
            ang = a0 + sweep * j / chords[k]
            out[m, 0], out[m, 1] = a + r * math.cos(ang), b + r * math.sin(ang)
            m += 1
    return out


def _from_pieces(pieces) -> Trajectory:
    pieces = np.ascontiguousarray(np.asarray(pieces, dtype=float).reshape(-1, 7))
    return Trajectory(pieces, _cumulative(pieces))


@njit(cache=True)
def _merged(points):
    """:func:`merge_collinear` of a float ``(n, 2)`` array (rows copied by element: a row
    assignment costs seconds of compiling)."""
    n = points.shape[0]
    pts = np.empty((n, 2))
    m = 0
    for i in range(n):
        if (i == 0 or abs(points[i, 0] - points[i - 1, 0]) > 1e-12
                or abs(points[i, 1] - points[i - 1, 1]) > 1e-12):
            pts[m, 0], pts[m, 1] = points[i, 0], points[i, 1]
            m += 1
    if m <= 2:
        return pts[:m]
    out = np.empty((m, 2))
    out[0, 0], out[0, 1] = pts[0, 0], pts[0, 1]
    k = 1
    for i in range(1, m - 1):
        v0x, v0y = pts[i, 0] - pts[i - 1, 0], pts[i, 1] - pts[i - 1, 1]
        v1x, v1y = pts[i + 1, 0] - pts[i, 0], pts[i + 1, 1] - pts[i, 1]
        cross = v0x * v1y - v0y * v1x
        dot = v0x * v1x + v0y * v1y
        if not (abs(cross) <= 1e-9 * (np.hypot(v0x, v0y) * np.hypot(v1x, v1y)) and dot > 0):
            out[k, 0], out[k, 1] = pts[i, 0], pts[i, 1]
            k += 1
    out[k, 0], out[k, 1] = pts[m - 1, 0], pts[m - 1, 1]
    return out[: k + 1]


def merge_collinear(points) -> np.ndarray:
    """Drop repeated points and the interior points of straight runs."""
    return _merged(np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, 2)))


@njit(cache=True)
def _legs(pts):
    """Unit vector and length of each leg of ``pts``, and the cross and dot products of
    the unit vectors at each interior vertex."""
    n = pts.shape[0] - 1
    u = np.empty((n, 2))
    length = np.empty(n)
    for i in range(n):
        dx, dy = pts[i + 1, 0] - pts[i, 0], pts[i + 1, 1] - pts[i, 1]
        length[i] = np.hypot(dx, dy)
        u[i, 0] = dx / length[i]
        u[i, 1] = dy / length[i]
    cross = np.empty(n - 1)
    dot = np.empty(n - 1)
    for i in range(n - 1):
        cross[i] = u[i, 0] * u[i + 1, 1] - u[i, 1] * u[i + 1, 0]
        dot[i] = u[i, 0] * u[i + 1, 0] + u[i, 1] * u[i + 1, 1]
    return u, length, cross, dot


@njit(cache=True, inline="always")
def _put(pieces, k, kind, x0, y0, a, b, c, d):
    pieces[k, 0] = kind
    pieces[k, 1] = x0
    pieces[k, 2] = y0
    pieces[k, 3] = a
    pieces[k, 4] = b
    pieces[k, 5] = c
    pieces[k, 6] = d


@njit(cache=True)
def _fillets(pts, u, length, theta, half_tan, min_radius, hold_loops, hold_radius, clockwise):
    """The pieces of :func:`smooth_path`."""
    n = theta.shape[0]
    want = min_radius * half_tan  # tangent length each corner needs
    # demand on each leg from the corners at its ends
    demand = np.zeros(n + 1)
    for i in range(n):
        demand[i] += want[i]
        demand[i + 1] += want[i]
    scale = np.empty(n + 1)
    for i in range(n + 1):
        scale[i] = min(1.0, length[i] / max(demand[i], 1e-300))
    first = 1 if hold_loops > 0 else 0
    pieces = np.zeros((first + 2 * n + 1, 7))
    if hold_loops > 0:
        # full circles tangent to the first leg, their centre on its left (counter-clockwise)
        # or right (clockwise)
        x0, y0 = pts[0, 0], pts[0, 1]
        left = -1.0 if clockwise else 1.0
        _put(pieces, 0, _ARC, x0, y0, x0 - left * u[0, 1] * hold_radius,
             y0 + left * u[0, 0] * hold_radius, hold_radius, left * 2.0 * np.pi * hold_loops)
    # per corner: a line up to its first tangent point, then its arc; a last line to the end
    bx, by = pts[0, 0], pts[0, 1]
    for i in range(n):
        tangent = want[i] * min(scale[i], scale[i + 1])
        radius = tangent / half_tan[i]
        vx, vy = pts[i + 1, 0], pts[i + 1, 1]
        ax, ay = vx - u[i, 0] * tangent, vy - u[i, 1] * tangent
        side = 1.0 if theta[i] > 0 else -1.0
        k = first + 2 * i
        _put(pieces, k, _LINE, bx, by, ax, ay, 0.0, 0.0)
        _put(pieces, k + 1, _ARC, ax, ay, ax + (side * radius) * -u[i, 1],
             ay + (side * radius) * u[i, 0], radius, theta[i])
        bx, by = vx + u[i + 1, 0] * tangent, vy + u[i + 1, 1] * tangent
    _put(pieces, pieces.shape[0] - 1, _LINE, bx, by, pts[-1, 0], pts[-1, 1], 0.0, 0.0)
    return pieces


def smooth_path(
    points,
    min_radius_km: float,
    hold_loops: int = 0,
    hold_radius_km: float = 0.0,
    hold_clockwise: bool = False,
) -> Trajectory:
    """Fillet every corner of a polyline with an arc tangent to both segments (model §5).

    Each corner gets radius ``min_radius_km`` where its two segments have room for the
    tangent points; where they do not, the segments are shared between neighbouring
    corners in proportion to what each needs, and the radius shrinks to fit. Optionally
    ``hold_loops`` full circles of ``hold_radius_km`` are flown first, tangent to the
    first segment, counter-clockwise (on its left) or with ``hold_clockwise`` clockwise (on
    its right). (The planners keep a margin from threats for the corners the arcs cut: see
    :meth:`uavplan.mesh.Mesh.from_scenario`.)
    """
    pts = merge_collinear(points)
    if len(pts) < 2:
        p = pts[0] if len(pts) else np.zeros(2)
        return _from_pieces([[_LINE, p[0], p[1], p[0], p[1], 0.0, 0.0]])
    u, length, cross, dot = _legs(pts)
    # the turn at each interior vertex, with numpy's arctan2 and tan: compiled ones may
    # differ from them in the last bit
    theta = np.arctan2(cross, dot)
    half_tan = np.tan(np.minimum(np.abs(theta), np.pi - 1e-6) / 2.0)
    return _from_pieces(_fillets(pts, u, length, theta, half_tan, float(min_radius_km),
                                 int(hold_loops), float(hold_radius_km), bool(hold_clockwise)))


# -- planning cost on the continuous geometry -------------------------------------------------

#: Tolerance of "does not raise the cost": the same geometry summed in another order.
COST_RTOL = 1e-12


@dataclass(frozen=True)
class FlownCost:
    """Eq. 3 of a polyline on its continuous geometry, and its keep-out term.

    ``total = f * threat + (1 - f) * fuel`` (``fuel`` is the length, km); ``keep_out`` is
    the planners' keep-out term on the same geometry, ``inside_km`` the length flown inside
    a threat. ``planning`` is what the shortcuts compare: ``total + keep_out``.
    """

    total: float
    threat: float
    fuel: float
    keep_out: float
    inside_km: float = 0.0

    @property
    def planning(self) -> float:
        return self.total + self.keep_out


@njit(cache=True)
def _point_segment_km(px, py, x0, y0, x1, y1):
    """Distance from a point to the segment ``(x0, y0) -> (x1, y1)``."""
    dx, dy = x1 - x0, y1 - y0
    ll = dx * dx + dy * dy
    t = 0.0 if ll == 0.0 else ((px - x0) * dx + (py - y0) * dy) / ll
    t = min(max(t, 0.0), 1.0)
    return np.hypot(px - (x0 + t * dx), py - (y0 + t * dy))


@njit(cache=True)
def _segment_cost(x0, y0, x1, y1, threats, step_km, margin_km, keep_out, weight, budget,
                  may_enter, entered):
    """Eq. 2 and the keep-out lengths of one straight segment, on its continuous geometry.

    The segment is cut into ``ceil(L / step_km)`` equal sub-segments, each with Eq. 2's five
    samples; a sub-segment is *inside* when its exact distance to a threat's centre is below
    the radius and *near* when it is below the radius plus ``margin_km``. ``threats`` rows
    are ``(x, y, radius, grade)``. Sets ``entered[k]`` for every threat the segment enters.
    Returns ``(ok, threat, inside_km, near_km)``; ``ok`` is false, and the sums partial, as
    soon as the segment enters a threat with ``may_enter[k]`` false or its planning cost
    (``weight * threat + (1 - weight) * L + keep_out * (inside + share * near)``) exceeds
    ``budget``. Only the sub-segments a threat can reach are sampled.
    """
    dx, dy = x1 - x0, y1 - y0
    length = np.hypot(dx, dy)
    if length == 0.0:
        return True, 0.0, 0.0, 0.0
    n = max(int(math.ceil(length / step_km * (1.0 - 1e-12))), 1)
    sub = length / n
    threat = 0.0
    n_inside = n_near = 0  # sub-segments
    fuel = (1.0 - weight) * length
    if fuel > budget:
        return False, threat, 0.0, 0.0
    rate = np.zeros(0, dtype=np.int8)  # per sub-segment: 0 clear, 1 near, 2 inside
    for k in range(threats.shape[0]):
        cx, cy, radius, grade = threats[k, 0], threats[k, 1], threats[k, 2], threats[k, 3]
        reach = radius + margin_km
        d = _point_segment_km(cx, cy, x0, y0, x1, y1)
        if d >= reach:
            continue
        if rate.size == 0:
            rate = np.zeros(n, dtype=np.int8)
        if d < radius:
            entered[k] = True
            if not may_enter[k]:
                return False, threat, n_inside * sub, n_near * sub
        # the sub-segments within reach: where the line is within reach of the centre
        a = dx * dx + dy * dy
        b = 2.0 * ((x0 - cx) * dx + (y0 - cy) * dy)
        c = (x0 - cx) ** 2 + (y0 - cy) ** 2 - reach * reach
        root = math.sqrt(max(b * b - 4.0 * a * c, 0.0))
        s0 = max(int(math.floor((-b - root) / (2.0 * a) * n)) - 1, 0)
        s1 = min(int(math.floor((-b + root) / (2.0 * a) * n)) + 1, n - 1)
        for s in range(s0, s1 + 1):
            ax, ay = x0 + dx * (s / n), y0 + dy * (s / n)
            bx, by = x0 + dx * ((s + 1) / n), y0 + dy * ((s + 1) / n)
            ds = _point_segment_km(cx, cy, ax, ay, bx, by)
            if ds >= reach:
                continue
            level = 2 if ds < radius else 1
            if level > rate[s]:
                n_near += (level == 1) - (rate[s] == 1)
                n_inside += level == 2
                rate[s] = level
            if ds < radius:
                g = 0.0
                for t in SAMPLE_T:
                    px, py = x0 + dx * ((s + t) / n), y0 + dy * ((s + t) / n)
                    q = np.hypot(px - cx, py - cy) / radius
                    if q < 1.0:
                        g += 1.0 / max(q, 1e-3) ** 4
                threat += sub * grade * g
        cost = weight * threat + fuel + keep_out * sub * (n_inside + MARGIN_SHARE * n_near)
        if cost > budget:
            return False, threat, n_inside * sub, n_near * sub
    return True, threat, n_inside * sub, n_near * sub


@njit(cache=True, nogil=True)
def _polyline_cost(pts, threats, step_km, margin_km, keep_out, weight):
    """``(threat, fuel, inside_km, near_km)`` summed over the segments of ``pts``."""
    may = np.ones(threats.shape[0], dtype=np.bool_)
    seen = np.zeros(threats.shape[0], dtype=np.bool_)
    threat = fuel = inside = near = 0.0
    for e in range(pts.shape[0] - 1):
        _, th, ins, nr = _segment_cost(pts[e, 0], pts[e, 1], pts[e + 1, 0], pts[e + 1, 1],
                                       threats, step_km, margin_km, keep_out, weight, np.inf,
                                       may, seen)
        threat += th
        fuel += np.hypot(pts[e + 1, 0] - pts[e, 0], pts[e + 1, 1] - pts[e, 1])
        inside += ins
        near += nr
    return threat, fuel, inside, near


def _rows_near(rows: np.ndarray, points: np.ndarray, reach_km: float) -> np.ndarray:
    """The threat rows (``(x, y, radius, grade)``, in order) that come within ``reach_km``
    of the bounding box of ``points``."""
    if len(rows):
        centre = rows[:, :2]
        gap = np.maximum(0.0, np.maximum(points.min(axis=0) - centre,
                                         centre - points.max(axis=0)))
        rows = rows[np.hypot(gap[:, 0], gap[:, 1]) < rows[:, 2] + reach_km]
    return np.ascontiguousarray(rows)


def flown_cost(path, mesh) -> FlownCost:
    """Eq. 3 and the keep-out term of a polyline or a :class:`Trajectory`, on its geometry.

    Each straight segment is cut into sub-segments no longer than the mesh spacing, each
    sampled at Eq. 2's five points, so a long segment's threat cost is integrated as
    finely as the mesh's edges; the keep-out term uses the exact distance from each
    sub-segment to each threat (inside: ``keep_out_per_km`` per km; within
    ``keep_out_margin_km`` of one: ``MARGIN_SHARE`` of that). A trajectory's threat and
    keep-out terms are measured on its lines and on chords of its arcs no longer than an
    eighth of their radius (:meth:`Trajectory.polyline`); its fuel is its length.
    """
    if isinstance(path, Trajectory):
        pts = path.polyline()
    else:
        pts = np.asarray(path, dtype=float).reshape(-1, 2)
    pts = np.ascontiguousarray(pts)
    f = mesh.threat_weight
    threat, fuel, inside, near = _polyline_cost(
        pts, mesh.threat_rows, mesh.spacing_km, mesh.keep_out_margin_km,
        mesh.keep_out_per_km, f)
    if isinstance(path, Trajectory):
        fuel = path.length_km
    return FlownCost(f * threat + (1.0 - f) * fuel, threat, fuel,
                     mesh.keep_out_per_km * (inside + MARGIN_SHARE * near), inside)


# -- shortcuts --------------------------------------------------------------------------------


@njit(cache=True)
def _arc_gap_km(qx, qy, ax, ay, cx, cy, radius, sweep):
    """Distance from a point to the arc of centre ``(cx, cy)`` from ``(ax, ay)`` by ``sweep``."""
    a0 = math.atan2(ay - cy, ax - cx)
    rel = (math.atan2(qy - cy, qx - cx) - a0) * (1.0 if sweep > 0 else -1.0)
    rel = rel % (2.0 * math.pi)
    dq = np.hypot(qx - cx, qy - cy)
    if rel <= abs(sweep):
        return abs(dq - radius)
    end = a0 + sweep
    bx, by = cx + radius * math.cos(end), cy + radius * math.sin(end)
    return min(np.hypot(qx - ax, qy - ay), np.hypot(qx - bx, qy - by))


@njit(cache=True)
def _cuts_threat(qx, qy, r_threat, ax, ay, vx, vy, bx, by, cx, cy, radius, sweep):
    """Whether the fillet ``a -> b`` of the corner ``a -> v -> b`` reaches a threat the corner
    itself keeps out of: the arc enters it, or the threat lies in the sliver between the
    corner and the arc (so that a smaller radius could not miss it either)."""
    if (_point_segment_km(qx, qy, ax, ay, vx, vy) < r_threat
            or _point_segment_km(qx, qy, vx, vy, bx, by) < r_threat):
        return False
    if _arc_gap_km(qx, qy, ax, ay, cx, cy, radius, sweep) < r_threat:
        return True
    # the centre inside the triangle a, v, b and outside the arc's circle
    d1 = (vx - ax) * (qy - ay) - (vy - ay) * (qx - ax)
    d2 = (bx - vx) * (qy - vy) - (by - vy) * (qx - vx)
    d3 = (ax - bx) * (qy - by) - (ay - by) * (qx - bx)
    in_tri = (d1 >= 0 and d2 >= 0 and d3 >= 0) or (d1 <= 0 and d2 <= 0 and d3 <= 0)
    return in_tri and np.hypot(qx - cx, qy - cy) > radius


@njit(cache=True)
def _corner(px, py, vx, vy, bx, by, before_km, radius, threats):
    """Whether the corner ``p -> v -> b`` takes an arc of ``radius`` that fits its legs (the
    leg into it already gives ``before_km`` to the corner at ``p``) and cuts no threat its
    corner keeps out of; and the tangent length the arc takes from each leg."""
    lin = np.hypot(vx - px, vy - py)
    lout = np.hypot(bx - vx, by - vy)
    uix, uiy = (vx - px) / lin, (vy - py) / lin
    uox, uoy = (bx - vx) / lout, (by - vy) / lout
    cross = uix * uoy - uiy * uox
    dot = uix * uox + uiy * uoy
    if abs(cross) <= 1e-9 and dot > 0:
        return True, 0.0
    theta = math.atan2(cross, dot)
    tangent = radius * math.tan(min(abs(theta), math.pi - 1e-6) / 2.0)
    if before_km + tangent > lin or tangent > lout:
        return False, tangent
    ax, ay = vx - uix * tangent, vy - uiy * tangent
    ex, ey = vx + uox * tangent, vy + uoy * tangent
    side = 1.0 if theta > 0 else -1.0
    cx, cy = ax - side * radius * uiy, ay + side * radius * uix
    for k in range(threats.shape[0]):
        # the arc and its sliver lie within ``tangent`` of the corner
        if np.hypot(threats[k, 0] - vx, threats[k, 1] - vy) >= threats[k, 2] + tangent:
            continue
        if _cuts_threat(threats[k, 0], threats[k, 1], threats[k, 2], ax, ay, vx, vy, ex, ey,
                        cx, cy, radius, theta):
            return False, tangent
    return True, tangent


@njit(cache=True, nogil=True)
def _shortcut(pts, threats, step_km, margin_km, keep_out, weight, radius, first_hop):
    """The vertices :func:`shortcut` keeps (indices into ``pts``, first and last included)."""
    n = pts.shape[0]
    n_t = threats.shape[0]
    # the mesh path's planning cost up to each vertex, and the threats it has entered
    run = np.zeros(n)
    entered = np.zeros((n, n_t), dtype=np.int32)
    may = np.ones(n_t, dtype=np.bool_)
    seen = np.zeros(n_t, dtype=np.bool_)
    for e in range(n - 1):
        seen[:] = False
        _, th, ins, nr = _segment_cost(pts[e, 0], pts[e, 1], pts[e + 1, 0], pts[e + 1, 1],
                                       threats, step_km, margin_km, keep_out, weight, np.inf,
                                       may, seen)
        length = np.hypot(pts[e + 1, 0] - pts[e, 0], pts[e + 1, 1] - pts[e, 1])
        run[e + 1] = run[e] + weight * th + (1.0 - weight) * length \
            + keep_out * (ins + MARGIN_SHARE * nr)
        for k in range(n_t):
            entered[e + 1, k] = entered[e, k] + (1 if seen[k] else 0)
    kept = np.empty(n, dtype=np.int64)
    kept[0] = 0
    m = 1
    i, p, before = 0, -1, 0.0
    if first_hop > 0:
        kept[1] = first_hop
        m = 2
        i, p = first_hop, 0
    while i < n - 1:
        choice, fallback, tangent, fallback_tangent = -1, -1, 0.0, 0.0
        for j in range(n - 1, i, -1):
            if pts[j, 0] == pts[i, 0] and pts[j, 1] == pts[i, 1]:
                continue  # back at the same point: no segment
            if p >= 0:
                fits, t = _corner(pts[p, 0], pts[p, 1], pts[i, 0], pts[i, 1], pts[j, 0],
                                  pts[j, 1], before, radius, threats)
            else:
                fits, t = True, 0.0
            if not fits and fallback >= 0:
                continue
            if j > i + 1:
                for k in range(n_t):
                    may[k] = entered[j, k] > entered[i, k]
                seen[:] = False
                budget = run[j] - run[i]
                ok, _, _, _ = _segment_cost(pts[i, 0], pts[i, 1], pts[j, 0], pts[j, 1],
                                            threats, step_km, margin_km, keep_out, weight,
                                            budget + COST_RTOL * abs(budget), may, seen)
                if not ok:
                    continue
            if fits:
                choice, tangent = j, t
                break
            fallback, fallback_tangent = j, t
        if choice < 0:
            choice, tangent = fallback, fallback_tangent
        kept[m] = choice
        m += 1
        p, i, before = i, choice, tangent
    return kept[:m]


def shortcut(points, mesh, radius_km: float, keep_first_leg: bool = False) -> np.ndarray:
    """The waypoints an any-angle trajectory keeps of a mesh path (indices, increasing).

    Greedy and deterministic: from each kept waypoint, the farthest later waypoint
    reachable by one straight segment (1) whose planning cost (:func:`flown_cost`, Eq. 3
    plus the keep-out term) does not exceed the path's own between the two, (2) that
    enters no threat the path avoids between them (exact segment-to-disc distance), and
    (3) whose corner at the kept waypoint takes an arc of ``radius_km`` that fits its legs
    and cuts no threat the corner keeps out of. When no segment meets (3), the farthest
    that meets (1) and (2) is taken (its corner will need a tighter turn). With
    ``keep_first_leg`` (a UAV that already has a heading) the first leg is kept as it is.
    Every segment the path already has meets (1) and (2), so the result never costs more
    than the path, and never enters a threat the path keeps out of.
    """
    given = np.asarray(points, dtype=float).reshape(-1, 2)
    # repeated points are one waypoint: the first of each run stands for it
    index = np.flatnonzero(np.concatenate([[True], np.any(given[1:] != given[:-1], axis=1)]))
    if len(index) < 3:
        return _with_end(index, len(given))
    pts = np.ascontiguousarray(given[index])
    first_hop = 0
    if keep_first_leg:
        # the farthest waypoint still on the first leg's ray
        first_hop = 1
        u = pts[1] - pts[0]
        while first_hop + 1 < len(pts):
            w = pts[first_hop + 1] - pts[0]
            if abs(u[0] * w[1] - u[1] * w[0]) > 1e-9 * np.hypot(*u) * np.hypot(*w) \
                    or np.dot(u, w) <= 0:
                break
            first_hop += 1
    threats = _rows_near(mesh.threat_rows, pts, mesh.keep_out_margin_km)
    kept = _shortcut(pts, threats, float(mesh.spacing_km), float(mesh.keep_out_margin_km),
                     float(mesh.keep_out_per_km), float(mesh.threat_weight), float(radius_km),
                     int(first_hop))
    return _with_end(index[kept], len(given))


def _with_end(kept: np.ndarray, n: int) -> np.ndarray:
    """``kept`` ending at the last of ``n`` waypoints (a repeat of the one it names)."""
    if len(kept) and kept[-1] != n - 1:
        kept = np.append(kept, n - 1)
    return kept.astype(np.int64)
