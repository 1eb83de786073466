"""Exports of results and missions: GeoJSON, CSV, KML and MAVLink mission files.

Which route
-----------
``plan`` chooses what each UAV's export holds:

- ``flown`` (the default): the whole mission, from the launch point to the target: the
  pre-plan up to the point where the UAV left it, each replan up to where it was left in
  turn, the holding loops where they were flown, and every speed change.
- ``final``: the last plan the UAV flew, from where it starts: after a replan, the point
  where the UAV left its previous plan, in mid-air. It is for upload in flight after a
  replan, and says so: a ``plan`` property in GeoJSON and KML, a ``uavplan`` key in a
  .plan file, and the file names ``UAV-1.final.waypoints`` / ``UAV-1.final.plan`` (the
  WPL format has no room for a comment).
- ``pre``: the pre-plan alone, as planned before take-off (``UAV-1.pre.waypoints``).

A result (one plan) gives that plan for all three. :func:`route` builds a UAV's route as
a list of :class:`Leg` (one per plan flown; one per stretch at one speed); every format
is written from it.

Positions and heights
---------------------
Kilometres become latitude and longitude through the scenario's ``origin`` (see
:mod:`uavplan.geodesy`). Heights are metres above *home*, the UAV's launch point, where
its autopilot sets home: MAVLink items are in ``MAV_FRAME_GLOBAL_RELATIVE_ALT`` (3), the
.plan's in QGroundControl's relative altitude mode, and the GeoJSON's third coordinate is
the same height above home. uavplan has no geoid model and, without a DEM, no ground
height, so it gives no altitude above mean sea level or the ellipsoid; a .plan's
``plannedHomePosition`` (which QGroundControl reads as AMSL, and replaces by the
vehicle's home once connected) holds the DEM's ground height at home, or 0 without one.

The flight height is :attr:`Heights.height_m` above home (100 m by default) everywhere.
With a DEM (:class:`uavplan.terrain.Terrain`) each waypoint is raised where needed, so
that the straight climb or descent to the next one keeps ``clearance_m`` above the
highest ground within the UAV's ``min_turn_radius_km`` of the leg (the corner arcs stay
inside that corridor), and a holding loop keeps it above the ground under its circle.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .geodesy import to_geodetic
from .outputs import is_mission, plans_of, scenario_of, threats_at
from .scenario import Origin, ScenarioError
from .smoothing import merge_collinear
from .terrain import Terrain

__all__ = [
    "FORMATS",
    "PLANS",
    "Heights",
    "Hold",
    "Leg",
    "route",
    "routes",
    "geojson",
    "csv_text",
    "kml_text",
    "wpl_text",
    "qgc_plan",
    "export_files",
    "MAV_CMD_NAV_WAYPOINT",
    "MAV_CMD_NAV_LOITER_TURNS",
    "MAV_CMD_DO_CHANGE_SPEED",
    "MAV_FRAME_GLOBAL_RELATIVE_ALT",
]

#: Export formats: a file for ``geojson``, ``csv`` and ``kml``, a folder of one file per
#: UAV for ``wpl`` and ``qgc-plan``.
FORMATS = ("geojson", "csv", "kml", "wpl", "qgc-plan")
FOLDER_FORMATS = ("wpl", "qgc-plan")
SUFFIX = {"wpl": ".waypoints", "qgc-plan": ".plan"}
#: What ``plan`` may be, and what each says in the files that have room for it.
PLANS = {
    "flown": "the whole route flown, from the launch point to the target: every plan up to "
             "where the UAV left it, the holding loops and every speed change",
    "final": "the last plan from where it starts (where the UAV left its previous plan, "
             "mid-flight after a replan): for upload in flight after a replan",
    "pre": "the pre-plan alone, as planned before take-off",
}

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_LOITER_TURNS = 18
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3  # altitude above home
_MAV_FRAME_MISSION = 2  # items without a position
_SPEED_TYPE_GROUND = 1
_MAV_TYPE_FIXED_WING = 1
_MAV_AUTOPILOT_GENERIC = 0
_QGC_ALTITUDE_RELATIVE = 1
_CIRCLE_VERTICES = 72
_ON_PATH_KM = 1e-6  # a point this close to a polyline is on it
_SAME_KM = 1e-9  # points this close are one waypoint
#: Speeds of consecutive legs closer than this (relative) are one speed: no speed change
#: (a plan whose constant speed is 299.99999999999994 m/s after a stretch at 300).
_SAME_MPS_RTOL = 1e-9


# -- the route -----------------------------------------------------------------------


@dataclass(frozen=True)
class Hold:
    """Holding loops: ``loops`` full circles of ``radius_km`` around ``centre_km``, begun
    and ended at the leg's first corner, tangent to its first line."""

    loops: int
    radius_km: float
    clockwise: bool
    centre_km: tuple[float, float]


@dataclass(frozen=True, eq=False)
class Leg:
    """A stretch of one UAV's route, from one plan, flown at one speed.

    ``plan`` is the plan's index in the file (0: the pre-plan, ``k``: the ``k``-th
    replan); ``corners_km`` the waypoints flown, from where the leg begins to where it
    ends (the path's corners: straight runs merged); ``hold`` the holding loops flown
    first, at ``corners_km[0]``; ``track`` rows ``t_s, x_km, y_km`` of the smoothed
    trajectory flown, holding loops included, from ``t0_s`` to ``t1_s`` (mission time).
    ``speed_mps`` is ``None`` for a plan without an assigned speed (its times are NaN).
    """

    plan: int
    speed_mps: float | None
    t0_s: float
    t1_s: float
    corners_km: np.ndarray
    hold: Hold | None
    track: np.ndarray
    status: str = "ok"


