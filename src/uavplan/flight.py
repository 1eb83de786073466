"""What a UAV can fly: bank angle, load factor and least turn radius at a speed, and the
timing of a trajectory whose turns depend on the speed it is flown at.

A fixed-wing UAV in a coordinated level turn at speed ``v`` and bank ``phi`` flies a
circle of radius ``r = v^2 / (g tan(phi))`` with load factor ``n = 1 / cos(phi)``. With a
bank limit, the least radius grows with the square of the speed: the speed the decider
assigns (flown length / flight time) sets the radius of the corners, which sets the flown
length. :class:`FlownPath` solves that circle exactly; :class:`FixedLength` is the timing
of a path whose length does not depend on the speed (turns of one radius).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from scipy.optimize import brentq

from .smoothing import (
    Trajectory,
    _arc_gap_km,
    _cuts_threat,
    _from_pieces,
    _legs,
    _point_segment_km,
    merge_collinear,
    shortcut,
    smooth_path,
)

__all__ = [
    "G_MPS2",
    "TurnLimit",
    "bank_deg",
    "bank_radius_km",
    "load_factor",
    "Envelope",
    "envelope",
    "Timing",
    "FixedLength",
    "FlownPath",
    "Unflyable",
    "Verdict",
    "verdict",
    "flown_legs",
]

#: Standard gravity (m/s^2).
G_MPS2 = 9.80665

#: Relative slack of the radius checks: a fixed point solved to rounding.
RADIUS_RTOL = 1e-9

_ARC = 1
_FULL_TURN = 2.0 * math.pi - 1e-9  # an arc of at least this sweep is a holding loop


def bank_deg(speed_mps: float, radius_km: float) -> float:
    """The bank (degrees) of a coordinated level turn of ``radius_km`` at ``speed_mps``."""
    return math.degrees(math.atan(speed_mps * speed_mps / (G_MPS2 * radius_km * 1000.0)))


def bank_radius_km(speed_mps: float, bank: float) -> float:
    """The radius (km) of a coordinated level turn at ``speed_mps`` and ``bank`` degrees
    (0 at 90 degrees)."""
    if bank >= 90.0:
        return 0.0
    return speed_mps * speed_mps / (G_MPS2 * math.tan(math.radians(bank))) / 1000.0


def load_factor(bank: float) -> float:
    """The load factor ``1 / cos(bank)`` of a level turn at ``bank`` degrees."""
    return 1.0 / math.cos(math.radians(bank))


@dataclass(frozen=True)
class TurnLimit:
    """The least turn radius of a UAV as a function of its speed.

    Without ``max_bank_deg`` every turn has radius ``min_radius_km`` whatever the speed;
    with it, ``r(v) = max(v^2 / (g tan(max_bank_deg)), min_radius_km)``.
    """

    speed_mps: tuple[float, float]
    max_bank_deg: float | None = None
    min_radius_km: float = 0.5

    @classmethod
    def of(cls, uav) -> TurnLimit:
        """A scenario UAV's limit; with a bank limit, ``min_turn_radius_km`` is a floor only
        when the scenario gives it."""
        if uav.max_bank_deg is None:
            return cls(tuple(uav.speed_mps), None, uav.min_turn_radius_km)
        floor = uav.min_turn_radius_km if "min_turn_radius_km" in uav.model_fields_set else 0.0
        return cls(tuple(uav.speed_mps), uav.max_bank_deg, floor)

    @property
    def speed_dependent(self) -> bool:
        return self.max_bank_deg is not None

    def radius_km(self, speed_mps: float) -> float:
        """``r(v)``, the least radius at ``speed_mps``."""
        if self.max_bank_deg is None:
            return self.min_radius_km
        r = speed_mps * speed_mps / (G_MPS2 * math.tan(math.radians(self.max_bank_deg)))
        return max(r / 1000.0, self.min_radius_km)

    @property
    def planning_radius_km(self) -> float:
        """The radius at the top speed: corners that take it take every radius the UAV may
        need (what the shortcuts and the planners' keep-out margin use)."""
        return self.radius_km(self.speed_mps[1])


# -- what a trajectory asks of the aircraft ------------------------------------------------------


@dataclass(frozen=True)
class Envelope:
    """What a trajectory flown at a speed asks of the aircraft: the largest bank (degrees),
    the largest load factor and the smallest radius flown (``None`` when straight)."""

    max_bank_deg_flown: float
    max_load_factor: float
    min_radius_km: float | None

    def to_dict(self) -> dict:
        return {"max_bank_deg_flown": self.max_bank_deg_flown,
                "max_load_factor": self.max_load_factor,
                "min_turn_radius_km": self.min_radius_km}


def _piece_speeds(traj: Trajectory, speed_mps) -> np.ndarray:
    v = np.asarray(speed_mps, dtype=float)
    if v.ndim == 0:
        return np.full(len(traj.pieces), float(v))
    if v.shape != (len(traj.pieces),):
        raise ValueError(f"a speed per piece: {len(traj.pieces)} speeds, got {v.shape}")
    return v


def envelope(traj: Trajectory, speed_mps) -> Envelope:
    """The bank, load factor and radius a trajectory needs at ``speed_mps``.

    ``speed_mps`` is one speed, or one per piece of ``traj`` (a speed profile: each arc is
    judged at the speed it is flown at, e.g. legs flown at different speeds joined with
    :meth:`Trajectory.then`). Bank ``atan(v^2 / (g r))``; load factor ``1 / cos(bank)``.
    """
    v = _piece_speeds(traj, speed_mps)
    arc = traj.pieces[:, 0] == _ARC
    if not arc.any():
        return Envelope(0.0, 1.0, None)
    r = traj.pieces[arc, 5]
    bank = max(bank_deg(s, rr) for s, rr in zip(v[arc], r, strict=True))
    return Envelope(bank, load_factor(bank), float(r.min()))


# -- timing under a speed-dependent radius -------------------------------------------------------


@dataclass(frozen=True)
class Timing:
    """How a UAV flies its path in a given time: its speed, the radius of its corners and
    its holding loops (``hold_loops`` circles of ``hold_radius_km`` first)."""

    speed_mps: float
    radius_km: float
    hold_loops: int = 0
    hold_radius_km: float = 0.0


@dataclass(frozen=True)
class FixedLength:
    """The timing of a path flown ``flown_km`` long at every speed: turns of one radius
    (``limit`` without a bank limit), holding loops of at least that radius.

    Eq. 4's window ``[L / vmax, L / vmin]``, the speed ``L / T`` clamped to the range, and
    holding loops that fill the time exactly: what :class:`FlownPath` answers without a
    bank limit, and the decider's timing of a path it knows only by its length.
    """

    flown_km: float
    limit: TurnLimit

    def length_km(self, speed_mps: float) -> float:
        """The flown length (the same at every speed)."""
        return self.flown_km

    def window_s(self) -> tuple[float, float]:
        vmin, vmax = self.limit.speed_mps
        m = self.flown_km * 1000.0
        return m / vmax, m / vmin

    def speed_for(self, flight_s: float) -> Timing:
        vmin, vmax = self.limit.speed_mps
        v = self.flown_km * 1000.0 / flight_s
        return Timing(min(max(v, vmin), vmax), self.limit.min_radius_km)

    def hold_from_s(self) -> float:
        r = self.limit.min_radius_km
        return (self.flown_km + 2.0 * math.pi * r) * 1000.0 / self.limit.speed_mps[1]

    def slower_than_s(self, speed_mps: float) -> tuple[float, float]:
        """The earliest flight times, without and with holding loops, from which the path
        is flown at ``speed_mps`` or slower."""
        loop = 2.0 * math.pi * self.limit.min_radius_km
        return (self.flown_km * 1000.0 / speed_mps,
                (self.flown_km + loop) * 1000.0 / speed_mps)

    def hold_at(self, speed_mps: float, flight_s: float) -> Timing | None:
        """Holding loops that fill ``flight_s`` at ``speed_mps`` (``None`` when not even
        one loop fits)."""
        return _hold_at(speed_mps, flight_s, self.flown_km, self.limit.min_radius_km)

    def hold_for(self, flight_s: float) -> Timing:
        vmin, vmax = self.limit.speed_mps
        r = self.limit.min_radius_km
        length = self.flown_km
        loop = 2.0 * math.pi * r
        v = min(max(vmin, (length + loop) * 1000.0 / flight_s), vmax)
        extra = v * flight_s / 1000.0 - length
        loops = max(1, int(math.floor(extra / loop + 1e-12)))
        return Timing(v, r, loops, extra / (2.0 * math.pi * loops))


@dataclass(frozen=True, eq=False)
class _Fillets:
    """The length of a polyline filleted at radius ``r`` in closed form (what
    :func:`smooth_path` flies): each corner ``k`` takes radius ``min(r, cap_k)``, where
    ``cap_k`` is what its two legs leave it when shared with the neighbouring corners, and
    its arc cuts ``radius (2 tan(theta / 2) - theta)`` off the polyline, so
    ``L(r) = polyline - sum_k min(r, cap_k) cut_k``. The timing's searches use it; the
    lengths flown come from the trajectory itself."""

    polyline_km: float
    cap_km: np.ndarray
    cut: np.ndarray
    free_km: float  # the largest radius every corner takes whole
    total_cut: float

    @classmethod
    def of(cls, points) -> _Fillets:
        """The closed form of ``points`` filleted as :func:`smooth_path` does it."""
        pts = merge_collinear(points)
        if len(pts) < 2:
            return cls(0.0, np.zeros(0), np.zeros(0), math.inf, 0.0)
        _, length, cross, dot = _legs(pts)
        theta = np.arctan2(cross, dot)  # as smooth_path has them
        half_tan = np.tan(np.minimum(np.abs(theta), np.pi - 1e-6) / 2.0)
        demand = np.zeros(len(length))
        demand[:-1] += half_tan
        demand[1:] += half_tan
        room = length / np.maximum(demand, 1e-300)
        cap, cut = np.minimum(room[:-1], room[1:]), 2.0 * half_tan - np.abs(theta)
        return cls(float(length.sum()), cap, cut, float(cap.min(initial=math.inf)),
                   float(cut.sum()))

    def length_km(self, radius_km: float) -> float:
        if radius_km <= self.free_km:
            return self.polyline_km - radius_km * self.total_cut
        return self.polyline_km - float(np.minimum(radius_km, self.cap_km) @ self.cut)


@dataclass(frozen=True, eq=False)
class FlownPath:
    """The polyline a UAV flies for one candidate, and the timing it allows.

    ``kept`` are the indices of the waypoints the flown polyline keeps (all of them
    without shortcuts); ``corners_km`` those waypoints. Corners are filleted with arcs of
    ``r(v)`` at the speed ``v`` they are flown at, so the flown length ``L(v)`` depends on
    the speed. ``L`` does not increase with the radius (a larger fillet cuts more of its
    corner) and ``r(v)`` does not decrease with the speed, so:

    - ``v -> L(v) / v`` is strictly decreasing: the times the path can be flown in
      without holding loops are one interval, ``[L(vmax) / vmax, L(vmin) / vmin]``;
    - ``v -> v T - L(v)`` is strictly increasing: for a time ``T`` in that interval
      exactly one speed flies the path in ``T``, found by Brent's method on
      ``[vmin, vmax]``; the path is then built at a radius ``r(v')`` for a ``v'`` at or
      just above the root, and the speed taken as ``L(v') / T``, so that speed x time is
      the flown length to rounding and no corner is tighter than the speed allows.

    The searches run on ``L`` in closed form (:class:`_Fillets`), the lengths flown are
    the trajectory's. Without a bank limit the radius does not depend on the speed and
    every answer is :class:`FixedLength`'s. Lengths, the window and the first holding time
    are kept once computed (the decider asks for them again each time it is called).
    """

    waypoints_km: np.ndarray
    kept: np.ndarray
    limit: TurnLimit
    _memo: dict = field(default_factory=dict, repr=False)  # radius -> length, and answers

    @classmethod
    def plan(cls, waypoints_km, mesh, limit: TurnLimit, shortcuts: bool = True,
             keep_first_leg: bool = False) -> FlownPath:
        """The flown polyline of a mesh path: with ``shortcuts``, :func:`shortcut` of it at
        the radius of the top speed (see :attr:`TurnLimit.planning_radius_km`)."""
        pts = np.asarray(waypoints_km, dtype=float).reshape(-1, 2)
        if shortcuts:
            kept = shortcut(pts, mesh, limit.planning_radius_km, keep_first_leg)
        else:
            kept = np.arange(len(pts), dtype=np.int64)
        return cls(pts, kept, limit)

    @property
    def corners_km(self) -> np.ndarray:
        return self.waypoints_km[self.kept]

    def trajectory(self, timing: Timing, hold_clockwise: bool = False) -> Trajectory:
        """The trajectory flown with ``timing``: holding loops, then the corners filleted at
        ``timing.radius_km``."""
        traj = smooth_path(self.corners_km, timing.radius_km, timing.hold_loops,
                           timing.hold_radius_km, hold_clockwise)
        if not timing.hold_loops:
            self._memo.setdefault(timing.radius_km, traj.length_km)
        return traj

    @property
    def top_trajectory(self) -> Trajectory:
        """The trajectory flown at the top speed, whose corners take every radius a slower
        speed needs."""
        if "top" not in self._memo:
            top = self.limit.speed_mps[1]
            self._memo["top"] = self.trajectory(Timing(top, self.limit.radius_km(top)))
        return self._memo["top"]

    def length_km(self, speed_mps: float) -> float:
        """The flown length without holding loops at ``speed_mps``."""
        return self._length_at(self.limit.radius_km(speed_mps))

    def _length_at(self, radius_km: float) -> float:
        known = self._memo.get(radius_km)
        if known is None:
            known = self._memo[radius_km] = smooth_path(self.corners_km, radius_km).length_km
        return known

    def _fixed(self) -> FixedLength:
        return FixedLength(self.length_km(self.limit.speed_mps[0]), self.limit)

    def window_s(self) -> tuple[float, float]:
        """The flight times reachable without holding loops (Eq. 4 at ``L(v)``)."""
        if "window" not in self._memo:
            vmin, vmax = self.limit.speed_mps
            self._memo["window"] = (self.length_km(vmax) * 1000.0 / vmax,
                                     self.length_km(vmin) * 1000.0 / vmin)
        return self._memo["window"]

    def speed_for(self, flight_s: float) -> Timing:
        """The speed (and corner radius) that flies the path in ``flight_s``, clamped to the
        speed range when ``flight_s`` is outside :meth:`window_s`."""
        if not self.limit.speed_dependent:
            return self._fixed().speed_for(flight_s)
        vmin, vmax = self.limit.speed_mps

        def excess(v, length_km=self.length_km):  # v T - L(v), metres: increasing
            return v * flight_s - length_km(v) * 1000.0

        if excess(vmin) >= 0.0:  # at or after the window: the slowest speed
            return Timing(float(vmin), self.limit.radius_km(vmin))
        if excess(vmax) <= 0.0:  # at or before it: the fastest
            return Timing(float(vmax), self.limit.radius_km(vmax))
        up = _just_above(_root(excess, vmin, vmax, self._model_length_km), excess, vmax)
        r = self.limit.radius_km(up)
        return Timing(float(self._length_at(r) * 1000.0 / flight_s), r)

    def _model_length_km(self, speed_mps: float) -> float:
        """:meth:`length_km` from the closed form (:class:`_Fillets`)."""
        if "model" not in self._memo:
            self._memo["model"] = _Fillets.of(self.corners_km)
        return self._memo["model"].length_km(self.limit.radius_km(speed_mps))

    def _hold_time(self, speed_mps: float, length_km=None) -> float:
        """The flight time of the path and one holding loop of ``r(v)`` at ``speed_mps``."""
        r = self.limit.radius_km(speed_mps)
        length = (length_km or self.length_km)(speed_mps)
        return (length + 2.0 * math.pi * r) * 1000.0 / speed_mps

    def _fastest_hold(self) -> float:
        """The speed of :meth:`hold_from_s`: the one minimising :meth:`_hold_time`.

        In closed form: between the speeds where ``r(v)`` leaves its floor or reaches a
        corner's cap, ``r = c v^2`` and ``(L(r) + 2 pi r) / v = P / v + Q v``, least at
        ``sqrt(P / Q)``; the least of those and of the pieces' ends.
        """
        vmin, vmax = self.limit.speed_mps
        if not self.limit.speed_dependent or vmin == vmax:
            return vmax
        if "fastest_hold" not in self._memo:
            self._model_length_km(vmin)
            model = self._memo["model"]
            c = 1.0 / (G_MPS2 * math.tan(math.radians(self.limit.max_bank_deg)) * 1000.0)
            floor = self.limit.min_radius_km  # r = max(c v^2, floor)
            if floor <= c * vmin * vmin and c * vmax * vmax <= model.free_km:
                # one piece: P / v + Q v with P the polyline, Q = (2 pi - cuts) c
                q = (2.0 * math.pi - model.total_cut) * c
                best = math.sqrt(model.polyline_km / q) if q > 0.0 else vmax
                self._memo["fastest_hold"] = min(max(best, vmin), vmax)
                return self._memo["fastest_hold"]
            turns = np.sqrt(np.concatenate([[floor], model.cap_km]) / c)
            edges = np.unique(np.concatenate([[vmin, vmax],
                                              turns[(turns > vmin) & (turns < vmax)]]))
            lo, hi = edges[:-1], edges[1:]
            r = c * (0.5 * (lo + hi)) ** 2
            capped = model.cap_km[None, :] < r[:, None]
            p = model.polyline_km - np.where(capped, model.cap_km * model.cut, 0.0).sum(axis=1)
            q = (2.0 * math.pi - np.where(capped, 0.0, model.cut).sum(axis=1)) * c
            with np.errstate(divide="ignore", invalid="ignore"):
                inner = np.sqrt(p / q)
            # below the floor the radius is fixed and the time falls with the speed
            inner = inner[(r > floor) & (p > 0.0) & (q > 0.0) & (lo < inner) & (inner < hi)]
            v = np.concatenate([edges, inner])
            radius = np.maximum(c * v * v, floor)
            length = model.polyline_km - (np.minimum(radius[:, None], model.cap_km)
                                          @ model.cut)
            self._memo["fastest_hold"] = float(v[np.argmin((length + 2.0 * math.pi * radius)
                                                           / v)])
        return self._memo["fastest_hold"]

    def hold_from_s(self) -> float:
        """The earliest flight time with one holding loop (radius ``r(v)`` at its speed); every
        later time can be flown with whole loops."""
        if not self.limit.speed_dependent:
            return self._fixed().hold_from_s()
        if "hold_from" not in self._memo:
            self._memo["hold_from"] = self._hold_time(self._fastest_hold())
        return self._memo["hold_from"]

    def slower_than_s(self, speed_mps: float) -> tuple[float, float]:
        """The earliest flight times, without and with holding loops, from which the path
        is flown at ``speed_mps`` or slower (both flight time functions fall as the speed
        grows, up to the fastest holding speed for the second)."""
        if not self.limit.speed_dependent:
            return self._fixed().slower_than_s(speed_mps)
        direct = self.length_km(speed_mps) * 1000.0 / speed_mps
        if speed_mps >= self._fastest_hold():
            return direct, self.hold_from_s()
        return direct, self._hold_time(speed_mps)

    def fastest_flyable_mps(self, threats=()) -> float:
        """The top speed at which the path's turns can be flown: every corner at the radius
        of the speed, no arc into one of ``threats`` its corner keeps out of. Every slower
        speed can then fly them too (the corners' radii and the slivers their arcs cut off
        shrink with the radius); 0 where no speed of the range can.

        From the verdict at the top speed: a corner too short for ``r(v)`` keeps the
        radius its legs leave it, and one whose arc meets a threat the widest radius that
        misses it; the speed is the one whose ``r(v)`` is the least of those.
        """
        vmin, vmax = self.limit.speed_mps
        got = verdict(self.top_trajectory, vmax, self.limit, threats)
        if got.flyable:
            return float(vmax)
        widest = min(p.radius_km if p.reason == "radius"
                     else bank_radius_km(vmax, p.needed_bank_deg) for p in got.problems)
        if not self.limit.speed_dependent or widest < self.limit.min_radius_km:
            return 0.0
        # the speed whose radius is ``widest``: r(v) = v^2 / (g tan(bank)) above the floor
        v = math.sqrt(widest * 1000.0 * G_MPS2 * math.tan(math.radians(self.limit.max_bank_deg)))
        return float(v) if vmin <= v < vmax else (0.0 if v < vmin else float(vmax))

    def hold_at(self, speed_mps: float, flight_s: float) -> Timing | None:
        """Holding loops of at least ``r(speed_mps)`` that fill ``flight_s`` at
        ``speed_mps`` (``None`` when not even one loop fits)."""
        r = self.limit.radius_km(speed_mps)
        return _hold_at(speed_mps, flight_s, self._length_at(r), r)

    def hold_for(self, flight_s: float) -> Timing:
        """Speed, corner radius and holding loops that fill ``flight_s`` exactly (at least
        :meth:`hold_from_s`, or below it by no more than the decider's tolerance of
        ``1e-9`` relative, which the fastest holding speed absorbs): the slowest speed that
        leaves room for one loop of ``r(v)``, then as many whole loops as fit, widened to
        use up the time exactly."""
        if not self.limit.speed_dependent:
            return self._fixed().hold_for(flight_s)
        vmin = self.limit.speed_mps[0]

        def room(v, length_km=self.length_km):  # metres beyond the path and one loop
            return v * flight_s - self._hold_time(v, length_km) * v

        fastest = self._fastest_hold()
        if room(vmin) >= 0.0:
            v = vmin
        elif room(fastest) < 0.0:
            if flight_s < self.hold_from_s() * (1.0 - 1e-9):
                raise ValueError(f"{flight_s} s is earlier than the first holding time "
                                 f"{self.hold_from_s()} s")
            v = fastest
        else:
            v = _just_above(_root(room, vmin, fastest, self._model_length_km), room, fastest)
        r = self.limit.radius_km(v)
        extra = v * flight_s / 1000.0 - self._length_at(r)
        loops = max(1, int(math.floor(extra / (2.0 * math.pi * r) + 1e-12)))
        return Timing(float(v), r, loops, float(extra / (2.0 * math.pi * loops)))


def _hold_at(speed_mps: float, flight_s: float, length_km: float,
             radius_km: float) -> Timing | None:
    """Whole loops of at least ``radius_km``, widened to fill ``flight_s`` at ``speed_mps``
    after a path of ``length_km``."""
    extra = speed_mps * flight_s / 1000.0 - length_km
    loops = int(math.floor(extra / (2.0 * math.pi * radius_km) + 1e-12))
    if loops < 1:
        return None
    return Timing(float(speed_mps), radius_km, loops, float(extra / (2.0 * math.pi * loops)))


def _root(f, lo: float, hi: float, model) -> float:
    """The root of the increasing ``f(v, length_km)`` in ``[lo, hi]`` by Brent's method,
    with the closed-form lengths ``model`` where they bracket it (they differ from the
    trajectory's by rounding only), else with the trajectory's own."""
    args = (model,) if f(lo, model) < 0.0 <= f(hi, model) else ()
    return brentq(f, lo, hi, args=args, xtol=1e-10, rtol=1e-14)


def _just_above(root: float, f, top: float) -> float:
    """The first of ``root`` nudged up by its tolerance where the increasing ``f`` is at
    least 0 (``top`` at most)."""
    step = 1e-10 + 1e-14 * abs(root)
    v = root
    while v < top and f(v) < 0.0:
        step *= 2.0
        v = min(root + step, top)
    return v


# -- the flyable verdict ------------------------------------------------------------------------


@dataclass(frozen=True)
class Unflyable:
    """A turn the UAV cannot fly: where (the corner, or the start of a holding loop), why
    (``"radius"``: tighter than ``r(v)``; ``"threat"``: the arc crosses a threat its corner
    keeps out of), the radius and speed it is flown at, and the bank it needs (for a
    threat: the bank of the widest arc of that corner that stays out of it)."""

    corner_km: tuple[float, float]
    reason: str
    radius_km: float
    speed_mps: float
    needed_bank_deg: float
    threat: int | None = None


@dataclass(frozen=True)
class Verdict:
    """Whether a trajectory is flyable at its speed, and where it is not."""

    flyable: bool
    problems: tuple[Unflyable, ...] = ()


def _arc_geometry(piece):
    """``(a, v, b, centre)`` of a corner arc: its ends, its corner (where its tangents meet)
    and its centre."""
    _, x0, y0, cx, cy, r, sweep = piece
    a0 = math.atan2(y0 - cy, x0 - cx)
    a = np.array([x0, y0])
    b = np.array([cx + r * math.cos(a0 + sweep), cy + r * math.sin(a0 + sweep)])
    side = 1.0 if sweep > 0 else -1.0
    u = side * np.array([-(y0 - cy), x0 - cx]) / r  # flying direction at a
    v = a + u * r * math.tan(abs(sweep) / 2.0)
    return a, v, b, np.array([cx, cy])


def _clear_radius_km(a, v, b, radius, sweep, threat) -> float:
    """The widest arc of the corner ``a -> v -> b`` that stays out of ``threat`` (by
    bisection: the sliver an arc cuts off its corner grows with the radius)."""
    u_in = (v - a) / np.hypot(*(v - a))
    u_out = (b - v) / np.hypot(*(b - v))
    half = math.tan(abs(sweep) / 2.0)
    side = 1.0 if sweep > 0 else -1.0

    def cuts(r):
        t = r * half
        p, q = v - u_in * t, v + u_out * t
        c = p + side * r * np.array([-u_in[1], u_in[0]])
        return _cuts_threat(threat.x_km, threat.y_km, threat.radius_km, p[0], p[1], v[0], v[1],
                            q[0], q[1], c[0], c[1], r, sweep)

    lo, hi = 0.0, radius
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if cuts(mid) else (mid, hi)
    return lo


@njit(cache=True)
def _turn_screen(arcs, need, threats, rtol):
    """Which arcs (rows of a trajectory's pieces) are tighter than ``need`` (their least
    radius, to ``rtol``), and which threats (rows ``x, y, radius``) each corner arc may
    meet: those within its tangent length of its corner, where the arc lies (in the
    triangle of the corner and its tangent points). Holding loops meet none."""
    n, m = arcs.shape[0], threats.shape[0]
    tight = np.zeros(n, dtype=np.bool_)
    near = np.zeros((n, m), dtype=np.bool_)
    for k in range(n):
        _, x0, y0, cx, cy, r, sweep = arcs[k]
        tight[k] = r < need[k] * (1.0 - rtol)
        if abs(sweep) >= _FULL_TURN:
            continue
        half = math.tan(abs(sweep) / 2.0)
        side = 1.0 if sweep > 0 else -1.0
        vx = x0 - (y0 - cy) * side * half
        vy = y0 + (x0 - cx) * side * half
        tangent = r * math.tan(min(abs(sweep), math.pi - 1e-6) / 2.0)
        for i in range(m):
            d = math.hypot(threats[i, 0] - vx, threats[i, 1] - vy)
            near[k, i] = d < threats[i, 2] + tangent * (1.0 + 1e-9) + 1e-12
    return tight, near


def verdict(traj: Trajectory, speed_mps, limit: TurnLimit, threats=()) -> Verdict:
    """Whether ``traj`` flown at ``speed_mps`` (one speed or one per piece) is flyable.

    Flyable: every arc, holding loops included, has radius at least ``r(v)`` at its speed
    (to ``RADIUS_RTOL``), and no corner arc crosses one of ``threats`` (``ThreatDisc``)
    that the corner it rounds (the two tangent stretches) keeps out of.
    """
    v = _piece_speeds(traj, speed_mps)
    threats = list(threats)
    arcs = np.flatnonzero(traj.pieces[:, 0] == _ARC)
    p = traj.pieces[arcs]
    r, sweep = p[:, 5], p[:, 6]
    least = {s: limit.radius_km(s) for s in set(v[arcs].tolist())}
    need = np.array([least[s] for s in v[arcs].tolist()], dtype=float)
    rows = np.array([(t.x_km, t.y_km, t.radius_km) for t in threats], dtype=float)
    tight, near = _turn_screen(p, need, rows.reshape(-1, 3), RADIUS_RTOL)
    loop = np.abs(sweep) >= _FULL_TURN
    problems = []
    for m in np.flatnonzero(tight | near.any(axis=1)):
        piece, speed = p[m], float(v[arcs[m]])
        if loop[m]:
            where = (float(piece[1]), float(piece[2]))
        else:
            a, corner_m, b, c = _arc_geometry(piece)
            where = (float(corner_m[0]), float(corner_m[1]))
        if tight[m]:
            problems.append(Unflyable(where, "radius", float(r[m]), speed,
                                      bank_deg(speed, float(r[m]))))
        for i in np.flatnonzero(near[m]):
            t = threats[i]
            rr, sw = float(r[m]), float(sweep[m])
            if _arc_gap_km(t.x_km, t.y_km, a[0], a[1], c[0], c[1], rr, sw) >= t.radius_km:
                continue
            if (_point_segment_km(t.x_km, t.y_km, a[0], a[1], corner_m[0], corner_m[1])
                    < t.radius_km or _point_segment_km(t.x_km, t.y_km, corner_m[0],
                                                       corner_m[1], b[0], b[1]) < t.radius_km):
                continue
            clear = _clear_radius_km(a, corner_m, b, rr, sw, t)
            problems.append(Unflyable(where, "threat", rr, speed,
                                      bank_deg(speed, clear) if clear > 0 else 90.0, int(i)))
    return Verdict(not problems, tuple(problems))


def flown_legs(legs, end_s: float) -> tuple[Trajectory, np.ndarray]:
    """What a mission's legs flew, as one trajectory and the speed of each of its pieces.

    ``legs`` (each with ``t0_s``, ``trajectory`` and ``speed_mps``, in time order) are
    flown one after the other: each up to the start of the next (a replan switches where
    a line begins, so whole pieces are flown), the last up to ``end_s``. For
    :func:`envelope` and :func:`verdict` of a flight made of several plans.
    """
    parts, speeds = [], []
    for k, leg in enumerate(legs):
        stop_s = legs[k + 1].t0_s if k + 1 < len(legs) else end_s
        s_stop = (stop_s - leg.t0_s) * leg.speed_mps / 1000.0
        n = max(int(np.count_nonzero(leg.trajectory.cum_km[:-1] < s_stop - 1e-12)), 1)
        parts.append(leg.trajectory.pieces[:n])
        speeds.append(np.full(n, float(leg.speed_mps)))
    return _from_pieces(np.concatenate(parts)), np.concatenate(speeds)
