"""Space-time separation: where the UAVs are at every instant, and which of them come too close.

The model
---------
*Motion.* A UAV flies its flown trajectory (holding loops first, then the smoothed path:
lines and arcs parametrised by arc length) from its departure time. Its speed may be
piecewise constant along the path: a *speed profile* gives a speed per arc-length
interval (``speed_mps[k]`` from arc length ``speed_from_km[k]`` to the next one, or to the
end); a constant speed is the profile with one interval. In a mission a UAV's motion is a
sequence of legs: leg ``k`` (a trajectory, its start time ``t0_s``, its speed profile) is
flown from ``t0_s`` until the next leg's ``t0_s`` (if its trajectory ends sooner, the UAV
waits at its end), the last leg to the end of its trajectory. Before its departure (the
first leg's ``t0_s``) a UAV is at its start point; after its arrival (the end of its last
leg) it is gone and conflicts with nobody.

*Conflict.* Two UAVs are in conflict at instant ``t`` when both exist at ``t``, their
distance is less than ``separation_km`` (by more than :data:`TOL_KM`, the accuracy of the
computation) and ``t`` is not exempt for the pair.

*Exemptions.* Two UAVs *share a start* when their start points are within
``shared_tol_km`` (default :data:`SHARED_TOL_KM`), and *share a target* likewise. Call a
UAV's *departure phase* the time before it first reaches distance ``separation_km`` from
its own start (its waiting time included; all its time if it never does), and its
*final approach* the time after it last crosses into the disc of radius ``separation_km``
about its own target, until its arrival (all its time, waiting included, if it is never
outside that disc). A pair that shares a start is exempt while *both* are in their
departure phase; a pair that shares a target is exempt while *both* are on their final
approach. Nothing else is exempt: a UAV that leaves the start disc and comes back (a wide
holding loop), or two UAVs sharing a target that meet on the way, are in conflict. For a
pair the non-exempt time is therefore one interval, from the earlier of the two first
exits of the shared start's disc to the later of the two last entries into the shared
target's disc.

Representation
--------------
A *motion* is a float array ``(n, 11)`` of timed pieces, one row per stretch that one UAV
flies on one line or arc at one speed, in time order:

=======  ==================================================================================
column   meaning
=======  ==================================================================================
0        kind: 0 line, 1 arc
1-6      the geometry, as in :attr:`uavplan.smoothing.Trajectory.pieces`: ``x0, y0`` the
         piece's start (km); a line's end ``a, b`` (km), or an arc's centre ``a, b`` (km),
         radius ``c`` (km) and signed sweep ``d`` (rad, counter-clockwise positive)
7, 8     ``t_start_s``, ``t_end_s``: when the UAV flies this stretch
9        ``s_start_km``: the arc length along the piece (from ``x0, y0``) at ``t_start_s``
10       ``speed_mps`` (0 for waiting)
=======  ==================================================================================

The UAV is at arc length ``s_start_km + speed_mps * (t - t_start_s) / 1000`` along the
piece at ``t`` in ``[t_start_s, t_end_s]``. Rows are contiguous in time; the first row's
``t_start_s`` is the departure, the last row's ``t_end_s`` the arrival.

Closest approach
----------------
Between two motions the time axis is split at both motions' row boundaries; on each
interval both UAVs move uniformly on a line or an arc. For two lines the squared distance
is a quadratic in ``t``: its minimum and its crossings of ``separation_km`` are solved in
closed form. Otherwise the relative position ``R(t)`` has bounded derivatives (``|R'| <=
vA + vB``, ``|R''| <= vA wA + vB wB``, ``|R'''| <= vA wA^2 + vB wB^2`` with ``w`` the
angular rates), which bound the second derivative of ``f = |R|^2`` on any sub-interval
``[a, b]`` from above and below: by ``2 (V^2 + A Rmax)`` and ``-2 A Rmax``, and by
``f''(mid) +- M3 (b - a) / 2`` with ``M3`` from the third derivatives, whichever is
tighter. ``f`` then lies between ``f``'s chord and the chord -+ ``M (t - a)(b - t) / 2``, a
rigorous lower and upper bound. A branch and bound on these bounds (bisect every
sub-interval whose lower bound could beat the best distance found) returns a least
distance ``d`` with ``d - TOL_KM <= true least distance <= d``, attained at the returned
time; no local minimum can be missed, since every sub-interval is either bisected or
proved to stay above ``d - TOL_KM`` (or is shorter than 1e-9 s, where the bounds are
within 1e-18 km^2 of ``f``). The same bounds isolate every crossing of
``separation_km``, located to :data:`TOL_S`; a dip below it that this misses lasts less
than ``TOL_S`` and is far shallower than ``TOL_KM``.

For a team, each UAV's time is cut into buckets (about the time to fly one separation
distance); per bucket each UAV's exact bounding box of the positions it takes. Only the
pairs and consecutive buckets whose boxes come closer than the threshold (the
separation, or the least distance found so far) are scanned exactly.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from ._arrays import grown, grown_rows
from .smoothing import Trajectory

__all__ = ["Leg", "Approach", "Violation", "Separation", "motion", "mission_motion",
           "plan_motion", "positions", "track", "closest_approach", "Prepared", "approach_km",
           "pair_violations", "check_team", "min_separation_km", "after", "window", "TOL_KM",
           "TOL_S", "SHARED_TOL_KM", "MOTION_COLUMNS"]

#: Accuracy of every distance computed here (km).
TOL_KM = 1e-9
#: Accuracy of the times at which a conflict begins and ends (s).
TOL_S = 1e-6
#: Starts (targets) closer than this are one shared start (target), km.
SHARED_TOL_KM = 1e-6
#: The columns of a motion array.
MOTION_COLUMNS = ("kind", "x0_km", "y0_km", "a", "b", "c", "d", "t_start_s", "t_end_s",
                  "s_start_km", "speed_mps")

_LINE, _ARC = 0, 1
_T0, _T1, _S0, _V = 7, 8, 9, 10
_MIN_STEP_S = 1e-9  # no sub-interval is bisected below this (far above float spacing)
_MAX_BUCKETS = 4096
_MAX_CELLS = 2_000_000  # UAVs x buckets


class Leg(NamedTuple):
    """One leg of a mission: ``trajectory`` flown from arc length 0 at ``t0_s``."""

    trajectory: Trajectory
    t0_s: float
    speed_mps: float | Sequence[float]
    speed_from_km: Sequence[float] | None = None


@dataclass(frozen=True)
class Approach:
    """Two UAVs at their closest: ``distance_km`` apart at ``t_s``; ``at_km`` is the midpoint
    of their positions. ``uavs`` names the pair (ids, or indices into the team)."""

    uavs: tuple
    t_s: float
    distance_km: float
    at_km: tuple[float, float]

    def to_dict(self) -> dict:
        return {"uavs": list(self.uavs), "t_s": self.t_s, "distance_km": self.distance_km,
                "at_km": list(self.at_km)}


@dataclass(frozen=True)
class Violation(Approach):
    """A maximal interval ``[t_from_s, t_to_s]`` in which two UAVs are in conflict, with its
    closest instant."""

    t_from_s: float = 0.0
    t_to_s: float = 0.0

    def to_dict(self) -> dict:
        return {**super().to_dict(), "t_from_s": self.t_from_s, "t_to_s": self.t_to_s}


@dataclass(frozen=True)
class Separation:
    """A team's separation: every conflict, and the least non-exempt distance of any pair
    (``closest``; ``None`` when no two UAVs share any non-exempt time)."""

    violations: tuple[Violation, ...]
    closest: Approach | None

    @property
    def min_separation_km(self) -> float | None:
        return self.closest.distance_km if self.closest else None


# -- building motions ---------------------------------------------------------------------------


def motion(trajectory: Trajectory, departure_s: float, speed_mps,
           speed_from_km=None) -> np.ndarray:
    """The motion of a UAV flying ``trajectory`` from ``departure_s``.

    Parameters
    ----------
    trajectory
        The flown trajectory (holding loops, then the smoothed path).
    departure_s
        When it leaves its start.
    speed_mps
        Its speed, or one speed per arc-length interval (all positive).
    speed_from_km
        With a speed per interval: the arc length (km) at which each begins, increasing,
        the first 0.

    Returns
    -------
    numpy.ndarray
        The ``(n, 11)`` motion array (see the module's description).
    """
    return mission_motion([Leg(trajectory, departure_s, speed_mps, speed_from_km)])


def plan_motion(plan) -> np.ndarray | None:
    """The motion of a :class:`uavplan.results.UavPlan` (``None`` if it does not fly)."""
    return plan.motion


def mission_motion(legs: Sequence[Leg]) -> np.ndarray:
    """The motion of a UAV flying ``legs`` in turn, each cut at the next one's ``t0_s``."""
    if not legs:
        raise ValueError("a motion needs at least one leg")
    parts = []
    for k, leg in enumerate(legs):
        rows = _leg_rows(leg)
        if k + 1 < len(legs):
            cut = float(legs[k + 1].t0_s)
            if cut < float(leg.t0_s):
                raise ValueError(f"legs out of order: t0_s {cut} after {leg.t0_s}")
            rows = rows[rows[:, _T0] < cut]
            if len(rows):
                end = rows[-1, _T1]
                rows[-1, _T1] = min(end, cut)
                if end < cut:  # the leg ends before the next begins: wait at its end
                    p = leg.trajectory.at(leg.trajectory.length_km)
                    rows = np.vstack([rows, [_LINE, p[0], p[1], p[0], p[1], 0.0, 0.0, end, cut,
                                             0.0, 0.0]])
        parts.append(rows)
    return np.ascontiguousarray(np.concatenate(parts))


def _leg_rows(leg: Leg) -> np.ndarray:
    """The rows of one leg flown to the end of its trajectory."""
    traj = leg.trajectory
    speeds = np.atleast_1d(np.asarray(leg.speed_mps, dtype=float))
    starts = np.zeros(1) if leg.speed_from_km is None else np.atleast_1d(
        np.asarray(leg.speed_from_km, dtype=float))
    if (starts.shape != speeds.shape or starts[0] != 0.0 or not np.all(np.diff(starts) > 0)
            or not np.all(np.isfinite(starts))):
        raise ValueError("speed_from_km must start at 0, increase and give one arc length "
                         f"per speed: {starts.tolist()} for {speeds.tolist()}")
    if not np.all(speeds > 0) or not np.all(np.isfinite(speeds)):
        raise ValueError(f"speed_mps must be positive: {speeds.tolist()}")
    cum = traj.cum_km
    length = float(cum[-1])
    cuts = np.unique(np.concatenate([cum, starts[starts < length]]))
    if len(cuts) < 2:  # nothing to fly: it arrives as it departs
        cuts = np.zeros(2)
    lo, hi = cuts[:-1], cuts[1:]
    mid = 0.5 * (lo + hi)
    k = np.clip(np.searchsorted(cum, mid, side="right") - 1, 0, len(traj.pieces) - 1)
    j = np.searchsorted(starts, mid, side="right") - 1
    # when each speed interval begins, then when each cut is passed (one time per cut, so
    # that consecutive rows meet exactly)
    span_s = np.diff(np.append(starts, max(length, starts[-1]))) * 1000.0 / speeds
    begin_s = float(leg.t0_s) + np.concatenate([[0.0], np.cumsum(span_s)[:-1]])
    at = np.searchsorted(starts, cuts, side="right") - 1
    t_cut = begin_s[at] + (cuts - starts[at]) * 1000.0 / speeds[at]
    rows = np.empty((len(lo), 11))
    rows[:, :7] = traj.pieces[k]
    rows[:, _T0] = t_cut[:-1]
    rows[:, _T1] = t_cut[1:]
    rows[:, _S0] = lo - cum[k]
    rows[:, _V] = speeds[j]
    return rows


# -- kernels: uniform motion on one row -------------------------------------------------------
#
# A kinematic row is (kind, t_from, t_to, t_ref, p0..p4): a line is at (p0, p1) at t_ref with
# velocity (p2, p3) km/s; an arc has centre (p0, p1), radius p2, angle p3 at t_ref and angular
# rate p4 (rad/s). Row 0 is the wait at the start, from -inf to the departure.


@njit(cache=True, nogil=True)
def _kinematics(m):
    n = m.shape[0]
    kin = np.zeros((n + 1, 9))
    for i in range(n):
        kind, x0, y0, a, b, c, d = m[i, 0], m[i, 1], m[i, 2], m[i, 3], m[i, 4], m[i, 5], m[i, 6]
        t0, s0, v = m[i, _T0], m[i, _S0], m[i, _V] / 1000.0
        r = kin[i + 1]
        r[1] = t0
        r[2] = m[i, _T1]
        r[3] = t0
        if kind == _ARC and c > 0.0:
            sign = 1.0 if d >= 0.0 else -1.0
            r[0] = _ARC
            r[4] = a
            r[5] = b
            r[6] = c
            r[7] = np.arctan2(y0 - b, x0 - a) + sign * s0 / c
            r[8] = sign * v / c
        else:
            length = np.hypot(a - x0, b - y0)
            ux = (a - x0) / length if length > 0.0 else 0.0
            uy = (b - y0) / length if length > 0.0 else 0.0
            r[0] = _LINE
            r[4] = x0 + ux * s0
            r[5] = y0 + uy * s0
            r[6] = ux * v
            r[7] = uy * v
    x, y = _xy(kin, 1, m[0, _T0])
    kin[0, 0] = _LINE
    kin[0, 1] = -np.inf
    kin[0, 2] = m[0, _T0]
    kin[0, 3] = m[0, _T0]
    kin[0, 4] = x
    kin[0, 5] = y
    return kin


@njit(cache=True, nogil=True)
def _xy(kin, i, t):
    r = kin[i]
    tau = t - r[3]
    if r[0] == _ARC:
        ang = r[7] + r[8] * tau
        return r[4] + r[6] * np.cos(ang), r[5] + r[6] * np.sin(ang)
    return r[4] + r[6] * tau, r[5] + r[7] * tau


@njit(cache=True, nogil=True)
def _state(kin, i, t):
    """Position, velocity and acceleration of row ``i`` at ``t``."""
    r = kin[i]
    tau = t - r[3]
    if r[0] == _ARC:
        ang = r[7] + r[8] * tau
        c, s = np.cos(ang), np.sin(ang)
        rad, w = r[6], r[8]
        return (r[4] + rad * c, r[5] + rad * s, -rad * w * s, rad * w * c,
                -rad * w * w * c, -rad * w * w * s)
    return r[4] + r[6] * tau, r[5] + r[7] * tau, r[6], r[7], 0.0, 0.0


@njit(cache=True, nogil=True)
def _rates(kin, i):
    """Speed (km/s), acceleration and jerk bounds of row ``i``."""
    r = kin[i]
    if r[0] == _ARC:
        v = r[6] * abs(r[8])
        return v, v * abs(r[8]), v * r[8] * r[8]
    return np.hypot(r[6], r[7]), 0.0, 0.0


@njit(cache=True, nogil=True)
def _row_at(kin, t):
    """The row flown at ``t``: the first whose end is after ``t`` (the last at the end)."""
    i = np.searchsorted(kin[:, 2], t, side="right")
    return min(i, kin.shape[0] - 1)


@njit(cache=True, nogil=True)
def _f(ka, i, kb, j, t):
    xa, ya = _xy(ka, i, t)
    xb, yb = _xy(kb, j, t)
    return (xa - xb) ** 2 + (ya - yb) ** 2


@njit(cache=True, nogil=True)
def _chord_extreme(fa, fb, h, k, lower):
    """The least (``lower``) or greatest value on ``[0, h]`` of ``fa + (fb - fa) u / h -
    k u (h - u) / 2``: ``f``'s bound when ``f''`` is at most (least) ``k``."""
    if h <= 0.0:
        return fa
    if (lower and k <= 0.0) or (not lower and k >= 0.0):
        return min(fa, fb) if lower else max(fa, fb)
    u = min(max(0.5 * h - (fb - fa) / (k * h), 0.0), h)
    return fa + (fb - fa) * u / h - 0.5 * k * u * (h - u)


@njit(cache=True, nogil=True)
def _bounds(ka, i, kb, j, a, b, fa, fb, v, acc, jerk):
    """Lower and upper bounds of the squared distance on ``[a, b]``, and its value at the
    midpoint (``v, acc, jerk``: bounds of the pair's relative motion)."""
    m = 0.5 * (a + b)
    xa, ya, vxa, vya, axa, aya = _state(ka, i, m)
    xb, yb, vxb, vyb, axb, ayb = _state(kb, j, m)
    rx, ry, wx, wy, gx, gy = xa - xb, ya - yb, vxa - vxb, vya - vyb, axa - axb, aya - ayb
    fm = rx * rx + ry * ry
    h = b - a
    r_max = 0.5 * (math.sqrt(fa) + math.sqrt(fb) + v * h)
    fpp = 2.0 * (wx * wx + wy * wy + rx * gx + ry * gy)
    m3 = 2.0 * (3.0 * v * acc + r_max * jerk)
    top = min(2.0 * (v * v + acc * r_max), fpp + 0.5 * m3 * h)
    bottom = max(-2.0 * acc * r_max, fpp - 0.5 * m3 * h)
    return (_chord_extreme(fa, fb, h, top, True), _chord_extreme(fa, fb, h, bottom, False), fm)


@njit(cache=True, nogil=True)
def _pair_rates(ka, i, kb, j):
    va, aa, ja = _rates(ka, i)
    vb, ab, jb = _rates(kb, j)
    return va + vb, aa + ab, ja + jb


@njit(cache=True, nogil=True)
def _lines(ka, i, kb, j, a):
    """Relative position at ``a`` and relative velocity of two rows on lines."""
    xa, ya = _xy(ka, i, a)
    xb, yb = _xy(kb, j, a)
    return xa - xb, ya - yb, ka[i, 6] - kb[j, 6], ka[i, 7] - kb[j, 7]


@njit(cache=True, nogil=True)
def _interval_min(ka, i, kb, j, a, b, best_d, best_t, stack):
    """The least distance on ``[a, b]`` if it is below ``best_d - TOL_KM``: ``(d, t)``,
    ``best_d, best_t`` otherwise. Exact for two lines, branch and bound otherwise."""
    fa = _f(ka, i, kb, j, a)
    fb = _f(ka, i, kb, j, b)
    for t, f in ((a, fa), (b, fb)):
        if math.sqrt(f) < best_d:
            best_d, best_t = math.sqrt(f), t
    if ka[i, 0] == _LINE and kb[j, 0] == _LINE:
        rx, ry, wx, wy = _lines(ka, i, kb, j, a)
        w2 = wx * wx + wy * wy
        if w2 > 0.0:
            u = min(max(-(rx * wx + ry * wy) / w2, 0.0), b - a)
            d = math.sqrt(_f(ka, i, kb, j, a + u))
            if d < best_d:
                best_d, best_t = d, a + u
        return best_d, best_t
    v, acc, jerk = _pair_rates(ka, i, kb, j)
    stack[0, 0], stack[0, 1], stack[0, 2], stack[0, 3] = a, b, fa, fb
    n = 1
    while n > 0:
        n -= 1
        lo, hi, flo, fhi = stack[n, 0], stack[n, 1], stack[n, 2], stack[n, 3]
        if best_d <= TOL_KM:
            break
        lb, _, fm = _bounds(ka, i, kb, j, lo, hi, flo, fhi, v, acc, jerk)
        mid = 0.5 * (lo + hi)
        if math.sqrt(fm) < best_d:
            best_d, best_t = math.sqrt(fm), mid
        target = best_d - TOL_KM
        if lb >= target * target or hi - lo <= _MIN_STEP_S or n + 2 > stack.shape[0]:
            continue
        stack[n, 0], stack[n, 1], stack[n, 2], stack[n, 3] = mid, hi, fm, fhi
        stack[n + 1, 0], stack[n + 1, 1], stack[n + 1, 2], stack[n + 1, 3] = lo, mid, flo, fm
        n += 2
    return best_d, best_t


@njit(cache=True, nogil=True)
def _push(buf, n, value):
    if n == buf.shape[0]:
        buf = grown(buf, n)
    buf[n] = value
    return buf, n + 1


@njit(cache=True, nogil=True)
def _interval_roots(ka, i, kb, j, a, b, fa, fb, level2, roots, stack):
    """The times in ``(a, b)``, in order, at which the squared distance crosses ``level2``
    (to ``TOL_S``): ``(roots, count)``, ``roots`` grown if needed."""
    n = 0
    if ka[i, 0] == _LINE and kb[j, 0] == _LINE:
        rx, ry, wx, wy = _lines(ka, i, kb, j, a)
        w2 = wx * wx + wy * wy
        p = rx * wx + ry * wy
        c = rx * rx + ry * ry - level2
        disc = p * p - w2 * c
        if w2 > 0.0 and disc > 0.0:
            q = -(p + math.copysign(math.sqrt(disc), p))  # not 0, as disc > 0
            u1, u2 = q / w2, c / q
            for u in (min(u1, u2), max(u1, u2)):
                if 0.0 < u < b - a:
                    roots, n = _push(roots, n, a + u)
        return roots, n
    v, acc, jerk = _pair_rates(ka, i, kb, j)
    stack[0, 0], stack[0, 1], stack[0, 2], stack[0, 3] = a, b, fa, fb
    top = 1
    while top > 0:
        top -= 1
        lo, hi, flo, fhi = stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3]
        lb, ub, fm = _bounds(ka, i, kb, j, lo, hi, flo, fhi, v, acc, jerk)
        if lb >= level2 or ub < level2:
            continue
        if hi - lo <= TOL_S or top + 2 > stack.shape[0]:
            if (flo < level2) != (fhi < level2):
                roots, n = _push(roots, n, lo + (hi - lo) * (level2 - flo) / (fhi - flo))
            continue
        mid = 0.5 * (lo + hi)
        stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3] = mid, hi, fm, fhi
        stack[top + 1, 0], stack[top + 1, 1], stack[top + 1, 2], stack[top + 1, 3] = (
            lo, mid, flo, fm)
        top += 2
    return roots, n