def _hold(u: dict, corners: np.ndarray) -> Hold | None:
    h = u.get("hold")
    if not h or not h.get("loops") or len(corners) == 0:
        return None
    # the smoother's loops: tangent to the first line, on its left when counter-clockwise
    side = -1.0 if h.get("clockwise") else 1.0
    d = corners[1] - corners[0] if len(corners) > 1 else np.array([0.0, 1.0])
    left = np.array([-d[1], d[0]]) / max(float(np.hypot(*d)), 1e-12)
    c = corners[0] + side * left * h["radius_km"]
    return Hold(int(h["loops"]), float(h["radius_km"]), bool(h.get("clockwise")),
                (float(c[0]), float(c[1])))


def _hold_km(hold: Hold | None) -> float:
    return 2.0 * math.pi * hold.radius_km * hold.loops if hold else 0.0


def _cut_polyline(corners: np.ndarray, p: np.ndarray, s_km: float) -> np.ndarray:
    """``corners`` up to point ``p`` (projected onto them): where a UAV left its plan.

    Where the polyline passes ``p`` more than once, the passage nearest ``s_km`` along it
    (the distance flown by then) is taken.
    """
    if len(corners) < 2:
        return corners[:1]
    seg = np.diff(corners, axis=0)
    seg_len = np.hypot(*seg.T)
    u = np.clip(np.sum((p - corners[:-1]) * seg, axis=1) / np.maximum(seg_len**2, 1e-300),
                0.0, 1.0)
    foot = corners[:-1] + u[:, None] * seg
    dist = np.hypot(*(foot - p).T)
    along = np.concatenate([[0.0], np.cumsum(seg_len)])[:-1] + u * seg_len
    near = dist <= dist.min() + _ON_PATH_KM
    j = int(np.argmin(np.where(near, np.abs(along - s_km), np.inf)))
    q = p if dist[j] <= _ON_PATH_KM else foot[j]
    if u[j] * seg_len[j] <= _SAME_KM:
        return corners[: j + 1]
    if (1.0 - u[j]) * seg_len[j] <= _SAME_KM:
        return corners[: j + 2]
    return np.vstack([corners[: j + 1], q])


def _rows(u: dict, speed: float | None) -> np.ndarray:
    """Rows ``t_s, x_km, y_km`` of a plan entry's smoothed trajectory in time:
    ``smoothed_km`` is sampled evenly in arc length (holding loops first), flown at its
    speed, or at the speeds of its ``speed_profile`` (NaN times without a speed)."""
    pts = np.asarray(u["smoothed_km"] or u["waypoints_km"] or [], dtype=float).reshape(-1, 2)
    # chords would miss a little on the arcs
    length_km = u.get("flown_length_km") or float(np.hypot(*np.diff(pts, axis=0).T).sum())
    t0 = float(u.get("departure_s") or 0.0)
    s_per_km = 1000.0 / speed if speed else math.nan
    t1 = t0 + length_km * s_per_km
    if speed and not math.isfinite(t1):
        raise ScenarioError(f"uav {u['id']!r}: speed_mps {speed:g} over {length_km:.6g} km "
                            "is a flight longer than any clock")
    s = np.linspace(0.0, length_km, len(pts))
    profile = u.get("speed_profile")
    if profile and speed:
        knots_s = [float(k["from_km"]) for k in profile] + [length_km]
        knots_t = [float(k["t_s"]) for k in profile] + [float(u.get("arrival_s") or t1)]
        return np.column_stack([np.interp(s, knots_s, knots_t), pts])
    return np.column_stack([t0 + s * s_per_km, pts])


def _stretches(u: dict, speed: float | None, corners: np.ndarray, rows: np.ndarray) -> list:
    """``(t_from, t_to, speed, corners)`` of each stretch flown at one speed: the whole plan,
    or, with a ``speed_profile``, one per speed, the corners split at the points where the
    speed changes (they lie on straight stretches of the corners' polyline)."""
    profile = u.get("speed_profile")
    t_end = float(rows[-1, 0])
    if not profile or not speed:
        return [(float(rows[0, 0]), t_end, speed, corners)]
    out, rest, done_km = [], corners, 0.0
    for j, knot in enumerate(profile):
        t_to = float(profile[j + 1]["t_s"]) if j + 1 < len(profile) else t_end
        if j + 1 < len(profile):
            p = np.asarray(profile[j + 1]["at_km"], dtype=float)
            here = _cut_polyline(rest, p, float(profile[j + 1]["from_km"]) - done_km)
            out.append((float(knot["t_s"]), t_to, float(knot["speed_mps"]), here))
            n = len(here)
            if n and np.hypot(*(here[-1] - rest[n - 1])) <= _SAME_KM:  # cut at a corner
                rest = rest[n - 1:]
            elif n:  # cut inside the segment that ends at rest[n - 1]: its end follows
                rest = np.vstack([here[-1:], rest[n - 1:]])
            if np.hypot(*(rest[0] - p)) > _SAME_KM:
                rest = np.vstack([p, rest[1:]])
            done_km = float(profile[j + 1]["from_km"])
        else:
            out.append((float(knot["t_s"]), t_to, float(knot["speed_mps"]), rest))
    return out


