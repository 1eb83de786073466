"""Separation in time: speed profiles that let UAVs pass the same places at different
moments without changing their paths (path-velocity decomposition).

A UAV's *timetable* says when it passes chosen points of its flown trajectory: arc
lengths ``s_km`` (the first 0, the last the trajectory's length) and the times ``t_s`` it
is there (the first its departure, the last its arrival). Between two knots it flies at
one constant speed, within its ``[vmin, vmax]``; a timetable of two knots is today's
constant speed. Knots lie on straight pieces only, so every speed change is at a point
an autopilot can be given as a waypoint (``DO_CHANGE_SPEED`` there); the departure and the
arrival never move, so the flown length and the ETA stay exact.

:func:`schedule_team` plans the team's timetables one UAV after another, the UAVs with the
least speed slack first: each is given the timetable that keeps it clear of every UAV
timed before it (and of the UAVs that do not replan), found on knots every
:data:`KNOT_KM` along its path (:func:`uavplan._spacetime.schedule`), its speed kept
wherever it need not change. The clearance it keeps is the separation plus what the
knots' spacing and the others' sampling (every :data:`SAMPLE_S`) could hide, so that the
exact check that follows (:mod:`uavplan.separation`) finds nothing it missed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from . import _spacetime as ST
from . import separation as sep_mod
from .smoothing import Trajectory
from .stop import NEVER, Stop

__all__ = ["Timetable", "schedule_team", "SPEED_RTOL"]

#: Relative slack on the speed bounds (a timetable solved to rounding).
SPEED_RTOL = 1e-9

_LINE = 0


@dataclass(frozen=True, eq=False)
class Timetable:
    """When a UAV passes its knots: arc lengths ``s_km`` (increasing, 0 first, the
    trajectory's length last) and times ``t_s`` (increasing)."""

    s_km: np.ndarray
    t_s: np.ndarray

    @classmethod
    def constant(cls, length_km: float, departure_s: float, arrival_s: float) -> Timetable:
        return cls(np.array([0.0, length_km]), np.array([departure_s, arrival_s]))

    @property
    def speeds_mps(self) -> np.ndarray:
        """The speed between each knot and the next."""
        return np.diff(self.s_km) * 1000.0 / np.diff(self.t_s)

    @property
    def changes(self) -> int:
        """Speed changes along the way."""
        return len(self.s_km) - 2

    def time_at(self, s_km):
        """When the UAV passes arc length ``s_km``."""
        return np.interp(s_km, self.s_km, self.t_s)

    def s_at(self, t_s):
        """The arc length flown at time ``t_s``."""
        return np.interp(t_s, self.t_s, self.s_km)

    def motion(self, trajectory: Trajectory) -> np.ndarray:
        """The UAV's motion flying ``trajectory`` to this timetable."""
        return sep_mod.motion(trajectory, float(self.t_s[0]), self.speeds_mps, self.s_km[:-1])

    def fits(self, vmin: float, vmax: float) -> bool:
        """Whether every speed lies in ``[vmin, vmax]`` (to :data:`SPEED_RTOL`)."""
        dt = np.diff(self.t_s)
        if not np.all(dt > 0):
            return False
        v = self.speeds_mps
        return bool(np.all(v >= vmin * (1 - SPEED_RTOL)) and np.all(v <= vmax * (1 + SPEED_RTOL)))


def _line_spans(trajectory: Trajectory) -> np.ndarray:
    """``(k, 2)`` arc-length spans of the trajectory's straight pieces."""
    lines = trajectory.pieces[:, 0] == _LINE
    cum = trajectory.cum_km
    spans = np.column_stack([cum[:-1][lines], cum[1:][lines]])
    return spans[spans[:, 1] > spans[:, 0]]


def _snap(spans: np.ndarray, s: float, down: bool) -> float | None:
    """The nearest arc length on a straight piece at or below (``down``) or at or above
    ``s``; ``None`` where there is none."""
    if down:
        ok = spans[:, 0] <= s
        if not ok.any():
            return None
        k = np.flatnonzero(ok)[-1]
        return float(min(s, spans[k, 1]))
    ok = spans[:, 1] >= s
    if not ok.any():
        return None
    k = np.flatnonzero(ok)[0]
    return float(max(s, spans[k, 0]))


#: Knots of a schedule at most this far apart along the path (km).
KNOT_KM = 0.25
#: The scheduled UAVs' positions are sampled this often (s).
SAMPLE_S = 0.5


def _knots(trajectory: Trajectory, step_km: float) -> np.ndarray:
    """Arc lengths every ``step_km`` or less, each piece's ends included."""
    cum = trajectory.cum_km
    parts = [np.linspace(a, b, max(int(np.ceil((b - a) / step_km)), 1) + 1)[:-1]
             for a, b in zip(cum[:-1], cum[1:], strict=True) if b > a]
    return np.append(np.concatenate(parts) if parts else np.zeros(0), cum[-1])


def _compress(trajectory: Trajectory, s_km: np.ndarray, t_s: np.ndarray) -> Timetable:
    """The knots where the speed changes, moved off arcs: a knot inside an arc is dropped
    (the arc is flown at one speed between the knots around it)."""
    slope = np.diff(t_s) / np.maximum(np.diff(s_km), 1e-300)
    change = np.flatnonzero(np.abs(np.diff(slope)) > 1e-9 * np.abs(slope[1:])) + 1
    keep = np.zeros(len(s_km), dtype=bool)
    keep[[0, -1]] = True
    keep[change] = True
    spans = _line_spans(trajectory)
    on_line = np.zeros(len(s_km), dtype=bool)
    for a, b in spans:
        on_line |= (s_km >= a - 1e-12) & (s_km <= b + 1e-12)
    keep &= on_line | (np.arange(len(s_km)) == 0) | (np.arange(len(s_km)) == len(s_km) - 1)
    return Timetable(s_km[keep], t_s[keep])


def schedule_team(
    trajectories: Sequence[Trajectory | None],
    departures_s: Sequence[float],
    arrivals_s: Sequence[float],
    speed_ranges: Sequence[tuple[float, float]],
    separation_km: float,
    fixed: Sequence[np.ndarray] = (),
    stop: Stop = NEVER,
) -> tuple[list[Timetable | None], list[int]]:
    """Timetables that keep the team apart in time, UAV after UAV (prioritized planning in
    time): the UAVs with least speed slack first, each one's timetable chosen to avoid
    every UAV scheduled before it and the ``fixed`` motions.

    Returns the timetables (``None`` for a UAV that does not fly; constant speed for one
    that could not be scheduled) and the UAVs that could not be scheduled.
    """
    n = len(trajectories)
    flying = [k for k in range(n) if trajectories[k] is not None]
    tables: list[Timetable | None] = [None] * n
    if not flying:
        return tables, []
    v_top = max(speed_ranges[k][1] for k in flying)
    radius = separation_km + KNOT_KM / 2.0 + v_top * SAMPLE_S / 2000.0
    knots = {k: _knots(trajectories[k], KNOT_KM) for k in flying}
    points = {k: trajectories[k].at(knots[k]) for k in flying}
    every = np.concatenate([points[k] for k in flying])
    fixed_tracks = [sep_mod.track(m, SAMPLE_S) for m in fixed]
    if fixed_tracks:
        every = np.concatenate([every, *[t[:, 1:3] for t in fixed_tracks]])
    lo, hi = every.min(axis=0) - radius, every.max(axis=0) + radius
    shape = np.maximum(np.ceil((hi - lo) / radius).astype(np.int64), 1)
    spans_s = [arrivals_s[k] - departures_s[k] for k in flying]
    capacity = int(sum(s / SAMPLE_S + len(knots[k]) + 2 for k, s in zip(flying, spans_s,
                                                                         strict=True)))
    capacity += sum(len(t) for t in fixed_tracks) + 16
    grid = ST.new_grid(lo[0], lo[1], radius, int(shape[0]), int(shape[1]), capacity)
    owners = n + len(fixed)
    for k, tr in enumerate(fixed_tracks):
        ST.add_samples(*grid, tr, float(n + k))
    starts = np.array([points[k][0] for k in flying])
    ends = np.array([points[k][-1] for k in flying])

    def slack(k: int) -> float:
        return (arrivals_s[k] - departures_s[k]) - trajectories[k].length_km * 1000.0 / \
            speed_ranges[k][1]

    failed = []
    for k in sorted(flying, key=lambda k: (slack(k), k)):
        if stop():
            failed += [j for j in flying if tables[j] is None and j not in failed]
            break
        s_km, xy = knots[k], points[k]
        skip = np.zeros((len(s_km), owners), dtype=np.bool_)
        for q, j in enumerate(flying):
            near_start = np.hypot(*(xy - starts[q]).T) < separation_km
            near_end = np.hypot(*(xy - ends[q]).T) < separation_km
            if j != k and np.allclose(starts[q], xy[0], atol=sep_mod.SHARED_TOL_KM):
                skip[near_start, j] = True
            if j != k and np.allclose(ends[q], xy[-1], atol=sep_mod.SHARED_TOL_KM):
                skip[near_end, j] = True
        vmin, vmax = speed_ranges[k]
        steps = len(s_km) - 1
        half = SAMPLE_S / 2.0 + KNOT_KM * 1000.0 / (2.0 * vmin)
        # bounds eased a little, so that a UAV at a bound (rounding) still fits
        times = ST.schedule(s_km, xy, np.full(steps, vmin * (1.0 - SPEED_RTOL / 10)),
                            np.full(steps, vmax * (1.0 + SPEED_RTOL / 10)),
                            float(departures_s[k]), float(arrivals_s[k]), *grid, radius, half,
                            skip)
        if len(times):
            tables[k] = _compress(trajectories[k], s_km, times)
            if not tables[k].fits(vmin, vmax):
                tables[k] = None
        if tables[k] is None:
            failed.append(k)
            tables[k] = Timetable.constant(trajectories[k].length_km, departures_s[k],
                                           arrivals_s[k])
        ST.add_samples(*grid, sep_mod.track(tables[k].motion(trajectories[k]), SAMPLE_S),
                       float(k))
    return tables, failed