# -- kernels: two motions over a time range ---------------------------------------------------


@njit(cache=True, nogil=True)
def _advance(kin, i, t):
    while i < kin.shape[0] - 1 and kin[i, 2] <= t:
        i += 1
    return i


@njit(cache=True, nogil=True)
def _scan_min(ka, kb, ta, tb, best_d, best_t, stack):
    """The least distance of two motions on ``[ta, tb]`` if below ``best_d``."""
    i, j = _row_at(ka, ta), _row_at(kb, ta)
    t = ta
    while True:
        e = min(ka[i, 2], kb[j, 2], tb)
        best_d, best_t = _interval_min(ka, i, kb, j, t, max(e, t), best_d, best_t, stack)
        if e >= tb:
            return best_d, best_t
        t = e
        i, j = _advance(ka, i, t), _advance(kb, j, t)
        if min(ka[i, 2], kb[j, 2]) <= t:  # one of them has arrived: tb was past it
            return best_d, best_t


@njit(cache=True, nogil=True)
def _close(out, n, t_from, t_to, d, t):
    if n == out.shape[0]:
        out = grown_rows(out, n)
    out[n, 0], out[n, 1], out[n, 2], out[n, 3] = t_from, t_to, d, t
    return out, n + 1


@njit(cache=True, nogil=True)
def _scan_violations(ka, kb, ta, tb, level, out, n, stack, roots):
    """Append to ``out`` every maximal interval of ``[ta, tb]`` in which two motions are
    closer than ``level``, as ``(t_from, t_to, least distance, its time)``."""
    level2 = level * level
    i, j = _row_at(ka, ta), _row_at(kb, ta)
    t = ta
    inside = False
    t_from = d_min = t_min = 0.0
    while True:
        e = max(min(ka[i, 2], kb[j, 2], tb), t)
        fa = _f(ka, i, kb, j, t)
        if (fa < level2) != inside:  # the first interval, or a jump between legs
            if inside:
                out, n = _close(out, n, t_from, t, d_min, t_min)
            else:
                t_from, d_min, t_min = t, math.sqrt(fa), t
            inside = not inside
        if e > t:
            fb = _f(ka, i, kb, j, e)
            roots, nr = _interval_roots(ka, i, kb, j, t, e, fa, fb, level2, roots, stack)
            cur = t
            for k in range(nr + 1):
                r = roots[k] if k < nr else e
                if inside:
                    d_min, t_min = _interval_min(ka, i, kb, j, cur, r, d_min, t_min, stack)
                if k < nr:
                    if inside:
                        out, n = _close(out, n, t_from, r, d_min, t_min)
                    else:
                        t_from, d_min, t_min = r, level, r
                    inside = not inside
                cur = r
            if (fb < level2) != inside:  # a tangency the crossings left unresolved
                if inside:
                    out, n = _close(out, n, t_from, e, d_min, t_min)
                else:
                    t_from, d_min, t_min = e, math.sqrt(fb), e
                inside = not inside
        if e >= tb:
            break
        t = e
        i, j = _advance(ka, i, t), _advance(kb, j, t)
        if min(ka[i, 2], kb[j, 2]) <= t:
            tb = t
            break
    if inside:
        out, n = _close(out, n, t_from, tb, d_min, t_min)
    return out, n