def _plan_legs(k: int, u: dict, until: tuple[float, np.ndarray] | None = None) -> list[Leg]:
    """The legs of plan ``k``'s entry ``u``, one per speed it flies (its ``speed_profile``),
    to its target or ``until = (t_s, xy_km)``, when and where the UAV left it."""
    speed = u.get("speed_mps") or None
    path = u.get("corners_km") or u["waypoints_km"]
    corners = merge_collinear(path) if path else np.zeros((0, 2))
    rows = _rows(u, speed)
    hold = _hold(u, corners)
    legs = []
    for j, (t0, t1, v, pts) in enumerate(_stretches(u, speed, corners, rows)):
        if until is not None and speed and t0 >= float(until[0]) - 1e-9 and legs:
            break  # left the plan before this stretch
        leg_hold = hold if j == 0 else None
        track = rows if not speed else rows[(rows[:, 0] >= t0 - 1e-9)
                                            & (rows[:, 0] <= t1 + 1e-9)]
        if until is not None and speed and float(until[0]) < t1 - 1e-9:
            t1, p = float(until[0]), np.asarray(until[1], dtype=float)
            s_per_km = 1000.0 / v
            hold_s = _hold_km(leg_hold) * s_per_km
            if leg_hold and t1 < t0 + hold_s - 1e-9:  # stopped during the holding loops
                loops = int((t1 - t0) / (hold_s / leg_hold.loops))
                leg_hold = replace(leg_hold, loops=loops) if loops else None
                pts = pts[:1]
            else:
                pts = _cut_polyline(pts, p, (t1 - t0) / s_per_km - _hold_km(leg_hold))
            keep = track[:, 0] < t1 - 1e-9
            track = np.vstack([track[keep], [t1, *p]])
            legs.append(Leg(k, v, t0, t1, pts, leg_hold, track, u.get("status", "ok")))
            break
        legs.append(Leg(k, v, t0, t1, pts, leg_hold, track, u.get("status", "ok")))
    return legs


def _entries(data: dict, uav_id: str) -> list[tuple[int, dict, dict]]:
    """``(index, plan, entry)`` of every plan the UAV is part of, in order."""
    return [(k, p, u) for k, p in enumerate(plans_of(data)) for u in p["uavs"]
            if u["id"] == uav_id]


def route(data: dict, uav_id: str, plan: str = "flown") -> list[Leg]:
    """One UAV's route: ``plan`` ``flown``, ``final`` or ``pre`` (see the module doc).

    A mission's UAV flies a replan from its ``departure_s``, at its first waypoint, which
    lies on the plan it leaves; a replan made while the UAV was still on its way to an
    earlier replan's first point replaces that replan (as the mission does). A UAV whose
    replanning failed (no speed in that plan) keeps its plan; one aborted in flight
    stops at its last tracked point.

    Raises
    ------
    ValueError
        For an unknown ``plan``.
    ScenarioError
        When the UAV is in no plan.
    """
    if plan not in PLANS:
        raise ValueError(f"unknown plan {plan!r}; choose one of {', '.join(PLANS)}")
    entries = _entries(data, uav_id)
    if not entries:
        raise ScenarioError(f"uav {uav_id!r} is in no plan")
    if plan == "pre" or not is_mission(data):
        return _plan_legs(entries[0][0], entries[0][2])
    taken: list[tuple[int, dict]] = []
    for k, p, u in entries:
        if u.get("speed_mps") and u["waypoints_km"]:
            t_s = p.get("t_s", 0.0)
            taken = [(j, v) for j, v in taken if v.get("departure_s", 0.0) <= t_s + 1e-12]
            taken.append((k, u))
    if not taken:  # it never flew: the plan as it stands
        return _plan_legs(entries[-1][0], entries[-1][2])
    flight = next((v for v in data["uavs"] if v["id"] == uav_id), None)
    end = None
    if (flight is not None and flight.get("arrival_s") is None
            and flight.get("status", "arrived") != "arrived"):
        last = flight["track"][-1]
        end = (float(last[0]), np.asarray(last[1:3], dtype=float))
        taken = [x for x in taken if x[1].get("departure_s", 0.0) <= end[0]] or taken[:1]
    if plan == "final":
        return _plan_legs(*taken[-1], end)
    legs: list[Leg] = []
    for (k, u), after in zip(taken, [*taken[1:], None], strict=True):
        until = end if after is None else (after[1].get("departure_s", 0.0),
                                           after[1]["waypoints_km"][0])
        legs += _plan_legs(k, u, until)
    return legs


def routes(data: dict, plan: str = "flown") -> dict[str, list[Leg]]:
    """:func:`route` of every UAV, in the scenario's order."""
    return {u.id: route(data, u.id, plan) for u in scenario_of(data).uavs
            if _entries(data, u.id)}


def _need_speed(uid: str, legs: list[Leg]) -> None:
    bad = next((leg for leg in legs if not leg.speed_mps or not len(leg.corners_km)), None)
    if bad is not None:
        raise ScenarioError(f"uav {uid!r} has no assigned speed or path (status "
                            f"{bad.status!r}); nothing to export")


def _track(legs: list[Leg]) -> tuple[np.ndarray, np.ndarray]:
    """Rows ``t_s, x_km, y_km`` of the whole route's smoothed trajectory (a leg's first
    row, where the previous one ended, once), and the index of each row's leg."""
    rows, which = [legs[0].track], [np.zeros(len(legs[0].track), dtype=int)]
    for k, (a, b) in enumerate(zip(legs[:-1], legs[1:], strict=True), start=1):
        same = len(a.track) and len(b.track) and np.array_equal(a.track[-1], b.track[0])
        rows.append(b.track[1:] if same else b.track)
        which.append(np.full(len(rows[-1]), k))
    return np.vstack(rows), np.concatenate(which)


