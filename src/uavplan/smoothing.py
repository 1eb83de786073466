"""Trajectory smoother (SPEC §5): merge collinear steps, fillet corners with circular arcs.

A :class:`Trajectory` is a chain of straight lines and circular arcs, parametrised by
arc length. Holding loops (full circles flown before the path, used when simultaneous
arrival needs a longer route) are arcs too.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np
from numba import njit

__all__ = ["Trajectory", "smooth_path", "merge_collinear"]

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


def _from_pieces(pieces) -> Trajectory:
    pieces = np.ascontiguousarray(np.asarray(pieces, dtype=float).reshape(-1, 7))
    return Trajectory(pieces, _cumulative(pieces))


@njit(cache=True)
def _merged(points):
    """:func:`merge_collinear` of a float ``(n, 2)`` array."""
    n = points.shape[0]
    pts = np.empty((n, 2))
    m = 0
    for i in range(n):
        if (i == 0 or abs(points[i, 0] - points[i - 1, 0]) > 1e-12
                or abs(points[i, 1] - points[i - 1, 1]) > 1e-12):
            pts[m] = points[i]
            m += 1
    if m <= 2:
        return pts[:m]
    out = np.empty((m, 2))
    out[0] = pts[0]
    k = 1
    for i in range(1, m - 1):
        v0x, v0y = pts[i, 0] - pts[i - 1, 0], pts[i, 1] - pts[i - 1, 1]
        v1x, v1y = pts[i + 1, 0] - pts[i, 0], pts[i + 1, 1] - pts[i, 1]
        cross = v0x * v1y - v0y * v1x
        dot = v0x * v1x + v0y * v1y
        if not (abs(cross) <= 1e-9 * (np.hypot(v0x, v0y) * np.hypot(v1x, v1y)) and dot > 0):
            out[k] = pts[i]
            k += 1
    out[k] = pts[m - 1]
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
    """Fillet every corner of a polyline with an arc tangent to both segments (SPEC §5).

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