@njit(cache=True, nogil=True)
def _disc_times(kin, cx, cy, radius):
    """A motion and the disc of ``radius`` about ``(cx, cy)``: the end of the time inside it
    that its departure begins (``-inf`` if it departs outside, ``inf`` if it never leaves),
    and the start of the time inside it that its arrival ends (``inf`` if it arrives
    outside, ``-inf`` if it is inside throughout)."""
    point = np.zeros((1, 9))
    point[0, 1], point[0, 2], point[0, 4], point[0, 5] = -np.inf, np.inf, cx, cy
    dep, arr = kin[0, 2], kin[kin.shape[0] - 1, 2]
    out, n = _scan_violations(kin, point, dep, arr, radius, np.empty((8, 4)), 0,
                              np.empty((128, 4)), np.empty(16))
    first_exit, last_entry = -np.inf, np.inf
    if n > 0 and out[0, 0] <= dep:
        first_exit = np.inf if out[0, 1] >= arr else out[0, 1]
    if n > 0 and out[n - 1, 1] >= arr:
        last_entry = -np.inf if out[n - 1, 0] <= dep else out[n - 1, 0]
    return first_exit, last_entry


@njit(cache=True, nogil=True)
def _positions(kin, t):
    out = np.empty((t.shape[0], 2))
    end = kin[kin.shape[0] - 1, 2]
    for k in range(t.shape[0]):
        if t[k] > end:
            out[k, 0] = out[k, 1] = np.nan
        else:
            out[k, 0], out[k, 1] = _xy(kin, _row_at(kin, t[k]), t[k])
    return out