def _at(legs: list[Leg], t_s: float) -> np.ndarray:
    """Where the route is at mission time ``t_s`` (at its ends before and after)."""
    tr, _ = _track(legs)
    return np.array([np.interp(t_s, tr[:, 0], tr[:, 1]), np.interp(t_s, tr[:, 0], tr[:, 2])])


def _eta_s(data: dict, legs: list[Leg]) -> float | None:
    """The team ETA of the route's last plan."""
    return plans_of(data)[legs[-1].plan]["eta_s"]


# -- heights ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Heights:
    """How high exported missions fly, in metres above home (the UAV's launch point).

    ``height_m`` everywhere; with ``terrain``, waypoints are raised so that each leg keeps
    ``clearance_m`` (default ``height_m``) above the ground (see the module doc).
    """

    height_m: float = 100.0
    terrain: Terrain | None = None
    clearance_m: float | None = None

    @property
    def clearance(self) -> float:
        return self.height_m if self.clearance_m is None else self.clearance_m

    def describe(self) -> dict:
        """What the exported heights are, for the files that have room for it."""
        dem = self.terrain is not None
        return {"reference": "home (the UAV's launch point)", "unit": "m",
                "height_m": self.height_m, "dem": str(self.terrain.path) if dem else None,
                "clearance_m": self.clearance if dem else None}


#: lateral samples of a terrain corridor at most
_MAX_ACROSS = 41


def _across(half_km: float, step_km: float) -> np.ndarray:
    """Lateral offsets of a corridor's samples, about every ``step_km``."""
    n = min(int(math.ceil(2 * half_km / step_km)) + 1, _MAX_ACROSS)
    return np.linspace(-half_km, half_km, n)


def _corridor(a, b, half_km: float, step_km: float) -> np.ndarray:
    """Points every ``step_km`` over the band within ``half_km`` of segment ``a``-``b``."""
    d = np.asarray(b, dtype=float) - a
    length = float(np.hypot(*d))
    normal = np.array([-d[1], d[0]]) / length if length > 0 else np.zeros(2)
    along = np.linspace(0.0, 1.0, int(math.ceil(length / step_km)) + 1)
    across = _across(half_km, step_km)
    return (a + along[:, None, None] * d + across[None, :, None] * normal).reshape(-1, 2)


def _ring(hold: Hold, half_km: float, step_km: float) -> np.ndarray:
    """Points every ``step_km`` over the band within ``half_km`` of a holding circle."""
    ang = np.linspace(0.0, 2 * np.pi, int(math.ceil(2 * np.pi * hold.radius_km / step_km)) + 1)
    r = np.maximum(hold.radius_km + _across(half_km, step_km), 0.0)
    unit = np.column_stack([np.cos(ang), np.sin(ang)])
    return (np.asarray(hold.centre_km) + r[None, :, None] * unit[:, None, :]).reshape(-1, 2)


def _stop_heights(stops_km: np.ndarray, holds: list[Hold | None], home_km, heights: Heights,
                  origin: Origin, half_km: float) -> tuple[np.ndarray, float | None]:
    """Height above home of each stop (waypoint or holding circle) of a route, and the
    ground height at home (``None`` without terrain)."""
    h = np.full(len(stops_km), float(heights.height_m))
    if heights.terrain is None:
        return h, None
    step_km = min(max(heights.terrain.cell_m / 2000.0, 0.005), 0.25)
    groups = [np.asarray(home_km, dtype=float).reshape(1, 2)]
    groups += [_corridor(stops_km[i], stops_km[i + 1], half_km, step_km)
               for i in range(len(stops_km) - 1)]
    groups += [_ring(x, half_km, step_km) for x in holds if x is not None]
    lat, lon = to_geodetic(np.vstack(groups), origin)
    ground = heights.terrain.ground_m(lat, lon)
    tops = [float(g.max()) for g in np.split(ground, np.cumsum([len(g) for g in groups])[:-1])]
    home_m = tops[0]
    need = np.array(tops[1:]) - home_m + heights.clearance
    segments = need[: len(stops_km) - 1]
    rings = iter(need[len(stops_km) - 1:])
    for i, x in enumerate(holds):
        around = [segments[j] for j in (i - 1, i) if 0 <= j < len(segments)]
        if x is not None:
            around.append(next(rings))
        h[i] = max([h[i], *around])
    return h, home_m


# -- MAVLink missions ------------------------------------------------------------------


