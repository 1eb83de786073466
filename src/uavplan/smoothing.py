"""Trajectory smoother (SPEC §5): merge collinear steps, fillet corners with circular arcs.

A :class:`Trajectory` is a chain of straight lines and circular arcs, parametrised by
arc length. Holding loops (full circles flown before the path, used when simultaneous
arrival needs a longer route) are arcs too.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np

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


def _piece_length(p: np.ndarray) -> np.ndarray:
    line = np.hypot(p[:, 3] - p[:, 1], p[:, 4] - p[:, 2])
    arc = p[:, 5] * np.abs(p[:, 6])
    return np.where(p[:, 0] == _ARC, arc, line)


def _from_pieces(pieces: np.ndarray) -> Trajectory:
    pieces = np.asarray(pieces, dtype=float).reshape(-1, 7)
    cum = np.concatenate([[0.0], np.cumsum(_piece_length(pieces))])
    return Trajectory(pieces, cum)


def merge_collinear(points) -> np.ndarray:
    """Drop repeated points and the interior points of straight runs."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    keep = np.concatenate([[True], np.any(np.abs(np.diff(pts, axis=0)) > 1e-12, axis=1)])
    pts = pts[keep]
    if len(pts) <= 2:
        return pts
    v = np.diff(pts, axis=0)
    cross = v[:-1, 0] * v[1:, 1] - v[:-1, 1] * v[1:, 0]
    dot = np.sum(v[:-1] * v[1:], axis=1)
    scale = np.hypot(*v[:-1].T) * np.hypot(*v[1:].T)
    straight = (np.abs(cross) <= 1e-9 * scale) & (dot > 0)
    return pts[np.concatenate([[True], ~straight, [True]])]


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
    seg = np.diff(pts, axis=0)
    seg_len = np.hypot(*seg.T)
    u = seg / seg_len[:, None]
    # signed turn at each interior vertex
    cross = u[:-1, 0] * u[1:, 1] - u[:-1, 1] * u[1:, 0]
    dot = np.sum(u[:-1] * u[1:], axis=1)
    theta = np.arctan2(cross, dot)
    half_tan = np.tan(np.minimum(np.abs(theta), np.pi - 1e-6) / 2.0)
    want = min_radius_km * half_tan  # tangent length each corner needs
    # demand on each segment from the corners at its ends
    demand = np.zeros(len(seg))
    demand[:-1] += want
    demand[1:] += want
    scale = np.minimum(1.0, seg_len / np.maximum(demand, 1e-300))
    tangent = want * np.minimum(scale[:-1], scale[1:])
    radius = tangent / half_tan

    # per corner: a line up to its first tangent point, then its arc; a last line to the end
    n = len(theta)
    pieces = np.zeros((2 * n + 1, 7))
    v = pts[1:-1]
    a = v - u[:-1] * tangent[:, None]
    b = v + u[1:] * tangent[:, None]
    side = np.where(theta > 0, 1.0, -1.0)
    c = a + (side * radius)[:, None] * np.stack([-u[:-1, 1], u[:-1, 0]], axis=1)
    line_from = np.concatenate([pts[:1], b])  # the start, then each arc's end
    pieces[0::2, 0] = _LINE
    pieces[0::2, 1:3] = line_from
    pieces[0:-1:2, 3:5] = a
    pieces[-1, 3:5] = pts[-1]
    pieces[1::2, 0] = _ARC
    pieces[1::2, 1:3] = a
    pieces[1::2, 3:5] = c
    pieces[1::2, 5] = radius
    pieces[1::2, 6] = theta
    if hold_loops > 0:
        x0, y0 = pts[0]
        left = -1.0 if hold_clockwise else 1.0  # the loop's centre: left of the first leg
        cx, cy = x0 - left * u[0, 1] * hold_radius_km, y0 + left * u[0, 0] * hold_radius_km
        loop = [_ARC, x0, y0, cx, cy, hold_radius_km, left * 2.0 * np.pi * hold_loops]
        pieces = np.concatenate([[loop], pieces])
    return _from_pieces(pieces)