# -- kernels: the team ------------------------------------------------------------------------


@njit(cache=True, nogil=True)
def _grow_box(box, x, y):
    box[0] = min(box[0], x)
    box[1] = min(box[1], y)
    box[2] = max(box[2], x)
    box[3] = max(box[3], y)


@njit(cache=True, nogil=True)
def _row_box(kin, i, s, e, box):
    """Grow ``box`` by the positions of row ``i`` on ``[s, e]``."""
    x, y = _xy(kin, i, s)
    _grow_box(box, x, y)
    x, y = _xy(kin, i, e)
    _grow_box(box, x, y)
    r = kin[i]
    if r[0] == _ARC:
        a0 = r[7] + r[8] * (s - r[3])
        a1 = r[7] + r[8] * (e - r[3])
        lo, hi = min(a0, a1), max(a0, a1)
        for q in range(4):  # the circle's extreme points within the swept angles
            ang = q * 0.5 * np.pi
            if ang + 2.0 * np.pi * np.ceil((lo - ang) / (2.0 * np.pi)) <= hi:
                _grow_box(box, r[4] + r[6] * np.cos(ang), r[5] + r[6] * np.sin(ang))


@njit(cache=True, nogil=True)
def _team_boxes(kin, off, t0, dt, nb):
    """Each UAV's bounding box in each time bucket (``xmin > xmax`` where it is gone)."""
    n_uav = off.shape[0] - 1
    boxes = np.empty((n_uav, nb, 4))
    boxes[:, :, 0] = boxes[:, :, 1] = np.inf
    boxes[:, :, 2] = boxes[:, :, 3] = -np.inf
    for u in range(n_uav):
        k = kin[off[u]:off[u + 1]]
        for i in range(k.shape[0]):
            s, e = max(k[i, 1], t0), k[i, 2]
            if e < s:
                continue
            b0 = min(int((s - t0) / dt), nb - 1)
            b1 = min(int((e - t0) / dt), nb - 1)
            for b in range(b0, b1 + 1):
                _row_box(k, i, max(s, t0 + b * dt), min(e, t0 + (b + 1) * dt), boxes[u, b])
    return boxes