def _items(uid: str, legs: list[Leg], data: dict, heights: Heights) -> dict:
    """One UAV's mission: items (without home) with lat/lon/height, home, stops.

    Each leg begins at a waypoint (the launch point, or where the UAV left its previous
    plan); a speed change follows the waypoint where it takes effect; holding loops are
    one ``MAV_CMD_NAV_LOITER_TURNS`` around their centre; then the leg's corners.
    """
    _need_speed(uid, legs)
    sc = scenario_of(data)
    spec = next(x for x in sc.uavs if x.id == uid)
    raw: list[dict] = []  # positional items carry "at_km" (where the route passes) and "hold"
    speed, last = None, None
    for leg in legs:
        if last is None or np.hypot(*(leg.corners_km[0] - last)) > _SAME_KM:
            raw.append({"command": MAV_CMD_NAV_WAYPOINT, "at_km": leg.corners_km[0],
                        "hold": None, "leg": leg})
        if speed is None or abs(leg.speed_mps - speed) > _SAME_MPS_RTOL * speed:
            speed = leg.speed_mps
            raw.append({"command": MAV_CMD_DO_CHANGE_SPEED, "frame": _MAV_FRAME_MISSION,
                        "params": [_SPEED_TYPE_GROUND, speed, -1.0, 0.0, 0.0, 0.0, 0.0]})
        if leg.hold:
            raw.append({"command": MAV_CMD_NAV_LOITER_TURNS, "at_km": leg.corners_km[0],
                        "hold": leg.hold, "leg": leg})
        raw += [{"command": MAV_CMD_NAV_WAYPOINT, "at_km": c, "hold": None, "leg": leg}
                for c in leg.corners_km[1:]]
        last = leg.corners_km[-1]
    stops = [it for it in raw if "at_km" in it]
    stops_km = np.array([it["at_km"] for it in stops])
    h, home_ground_m = _stop_heights(stops_km, [it["hold"] for it in stops], spec.start_km,
                                     heights, sc.origin, spec.min_turn_radius_km)
    where = np.array([it["hold"].centre_km if it["hold"] else it["at_km"] for it in stops])
    lat, lon = to_geodetic(where, sc.origin)
    for it, a, b, z in zip(stops, lat, lon, h, strict=True):
        it["frame"] = MAV_FRAME_GLOBAL_RELATIVE_ALT
        hold = it["hold"]
        if hold:
            # MAVLink: a negative loiter radius turns counter-clockwise
            it["params"] = [float(hold.loops), 0.0,
                            (1.0 if hold.clockwise else -1.0) * hold.radius_km * 1000.0, 1.0,
                            float(a), float(b), float(z)]
        else:
            it["params"] = [0.0, 0.0, 0.0, 0.0, float(a), float(b), float(z)]
    home = to_geodetic(np.asarray(spec.start_km, dtype=float), sc.origin)
    return {"items": raw, "home": (float(home[0]), float(home[1])), "stops": stops,
            "stop_heights_m": h, "home_ground_m": home_ground_m}


def _num(v: float) -> str:
    return f"{v:.8f}" if math.isfinite(v) else "nan"


def wpl_text(data: dict, uid: str, plan: str = "flown", heights: Heights | None = None) -> str:
    """One UAV's ``QGC WPL 110`` mission of its :func:`route`.

    Item 0 is home, at the UAV's launch point (height 0 above home). Then, for each leg:
    a ``MAV_CMD_NAV_WAYPOINT`` where it begins (the launch point first), a
    ``MAV_CMD_DO_CHANGE_SPEED`` (param1 = 1: ground speed, param2 = m/s) where the speed
    changes, a ``MAV_CMD_NAV_LOITER_TURNS`` for its holding loops (param1 turns, param3
    radius in m, negative counter-clockwise, at the circle's centre) and a waypoint at each
    of its corners. Positions are in ``MAV_FRAME_GLOBAL_RELATIVE_ALT`` (metres above home).
    """
    m = _items(uid, route(data, uid, plan), data, heights or Heights())
    home = {"command": MAV_CMD_NAV_WAYPOINT, "frame": MAV_FRAME_GLOBAL_RELATIVE_ALT,
            "params": [0.0, 0.0, 0.0, 0.0, *m["home"], 0.0]}
    lines = ["QGC WPL 110"]
    for seq, it in enumerate([home, *m["items"]]):
        fields = [str(seq), "1" if seq == 0 else "0", str(it["frame"]), str(it["command"]),
                  *(_num(p) for p in it["params"]), "1"]
        lines.append("\t".join(fields))
    return "\n".join(lines) + "\n"


def _known_threats(data: dict, legs: list[Leg]) -> list[dict]:
    """The threats the route's last plan was made with, as they were then."""
    t_s = plans_of(data)[legs[-1].plan].get("t_s", 0.0) if is_mission(data) else 0.0
    return [t for t in threats_at(data, t_s) if not t["popup"] or (
        is_mission(data) and t["detected_s"] is not None and t["detected_s"] <= t_s + 1e-9)]


def _fence(data: dict, legs: list[Leg]) -> tuple[dict, dict]:
    """QGroundControl's ``geoFence`` (the region included, known threats excluded), and
    which of those fences the route's trajectory breaks (threats are costs to the planner,
    not walls)."""
    sc = scenario_of(data)
    w, h = sc.region.width_km, sc.region.height_km
    corners = np.array([[0.0, 0.0], [0.0, h], [w, h], [w, 0.0]])  # clockwise, as QGC wants
    lat, lon = to_geodetic(corners, sc.origin)
    threats = _known_threats(data, legs)
    centres = to_geodetic(np.array([t["center_km"] for t in threats]).reshape(-1, 2), sc.origin)
    xy = _track(legs)[0][:, 1:]
    fence = {
        "circles": [{"circle": {"center": [float(a), float(b)],
                                "radius": t["radius_km"] * 1000.0},
                     "inclusion": False, "version": 1}
                    for t, a, b in zip(threats, *centres, strict=True)],
        "polygons": [{"inclusion": True, "polygon": [[float(a), float(b)]
                                                     for a, b in zip(lat, lon, strict=True)],
                      "version": 1}],
        "version": 2,
    }
    broken = {
        "threats_entered": [t["index"] for t in threats if np.any(
            np.hypot(*(xy - t["center_km"]).T) < t["radius_km"])],
        "leaves_region": bool(np.any((xy < 0) | (xy > [w, h]))),
    }
    return fence, broken


