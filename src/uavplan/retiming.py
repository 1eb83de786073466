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
#: What a tight timetable keeps beyond the separation (km).
TIGHT_KM = 0.01
#: The occupancy grid's time buckets (s), and the most list heads its cells and buckets
#: may take (a longer mission gets longer buckets).
BUCKET_S = 30.0
MAX_HEADS = 1 << 24


def _knots(trajectory: Trajectory, step_km: float) -> np.ndarray:
    """Arc lengths every ``step_km`` or less, each piece's ends included."""
    cum = trajectory.cum_km
    lo, span = cum[:-1], np.diff(cum)
    keep = span > 0
    lo, span = lo[keep], span[keep]
    count = np.maximum(np.ceil(span / step_km).astype(np.int64), 1)
    k = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    s = np.repeat(lo, count) + np.repeat(span / count, count) * k
    return np.append(s, cum[-1])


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


class Scheduler:
    """Timetables planned one UAV after another around an occupancy grid of those already
    timed (and of ``fixed`` motions: UAVs that do not replan).

    The grid covers ``extent_km`` (``(xmin, ymin, xmax, ymax)``: every path it will be asked
    about) and, in buckets of :data:`BUCKET_S`, the times ``span_s``; ``capacity`` bounds
    the samples it holds (besides ``fixed``); ``owners`` numbers the UAVs (the fixed
    motions are owners ``owners, owners + 1, ...``). ``ends[k]`` are UAV ``k``'s start and
    target, for the exemptions at shared ones.
    """

    def __init__(self, extent_km, capacity: int, owners: int, ends, separation_km: float,
                 v_top_mps: float, fixed: Sequence[np.ndarray] = (),
                 span_s: tuple[float, float] = (0.0, 0.0)) -> None:
        self.sep = separation_km
        self.radius = separation_km + KNOT_KM / 2.0 + v_top_mps * SAMPLE_S / 2000.0
        tracks = [sep_mod.track(m, SAMPLE_S) for m in fixed]
        lo = np.array(extent_km[:2], dtype=float) - self.radius
        hi = np.array(extent_km[2:], dtype=float) + self.radius
        for t in tracks:
            lo = np.minimum(lo, t[:, 1:3].min(axis=0) - self.radius)
            hi = np.maximum(hi, t[:, 1:3].max(axis=0) + self.radius)
        shape = np.maximum(np.ceil((hi - lo) / self.radius).astype(np.int64), 1)
        t0, t1 = span_s
        for t in tracks:
            t0, t1 = min(t0, float(t[0, 0])), max(t1, float(t[-1, 0]))
        cells = int(shape[0]) * int(shape[1])
        nt = int(min(max(1, np.ceil((t1 - t0) / BUCKET_S)), max(1, MAX_HEADS // cells)))
        bucket_s = max((t1 - t0) / nt, 1e-9)
        capacity += sum(len(t) for t in tracks) + 16
        self.grid = ST.new_grid(lo[0], lo[1], self.radius, int(shape[0]), int(shape[1]),
                                int(capacity), t0, bucket_s, nt)
        self.owners = owners + len(fixed)
        self.ends = np.asarray(ends, dtype=float).reshape(-1, 2, 2)
        # which UAVs share a start (a target) with which
        self.shared = [np.all(np.abs(self.ends[:, None, e] - self.ends[None, :, e])
                              <= sep_mod.SHARED_TOL_KM, axis=2) for e in (0, 1)]
        for k, t in enumerate(tracks):
            ST.add_samples(*self.grid, t, float(owners + k))

    def _skip(self, k: int, xy: np.ndarray) -> np.ndarray:
        """Per knot, the owners that do not block it: those sharing UAV ``k``'s start
        (target) near that start (target)."""
        skip = np.zeros((len(xy), self.owners), dtype=np.bool_)
        skip[:, k] = True  # its own holding loops, timed before it
        for e, shared in enumerate(self.shared):
            others = np.flatnonzero(shared[k])
            others = others[others != k]
            if len(others):
                near = np.hypot(*(xy - self.ends[k, e]).T) < self.sep
                skip[np.ix_(near, others)] = True
        return skip

    def timetable(self, k: int, trajectory: Trajectory, departure_s: float, arrival_s: float,
                  speed_range_mps: tuple[float, float], hold_km: float = 0.0,
                  arc_cap_mps: float | None = None, tight: bool = False,
                  hold_mps: float | None = None) -> Timetable | None:
        """UAV ``k``'s timetable clear of the UAVs timed so far, or ``None``. Its first
        ``hold_km`` (holding loops) are one stretch, flown at one speed, ``hold_mps`` when
        given (the others kept clear of the loops flown at it); ``arc_cap_mps``
        caps the speed on the arcs (turns sized for that speed: a bank limit). ``tight``
        keeps clear by the separation alone, not what the knots and the samples could hide
        (for UAVs that start or end as close as the separation allows; the exact check
        decides)."""
        s_km = _knots(trajectory, KNOT_KM)
        s_km = np.concatenate([[0.0], s_km[s_km > hold_km]]) if hold_km > 0 else s_km
        if hold_km > 0:
            s_km = np.insert(s_km, 1, hold_km) if s_km[1] > hold_km else s_km
        xy = trajectory.at(s_km)
        vmin, vmax = speed_range_mps
        steps = len(s_km) - 1
        half = SAMPLE_S / 2.0 + (0.0 if tight else KNOT_KM * 1000.0 / (2.0 * vmin))
        radius = self.sep + TIGHT_KM if tight else self.radius
        # bounds eased a little, so that a UAV at a bound (rounding) still fits
        lo = np.full(steps, vmin * (1.0 - SPEED_RTOL / 10))
        hi = np.full(steps, vmax * (1.0 + SPEED_RTOL / 10))
        if hold_km > 0 and hold_mps is not None:
            lo[0], hi[0] = hold_mps * (1.0 - SPEED_RTOL / 10), hold_mps * (1.0 + SPEED_RTOL / 10)
        if arc_cap_mps is not None:
            mid = 0.5 * (s_km[:-1] + s_km[1:])
            spans = _line_spans(trajectory)
            on_line = ((mid[:, None] >= spans[:, 0]) & (mid[:, None] <= spans[:, 1])).any(axis=1)
            hi[~on_line] = np.minimum(hi[~on_line], arc_cap_mps * (1.0 + SPEED_RTOL / 10))
        times = ST.schedule(s_km, xy, lo, hi, float(departure_s), float(arrival_s),
                            *self.grid, radius, half, self._skip(k, xy))
        if not len(times):
            return None
        table = _compress(trajectory, s_km, times)
        return table if table.fits(vmin, vmax) else None

    def add(self, k: int, motion_rows: np.ndarray, from_s: float = -np.inf,
            to_s: float = np.inf) -> None:
        """UAV ``k``'s motion from ``from_s`` to ``to_s`` is timed: the others keep clear
        of it."""
        track = sep_mod.track(motion_rows, SAMPLE_S)
        ST.add_samples(*self.grid, track[(track[:, 0] >= from_s) & (track[:, 0] <= to_s)],
                       float(k))


def slack_order(trajectories, departures_s, arrivals_s, speed_ranges) -> list[int]:
    """The flying UAVs, least speed slack (the time they could still lose) first."""
    flying = [k for k, tr in enumerate(trajectories) if tr is not None]
    return sorted(flying, key=lambda k: ((arrivals_s[k] - departures_s[k])
                                         - trajectories[k].length_km * 1000.0
                                         / speed_ranges[k][1], k))


def sample_capacity(trajectories, departures_s, arrivals_s) -> int:
    """Samples the grid needs for these UAVs (each timed once)."""
    return int(sum((a - d) / SAMPLE_S + tr.length_km / KNOT_KM + 4
                   for tr, d, a in zip(trajectories, departures_s, arrivals_s, strict=True)
                   if tr is not None))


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
    time, :func:`slack_order`): each one's timetable avoids every UAV timed before it and
    the ``fixed`` motions.

    Returns the timetables (``None`` for a UAV that does not fly; constant speed for one
    that could not be timed) and the UAVs that could not be timed.
    """
    n = len(trajectories)
    tables: list[Timetable | None] = [None] * n
    flying = [k for k in range(n) if trajectories[k] is not None]
    if not flying:
        return tables, []
    pts = np.concatenate([trajectories[k].sample(KNOT_KM) for k in flying])
    ends = [(tr.at(0.0), tr.at(tr.length_km)) if tr is not None else (np.full(2, np.nan),) * 2
            for tr in trajectories]
    scheduler = Scheduler((*pts.min(axis=0), *pts.max(axis=0)),
                          sample_capacity(trajectories, departures_s, arrivals_s), n, ends,
                          separation_km, max(speed_ranges[k][1] for k in flying), fixed,
                          (min(departures_s[k] for k in flying),
                           max(arrivals_s[k] for k in flying)))
    failed = []
    for k in slack_order(trajectories, departures_s, arrivals_s, speed_ranges):
        table = None if stop() else scheduler.timetable(k, trajectories[k], departures_s[k],
                                                        arrivals_s[k], speed_ranges[k])
        if table is None:
            failed.append(k)
            table = Timetable.constant(trajectories[k].length_km, departures_s[k],
                                       arrivals_s[k])
        tables[k] = table
        scheduler.add(k, table.motion(trajectories[k]))
    return tables, failed