@njit(cache=True, nogil=True)
def _gap2(p, q):
    dx = max(0.0, p[0] - q[2], q[0] - p[2])
    dy = max(0.0, p[1] - q[3], q[1] - p[3])
    return dx * dx + dy * dy


@njit(cache=True, nogil=True)
def _team_scan(kin, off, lo, hi, t0, dt, boxes, grid, level, find_min):
    """Every pair's conflicts, closer than ``level`` (``find_min`` False: rows ``(u, v,
    t_from, t_to, d, t)``), or the least distance of any pair if below ``level``
    (``find_min`` True: one row ``(d, t, u, v)``, ``u = -1`` if none), scanning exactly
    only the runs of buckets whose boxes come closer than ``level`` or the best so far."""
    n_uav = off.shape[0] - 1
    nb = boxes.shape[1]
    stack = np.empty((256, 4))
    roots = np.empty(64)
    segs = np.empty((64, 4))
    found = np.empty((64, 6))
    n_found = 0
    best = np.array([level, 0.0, -1.0, -1.0])  # d, t, u, v
    total = np.empty((n_uav, 4))
    for u in range(n_uav):
        total[u, 0] = boxes[u, :, 0].min()
        total[u, 1] = boxes[u, :, 1].min()
        total[u, 2] = boxes[u, :, 2].max()
        total[u, 3] = boxes[u, :, 3].max()
    for u in range(n_uav):
        ka = kin[off[u]:off[u + 1]]
        for v in range(u + 1, n_uav):
            w0, w1 = lo[u, v], hi[u, v]
            if w0 > w1:
                continue
            kb = kin[off[v]:off[v + 1]]
            b0 = min(max(int(np.floor((w0 - t0) / dt)), 0), nb - 1)
            b1 = min(max(int(np.floor((w1 - t0) / dt)), 0), nb - 1)
            if find_min:
                for b in range(b0, b1 + 2):
                    tb = t0 + b * dt
                    if w0 <= tb <= w1:
                        d = math.hypot(grid[u, b, 0] - grid[v, b, 0],
                                       grid[u, b, 1] - grid[v, b, 1])
                        if d < best[0]:
                            best[0], best[1], best[2], best[3] = d, tb, u, v
            thr = best[0] if find_min else level
            if _gap2(total[u], total[v]) >= thr * thr:
                continue
            run = -1
            for b in range(b0, b1 + 1):
                thr = best[0] if find_min else level
                near = _gap2(boxes[u, b], boxes[v, b]) < thr * thr
                if near and run < 0:
                    run = b
                if run >= 0 and (not near or b == b1):
                    last = b if near else b - 1
                    ta, tb = max(t0 + run * dt, w0), min(t0 + (last + 1) * dt, w1)
                    run = -1
                    if ta > tb:
                        continue
                    if find_min:
                        d, t = _scan_min(ka, kb, ta, tb, best[0], best[1], stack)
                        if d < best[0]:
                            best[0], best[1], best[2], best[3] = d, t, u, v
                        continue
                    segs, ns = _scan_violations(ka, kb, ta, tb, level, segs, 0, stack, roots)
                    for s in range(ns):
                        if n_found == found.shape[0]:
                            found = grown_rows(found, n_found)
                        found[n_found, 0], found[n_found, 1] = u, v
                        for c in range(4):
                            found[n_found, 2 + c] = segs[s, c]
                        n_found += 1
    if find_min:
        return best.reshape(1, 4)
    return found[:n_found]