def qgc_plan(data: dict, uid: str, plan: str = "flown", heights: Heights | None = None) -> dict:
    """One UAV's QGroundControl ``.plan`` (JSON): the items of :func:`wpl_text` (home is
    ``plannedHomePosition``), the geofence, and a ``uavplan`` key saying which route it is
    and which fences the route breaks."""
    heights = heights or Heights()
    legs = route(data, uid, plan)
    m = _items(uid, legs, data, heights)
    out = []
    for k, it in enumerate(m["items"], start=1):
        p = list(it["params"])
        item = {"type": "SimpleItem", "autoContinue": True, "command": it["command"],
                "doJumpId": k, "frame": it["frame"], "params": p}
        if it["frame"] == MAV_FRAME_GLOBAL_RELATIVE_ALT:
            item.update({"AMSLAltAboveTerrain": None, "Altitude": p[6],
                         "AltitudeMode": _QGC_ALTITUDE_RELATIVE})
            if it["command"] == MAV_CMD_NAV_WAYPOINT:
                p[3] = None  # yaw: unchanged
        out.append(item)
    fence, broken = _fence(data, legs)
    home_m = m["home_ground_m"]
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "uavplan",
        "mission": {
            "version": 2,
            "firmwareType": _MAV_AUTOPILOT_GENERIC,
            "vehicleType": _MAV_TYPE_FIXED_WING,
            "cruiseSpeed": float(legs[0].speed_mps),
            "hoverSpeed": float(legs[0].speed_mps),
            "globalPlanAltitudeMode": _QGC_ALTITUDE_RELATIVE,
            "plannedHomePosition": [*m["home"], home_m or 0.0],
            "items": out,
        },
        "geoFence": fence,
        "rallyPoints": {"points": [], "version": 2},
        "uavplan": {
            "uav": uid, "plan": plan, "route": PLANS[plan], "heights": heights.describe(),
            "planned_home_altitude": "the DEM's ground height at home" if home_m is not None
            else "unknown (0): uavplan has no ground height without a DEM",
            "fence_breaks": broken,
        },
    }


# -- GeoJSON ---------------------------------------------------------------------------


def _lonlat(xy_km, origin: Origin, h_m=None) -> list[list[float]]:
    lat, lon = to_geodetic(np.asarray(xy_km, dtype=float).reshape(-1, 2), origin)
    if h_m is None:
        return [[round(float(a), 9), round(float(b), 9)]
                for a, b in zip(lon, lat, strict=True)]
    return [[round(float(a), 9), round(float(b), 9), round(float(z), 3)]
            for a, b, z in zip(lon, lat, np.broadcast_to(h_m, lat.shape), strict=True)]


def _along_heights(legs: list[Leg], m: dict) -> np.ndarray:
    """Heights above home of the trajectory's points: each point takes the height of the
    mission's straight climb or descent at its nearest point on its leg's waypoint lines,
    or its holding circle's while it loops."""
    stops, h = m["stops"], m["stop_heights_m"]
    wps = [i for i, s in enumerate(stops) if s["hold"] is None]
    pairs = list(zip(wps[:-1], wps[1:], strict=True))
    track, which = _track(legs)
    z = np.empty(len(track))
    for k, leg in enumerate(legs):
        rows = which == k
        xy = track[rows, 1:]
        mine = [(i, j) for i, j in pairs if stops[j]["leg"] is leg] or pairs
        if mine:
            a = np.array([stops[i]["at_km"] for i, _ in mine])
            seg = np.array([stops[j]["at_km"] for _, j in mine]) - a
            u = np.clip(np.einsum("pkd,kd->pk", xy[:, None, :] - a, seg)
                        / np.maximum(np.sum(seg**2, axis=1), 1e-300), 0.0, 1.0)
            gap = np.linalg.norm(a + u[..., None] * seg - xy[:, None, :], axis=2)
            near = np.argmin(gap, axis=1)
            ha, hb = h[[i for i, _ in mine]][near], h[[j for _, j in mine]][near]
            z[rows] = ha + u[np.arange(len(xy)), near] * (hb - ha)
        else:
            z[rows] = h[wps[0]]
        if leg.hold:
            loiter = next(i for i, s in enumerate(stops) if s["leg"] is leg and s["hold"])
            looping = track[rows, 0] < leg.t0_s + _hold_km(leg.hold) * 1000.0 / leg.speed_mps
            z[rows] = np.where(looping, h[loiter], z[rows])
    return z