# -- the public functions ---------------------------------------------------------------------


def _kin(m) -> np.ndarray:
    return _kinematics(np.ascontiguousarray(m, dtype=float))


def positions(motion_rows, t_s) -> np.ndarray:
    """Positions ``(..., 2)`` km at times ``t_s``: the start before departure, NaN after
    arrival."""
    t = np.asarray(t_s, dtype=float)
    return _positions(_kin(motion_rows), t.reshape(-1)).reshape(*t.shape, 2)


def track(motion_rows, step_s: float = 1.0) -> np.ndarray:
    """``[[t_s, x_km, y_km], ...]`` from departure to arrival: at every row boundary (piece
    ends, speed changes, legs) and at most ``step_s`` apart between them."""
    m = np.asarray(motion_rows, dtype=float)
    rows = m[m[:, _T1] > m[:, _T0]]
    if len(rows) == 0:
        t = m[:1, _T0]
    else:
        t0, t1 = rows[:, _T0], rows[:, _T1]
        count = np.maximum(np.ceil((t1 - t0) / step_s - 1e-9), 1).astype(np.int64)
        k = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
        t = np.append(np.repeat(t0, count) + np.repeat((t1 - t0) / count, count) * k, t1[-1])
    return np.column_stack([t, positions(m, t)])