def geojson(data: dict, plan: str = "flown", heights: Heights | None = None) -> dict:
    """A FeatureCollection of each UAV's route and the threats.

    Per UAV: a ``trajectory`` LineString (the smoothed path flown, holding loops
    included; properties ``id``, ``plan``, ``speed_mps`` (its last speed), ``eta_s`` (the
    ETA of its last plan), ``departure_s``, ``arrival_s``, ``status`` and ``legs``, one per
    stretch at one speed: ``plan`` index, ``t0_s``, ``t1_s``, ``speed_mps``, ``hold``); a
    ``waypoints`` LineString (the mission's waypoints, as in the MAVLink exports); and a
    ``loiter`` Point at the centre of each holding circle (``turns``, ``radius_m``,
    ``clockwise``). Route coordinates are ``[lon, lat, height above home in m]``; a UAV
    without an assigned speed has its planned path, without heights. Per threat the
    mission met (every threat of a result): a Polygon with ``index``, ``radius_km``,
    ``grade``, ``popup``, ``appears_at_s``, ``detected_s``, as at the end of the mission.
    """
    heights = heights or Heights()
    sc = scenario_of(data)
    origin = sc.origin
    features = []
    for uid, legs in routes(data, plan).items():
        xy = _track(legs)[0][:, 1:]
        if len(xy) < 2:
            continue
        flyable = all(leg.speed_mps and len(leg.corners_km) for leg in legs)
        m = _items(uid, legs, data, heights) if flyable else None
        along = None
        if m is not None:
            along = (_along_heights(legs, m) if heights.terrain is not None
                     else np.full(len(xy), float(heights.height_m)))
        props = {"kind": "trajectory", "id": uid, "plan": plan,
                 "speed_mps": legs[-1].speed_mps, "eta_s": _eta_s(data, legs),
                 "departure_s": legs[0].t0_s,
                 "arrival_s": legs[-1].t1_s if math.isfinite(legs[-1].t1_s) else None,
                 "status": legs[-1].status,
                 "legs": [{"plan": leg.plan, "t0_s": leg.t0_s if flyable else None,
                           "t1_s": leg.t1_s if flyable else None, "speed_mps": leg.speed_mps,
                           "hold": {"loops": leg.hold.loops, "radius_km": leg.hold.radius_km,
                                    "clockwise": leg.hold.clockwise} if leg.hold else None}
                          for leg in legs]}
        features.append({"type": "Feature", "properties": props, "geometry": {
            "type": "LineString", "coordinates": _lonlat(xy, origin, along)}})
        if m is None:
            continue
        stops = m["stops"]
        wps = [i for i, s in enumerate(stops) if s["hold"] is None]
        features.append({"type": "Feature",
                         "properties": {"kind": "waypoints", "id": uid, "plan": plan},
                         "geometry": {"type": "LineString", "coordinates": _lonlat(
                             [stops[i]["at_km"] for i in wps], origin,
                             m["stop_heights_m"][wps])}})
        for i, s in enumerate(stops):
            if s["hold"] is None:
                continue
            hold = s["hold"]
            features.append({"type": "Feature", "properties": {
                "kind": "loiter", "id": uid, "plan": plan, "turns": hold.loops,
                "radius_m": hold.radius_km * 1000.0, "clockwise": hold.clockwise,
                "speed_mps": s["leg"].speed_mps, "t0_s": s["leg"].t0_s},
                "geometry": {"type": "Point", "coordinates": _lonlat(
                    hold.centre_km, origin, m["stop_heights_m"][i])[0]}})
    for t in _met_threats(data):
        features.append({
            "type": "Feature",
            "geometry": {"type": "Polygon", "coordinates": [_lonlat(_circle(t), origin)]},
            "properties": {
                "kind": "threat", "index": t["index"], "radius_km": t["radius_km"],
                "grade": t["grade"], "popup": t["popup"], "appears_at_s": t["appears_at_s"],
                "detected_s": t["detected_s"],
            },
        })
    return {"type": "FeatureCollection",
            "properties": {"scenario": sc.name, "origin": origin.model_dump(), "plan": plan,
                           "route": PLANS[plan],
                           "coordinates": "[lon, lat, height above home in m] (routes)",
                           "heights": heights.describe()},
            "features": features}


def _met_threats(data: dict) -> list[dict]:
    """Every threat at the end of the mission, less the pop-ups the team never met."""
    return [t for t in threats_at(data)
            if not (t["popup"] and is_mission(data) and t["detected_s"] is None)]


def _circle(t: dict) -> np.ndarray:
    """A threat's circle as a closed counter-clockwise ring (km)."""
    ang = np.linspace(0.0, 2.0 * np.pi, _CIRCLE_VERTICES + 1)
    ang[-1] = 0.0  # the ring closes exactly
    return np.column_stack([t["center_km"][0] + t["radius_km"] * np.cos(ang),
                            t["center_km"][1] + t["radius_km"] * np.sin(ang)])


# -- CSV -------------------------------------------------------------------------------

CSV_COLUMNS = ("uav", "t_s", "x_km", "y_km", "lat_deg", "lon_deg", "speed_mps")

#: Rows of one UAV's timed trajectory in a CSV export at most.
MAX_CSV_ROWS = 10_000_000


def _sampled(uid: str, legs: list[Leg], dt_s: float) -> np.ndarray:
    """Rows ``t_s, x_km, y_km, speed_mps`` of a route every ``dt_s``, both ends included."""
    _need_speed(uid, legs)
    t0, t_end = legs[0].t0_s, legs[-1].t1_s
    if not (t_end - t0) / dt_s <= MAX_CSV_ROWS:
        raise ScenarioError(f"uav {uid!r}: speed_mps {legs[0].speed_mps:g} makes a "
                            f"{t_end - t0:.4g} s flight, more than {MAX_CSV_ROWS:,} CSV rows "
                            f"at dt_s {dt_s:g}")
    t = np.arange(t0, t_end, dt_s)
    t = np.append(t, t_end) if len(t) == 0 or t_end - t[-1] > 1e-9 else t
    tr, _ = _track(legs)
    starts = np.array([leg.t0_s for leg in legs])
    speed = np.array([leg.speed_mps for leg in legs])[
        np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(legs) - 1)]
    return np.column_stack([t, np.interp(t, tr[:, 0], tr[:, 1]),
                            np.interp(t, tr[:, 0], tr[:, 2]), speed])