def _check(separation_km: float) -> float:
    if not separation_km > 0 or not math.isfinite(separation_km):
        raise ValueError(f"separation_km must be positive: {separation_km}")
    return float(separation_km)


def _midpoint(ka, kb, t) -> tuple[float, float]:
    p = (_positions(ka, np.array([t]))[0] + _positions(kb, np.array([t]))[0]) / 2.0
    return float(p[0]), float(p[1])


class Prepared:
    """A motion made ready to be checked against many others (:func:`approach_km`), for
    one separation: its kinematics and ends, and, on first use, how long its departure
    (arrival) stays within the separation of its start (target)."""

    def __init__(self, motion_rows, separation_km: float) -> None:
        self.kin = _kin(motion_rows)
        self.separation_km = _check(separation_km)
        self.dep, self.arr = self.kin[0, 2], self.kin[-1, 2]
        self.start = self.kin[0, 4:6]
        self.target = _positions(self.kin, np.array([self.arr]))[0]

    @functools.cached_property
    def leave_s(self) -> float:
        return _disc_times(self.kin, self.start[0], self.start[1], self.separation_km)[0]

    @functools.cached_property
    def enter_s(self) -> float:
        return _disc_times(self.kin, self.target[0], self.target[1], self.separation_km)[1]


def _pair_window(a: Prepared, b: Prepared, shared_tol_km: float) -> tuple[float, float]:
    """:func:`_windows` of one pair: the non-exempt time they share, ``(lo, hi)``."""
    lo, hi = min(a.dep, b.dep), min(a.arr, b.arr)
    if np.hypot(*(a.start - b.start)) <= shared_tol_km:
        lo = max(min(a.leave_s, b.leave_s), lo)
    if np.hypot(*(a.target - b.target)) <= shared_tol_km:
        hi = min(max(a.enter_s, b.enter_s), hi)
    return lo, hi


def _windows(preps: list[Prepared], shared_tol_km: float):
    """Per pair, the non-exempt time they share: ``(lo, hi)`` matrices (``lo > hi``: none);
    :func:`_pair_window` of every pair at once."""
    dep = np.array([p.dep for p in preps])
    arr = np.array([p.arr for p in preps])
    start = np.array([p.start for p in preps])
    target = np.array([p.target for p in preps])
    n = len(preps)

    def shared(p):
        near = np.hypot(*(p[:, None, :] - p[None, :, :]).transpose(2, 0, 1)) <= shared_tol_km
        return near & ~np.eye(n, dtype=bool)

    # the disc times only of the UAVs that share their start (target) with another
    same_start, same_target = shared(start), shared(target)
    leave = np.array([p.leave_s if same_start[u].any() else np.inf
                      for u, p in enumerate(preps)])
    enter = np.array([p.enter_s if same_target[u].any() else -np.inf
                      for u, p in enumerate(preps)])
    lo = np.where(same_start, np.minimum.outer(leave, leave), -np.inf)
    hi = np.where(same_target, np.maximum.outer(enter, enter), np.inf)
    lo = np.maximum(lo, np.minimum.outer(dep, dep))
    hi = np.minimum(hi, np.minimum.outer(arr, arr))
    return lo, hi


def approach_km(a: Prepared, b: Prepared, shared_tol_km: float = SHARED_TOL_KM) -> float | None:
    """:func:`closest_approach`'s distance for two prepared motions (the same separation)."""
    lo, hi = _pair_window(a, b, shared_tol_km)
    if lo > hi:
        return None
    return float(_scan_min(a.kin, b.kin, lo, hi, np.inf, lo, np.empty((256, 4)))[0])


def closest_approach(a, b, separation_km: float | None = None,
                     shared_tol_km: float = SHARED_TOL_KM) -> Approach | None:
    """The least distance between motions ``a`` and ``b`` over the time both exist, exact to
    :data:`TOL_KM`; with ``separation_km``, over their non-exempt time only. ``uavs`` is
    ``(0, 1)``; ``None`` when there is no such time."""
    if separation_km is None:
        ka, kb = _kin(a), _kin(b)
        lo, hi = min(ka[0, 2], kb[0, 2]), min(ka[-1, 2], kb[-1, 2])
    else:
        pa, pb = Prepared(a, separation_km), Prepared(b, separation_km)
        ka, kb = pa.kin, pb.kin
        lo, hi = _pair_window(pa, pb, shared_tol_km)
    if lo > hi:
        return None
    d, t = _scan_min(ka, kb, lo, hi, np.inf, lo, np.empty((256, 4)))
    return Approach((0, 1), float(t), float(d), _midpoint(ka, kb, t))


def _violations(kins, found: np.ndarray, names) -> list[Violation]:
    out = [Violation((names[int(u)], names[int(v)]), float(t), float(d),
                     _midpoint(kins[int(u)], kins[int(v)], t), float(t0), float(t1))
           for u, v, t0, t1, d, t in found]
    return sorted(out, key=lambda x: (x.t_from_s, str(x.uavs)))


def pair_violations(a, b, separation_km: float,
                    shared_tol_km: float = SHARED_TOL_KM) -> list[Violation]:
    """Every conflict of motions ``a`` and ``b`` (``uavs`` ``(0, 1)``), scanning their whole
    shared time without pruning."""
    sep = _check(separation_km)
    pa, pb = Prepared(a, sep), Prepared(b, sep)
    kins = [pa.kin, pb.kin]
    lo, hi = _pair_window(pa, pb, shared_tol_km)
    if lo > hi:
        return []
    segs, n = _scan_violations(kins[0], kins[1], lo, hi, sep - TOL_KM,
                               np.empty((8, 4)), 0, np.empty((256, 4)), np.empty(64))
    found = np.column_stack([np.zeros((n, 1)), np.ones((n, 1)), segs[:n]])
    return _violations(kins, found, (0, 1))


def _team(motions, separation_km, ids, shared_tol_km, find_violations: bool):
    sep = _check(separation_km)
    names = list(range(len(motions))) if ids is None else list(ids)
    if len(names) != len(motions):
        raise ValueError(f"{len(names)} ids for {len(motions)} motions")
    flying = [k for k, m in enumerate(motions) if m is not None]
    preps = [Prepared(motions[k], sep) for k in flying]
    kins = [p.kin for p in preps]
    names = [names[k] for k in flying]
    if len(kins) < 2:
        return [], None
    lo, hi = _windows(preps, shared_tol_km)
    off = np.concatenate([[0], np.cumsum([len(k) for k in kins])]).astype(np.int64)
    kin = np.ascontiguousarray(np.concatenate(kins))
    t0 = float(min(k[0, 2] for k in kins))
    span = float(max(k[-1, 2] for k in kins)) - t0
    v_max = max(max(float(motions[k][:, _V].max()) for k in flying) / 1000.0, 1e-9)
    most = max(1, min(_MAX_BUCKETS, _MAX_CELLS // len(kins)))
    dt = max(sep / v_max, span / most, 1e-6)
    nb = max(1, int(math.ceil(span / dt)))
    boxes = _team_boxes(kin, off, t0, dt, nb)
    grid = np.stack([_positions(k, t0 + dt * np.arange(nb + 1)) for k in kins])
    if find_violations:
        found = _team_scan(kin, off, lo, hi, t0, dt, boxes, grid, sep - TOL_KM, False)
        violations = _violations(kins, found, names)
        if violations:  # the least distance is in one of them, found exactly
            c = min(violations, key=lambda x: x.distance_km)
            return violations, Approach(c.uavs, c.t_s, c.distance_km, c.at_km)
        bounds = (np.inf,)
    else:  # below the separation first: that prunes more
        violations, bounds = [], (sep, np.inf)
    for bound in bounds:
        d, t, u, v = _team_scan(kin, off, lo, hi, t0, dt, boxes, grid, bound, True)[0]
        if u >= 0:
            break
    else:
        return violations, None
    u, v = int(u), int(v)
    return violations, Approach((names[u], names[v]), float(t), float(d),
                                _midpoint(kins[u], kins[v], t))


def check_team(motions: Sequence[np.ndarray | None], separation_km: float, ids=None,
               shared_tol_km: float = SHARED_TOL_KM) -> Separation:
    """Every conflict between the UAVs of a team, and its least non-exempt distance.

    Parameters
    ----------
    motions
        One motion per UAV (``None`` for a UAV that does not fly).
    separation_km
        The least distance two UAVs must keep; also the radius of the exempt discs.
    ids
        The UAVs' names in the result (default: their indices in ``motions``).
    shared_tol_km
        Starts (targets) closer than this are shared.
    """
    violations, closest = _team(motions, separation_km, ids, shared_tol_km, True)
    return Separation(tuple(violations), closest)


def min_separation_km(motions: Sequence[np.ndarray | None], separation_km: float,
                      shared_tol_km: float = SHARED_TOL_KM) -> float | None:
    """The least distance between any two UAVs at the same instant, exempt times excluded,
    exact to :data:`TOL_KM` (``None`` with fewer than two UAVs sharing non-exempt time)."""
    _, closest = _team(motions, separation_km, None, shared_tol_km, False)
    return closest.distance_km if closest else None


def after(before: np.ndarray | None, motion_rows: np.ndarray | None) -> np.ndarray | None:
    """A UAV's motion ``motion_rows`` after ``before`` (what it flies until the first
    row's start, e.g. the rest of an old leg when it replans); either may be ``None``."""
    if motion_rows is None or before is None:
        return motion_rows
    return np.ascontiguousarray(np.concatenate([before, motion_rows]))


def window(motion_rows: np.ndarray, t_from: float, t_to: float) -> np.ndarray | None:
    """The part of a motion flown from ``t_from`` to ``t_to`` (rows cut at both ends);
    ``None`` when it flies none of that time."""
    m = np.asarray(motion_rows, dtype=float)
    keep = (m[:, _T1] > t_from) & (m[:, _T0] < t_to)
    rows = m[keep].copy()
    if not len(rows):
        return None
    first, last = rows[0], rows[-1]
    if first[_T0] < t_from:
        first[_S0] += first[_V] * (t_from - first[_T0]) / 1000.0
        first[_T0] = t_from
    last[_T1] = min(last[_T1], t_to)
    return np.ascontiguousarray(rows)