def csv_text(data: dict, plan: str = "flown") -> str:
    """Per-UAV rows ``uav, t_s, x_km, y_km, lat_deg, lon_deg, speed_mps``.

    ``flown`` on a mission gives the tracks flown (every ``simulation.dt_s``, as the
    mission recorded them); otherwise the route is sampled in time every
    ``simulation.dt_s`` from its departure to its arrival.
    """
    sc = scenario_of(data)
    if plan == "flown" and is_mission(data):
        tables = {u["id"]: np.asarray(u["track"], dtype=float).reshape(-1, 4)
                  for u in data["uavs"]}
    else:
        tables = {uid: _sampled(uid, legs, sc.simulation.dt_s)
                  for uid, legs in routes(data, plan).items()}
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for uid, rows in tables.items():
        lat, lon = to_geodetic(rows[:, 1:3], sc.origin)
        for r, a, b in zip(rows, lat, lon, strict=True):
            w.writerow([uid, f"{r[0]:.3f}", f"{r[1]:.5f}", f"{r[2]:.5f}", f"{a:.8f}",
                        f"{b:.8f}", f"{r[3]:.3f}"])
    return buf.getvalue()


# -- KML -------------------------------------------------------------------------------


def kml_text(data: dict, plan: str = "flown") -> str:
    """A KML document: each UAV's trajectory (its :func:`route`), the threats the mission
    met as polygons, and each UAV's position at the ETA of its last plan.

    KML is for the map: coordinates are ``lon,lat`` clamped to the ground (the heights are
    in the mission files and the GeoJSON).
    """
    import pygeoif.geometry as geo
    from fastkml import containers, features, geometry, kml
    from fastkml.enums import AltitudeMode

    sc = scenario_of(data)
    origin = sc.origin
    tracks, positions = [], []
    for uid, legs in routes(data, plan).items():
        xy = _track(legs)[0][:, 1:]
        if len(xy) >= 2:
            line = geometry.LineString(geometry=geo.LineString(_lonlat(xy, origin)),
                                       tessellate=True,
                                       altitude_mode=AltitudeMode.clamp_to_ground)
            tracks.append(features.Placemark(
                name=uid, description=f"{uid}: {PLANS[plan]}", kml_geometry=line))
        eta = _eta_s(data, legs)
        if eta is None or not legs[0].speed_mps:
            continue
        where = _lonlat(_at(legs, eta), origin)[0]
        positions.append(features.Placemark(
            name=f"{uid} at ETA {eta:.1f} s",
            description=f"{uid} at the ETA {eta:.3f} s of its last plan",
            geometry=geo.Point(*where)))
    threats = [features.Placemark(
        name=f"threat {t['index']}",
        description=f"radius {t['radius_km']:g} km, grade {t['grade']:g}"
                    + (", pop-up" if t["popup"] else ""),
        geometry=geo.Polygon(_lonlat(_circle(t), origin)))
        for t in _met_threats(data)]
    doc = containers.Document(
        name=f"{sc.name}: {plan}", description=PLANS[plan], features=[
            containers.Folder(name="trajectories", features=tracks),
            containers.Folder(name="threats", features=threats),
            containers.Folder(name="positions at the ETA", features=positions)])
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            + kml.KML(features=[doc]).to_string(prettyprint=True))


# -- files -----------------------------------------------------------------------------


def _file_names(ids: list[str], suffix: str) -> list[str]:
    names, seen = [], set()
    for uid in ids:
        base = re.sub(r"[^A-Za-z0-9._-]+", "_", uid).strip("._") or "uav"
        name, k = base, 2
        while name.lower() in seen:
            name, k = f"{base}_{k}", k + 1
        seen.add(name.lower())
        names.append(name + suffix)
    return names


def export_files(data: dict, fmt: str, out: str | Path, *, plan: str = "flown",
                 heights: Heights | None = None) -> dict[Path, str]:
    """What an export writes: ``{path: text}``.

    ``geojson``, ``csv`` and ``kml`` write the file ``out``; ``wpl`` and ``qgc-plan`` write
    one file per UAV into the folder ``out``, named after the UAV id (``UAV-1.waypoints``,
    ``UAV-1.plan``; characters other than letters, digits, ``.``, ``_`` and ``-`` become
    ``_``), with ``.final`` or ``.pre`` before the suffix for those plans.

    Raises
    ------
    ValueError
        For an unknown format or plan.
    ScenarioError
        When a UAV has no speed or path to export, or the DEM does not serve.
    """
    out = Path(out)
    if plan not in PLANS:
        raise ValueError(f"unknown plan {plan!r}; choose one of {', '.join(PLANS)}")
    if fmt == "geojson":
        return {out: json.dumps(geojson(data, plan, heights), indent=1) + "\n"}
    if fmt == "csv":
        return {out: csv_text(data, plan)}
    if fmt == "kml":
        return {out: kml_text(data, plan)}
    if fmt not in FOLDER_FORMATS:
        raise ValueError(f"unknown export format {fmt!r}; choose one of {', '.join(FORMATS)}")
    ids = list(routes(data, plan))
    tag = "" if plan == "flown" else f".{plan}"
    files = {}
    for name, uid in zip(_file_names(ids, tag + SUFFIX[fmt]), ids, strict=True):
        files[out / name] = (wpl_text(data, uid, plan, heights) if fmt == "wpl" else
                             json.dumps(qgc_plan(data, uid, plan, heights), indent=1) + "\n")
    return files
