"""Exports of results and missions: GeoJSON, CSV and MAVLink mission files.

Kilometres become latitude and longitude through the scenario's ``origin`` (see
:mod:`uavplan.geodesy`). Heights are ellipsoidal (no geoid model); the waypoint altitude
is ``alt_m`` throughout.

Each UAV's exported path is its *final plan*: the last plan it is part of (for a mission,
the one made at the last replanning, which starts where the UAV left its old path).
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
from pathlib import Path

import numpy as np

from .geodesy import to_geodetic
from .outputs import final_plans, is_mission, scenario_of, threats_at
from .scenario import Origin, ScenarioError
from .smoothing import merge_collinear

__all__ = [
    "FORMATS",
    "geojson",
    "csv_text",
    "wpl_text",
    "qgc_plan",
    "export_files",
    "MAV_CMD_NAV_WAYPOINT",
    "MAV_CMD_NAV_LOITER_TURNS",
    "MAV_CMD_DO_CHANGE_SPEED",
]

#: Export formats: a file for ``geojson`` and ``csv``, a folder of one file per UAV else.
FORMATS = ("geojson", "csv", "wpl", "qgc-plan")
FOLDER_FORMATS = ("wpl", "qgc-plan")
SUFFIX = {"wpl": ".waypoints", "qgc-plan": ".plan"}

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_LOITER_TURNS = 18
MAV_CMD_DO_CHANGE_SPEED = 178
_MAV_FRAME_GLOBAL = 0  # altitude above mean sea level (here: ellipsoid height alt_m)
_MAV_FRAME_MISSION = 2  # items without a position
_SPEED_TYPE_GROUND = 1
_MAV_TYPE_FIXED_WING = 1
_MAV_AUTOPILOT_GENERIC = 0
_QGC_ALTITUDE_ABSOLUTE = 2
_CIRCLE_VERTICES = 72


# -- what each UAV flies ---------------------------------------------------------------


def _need_speed(uid: str, u: dict) -> float:
    if not u["speed_mps"] or not u["waypoints_km"]:
        raise ScenarioError(
            f"uav {uid!r} has no assigned speed or path (status {u.get('status', '?')!r}); "
            "nothing to export"
        )
    return float(u["speed_mps"])


def _corners(u: dict) -> np.ndarray:
    """The path's corners: its waypoints with the interior points of straight runs dropped."""
    return merge_collinear(u["waypoints_km"])


#: Rows of one UAV's timed trajectory in a CSV export at most.
MAX_CSV_ROWS = 10_000_000


def _timed_plan(u: dict, dt_s: float) -> np.ndarray:
    """Rows ``t_s, x_km, y_km, speed_mps`` of a planned trajectory sampled every ``dt_s``."""
    speed = _need_speed(u["id"], u)
    pts = np.asarray(u["smoothed_km"] or u["waypoints_km"], dtype=float).reshape(-1, 2)
    # smoothed_km is sampled evenly in arc length; chords would miss a little on arcs
    length_km = u.get("flown_length_km") or float(np.hypot(*np.diff(pts, axis=0).T).sum())
    s = np.linspace(0.0, length_km, len(pts))
    t0 = float(u.get("departure_s") or 0.0)
    flight_s = length_km * 1000.0 / speed
    if not flight_s / dt_s <= MAX_CSV_ROWS:
        raise ScenarioError(
            f"uav {u['id']!r}: speed_mps {speed:g} over {length_km:.6g} km is a "
            f"{flight_s:.4g} s flight, more than {MAX_CSV_ROWS:,} CSV rows at dt_s {dt_s:g}"
        )
    t_end = t0 + flight_s
    t = np.arange(t0, t_end, dt_s)
    t = np.append(t, t_end) if len(t) == 0 or t_end - t[-1] > 1e-9 else t
    s_t = (t - t0) * speed / 1000.0
    x = np.interp(s_t, s, pts[:, 0])
    y = np.interp(s_t, s, pts[:, 1])
    return np.column_stack([t, x, y, np.full_like(t, speed)])


# -- GeoJSON ---------------------------------------------------------------------------


def _lonlat(xy_km, origin: Origin) -> list[list[float]]:
    lat, lon = to_geodetic(np.asarray(xy_km, dtype=float).reshape(-1, 2), origin)
    return [[round(float(a), 9), round(float(b), 9)] for a, b in zip(lon, lat, strict=True)]


def geojson(data: dict) -> dict:
    """A FeatureCollection: one LineString per UAV (final plan) and one Polygon per threat.

    Trajectories carry ``id``, ``speed_mps``, ``eta_s`` (the final plan's mission-clock
    ETA), ``departure_s`` and ``status``; threats carry ``index``, ``radius_km``, ``grade``,
    ``popup`` and ``appears_at_s``/``detected_s``. Coordinates are ``[lon, lat]`` (RFC 7946);
    every point is at ``origin.alt_m``.
    """
    sc = scenario_of(data)
    origin = sc.origin
    features = []
    for uid, (plan, u) in final_plans(data).items():
        pts = u["smoothed_km"] or u["waypoints_km"]
        if len(pts) < 2:
            continue
        features.append({
            "type": "Feature",
            "geometry": {"type": "LineString", "coordinates": _lonlat(pts, origin)},
            "properties": {
                "kind": "trajectory", "id": uid, "speed_mps": u["speed_mps"],
                "eta_s": plan["eta_s"], "departure_s": u.get("departure_s", 0.0),
                "status": u.get("status"), "alt_m": origin.alt_m,
            },
        })
    ang = np.linspace(0.0, 2.0 * np.pi, _CIRCLE_VERTICES + 1)
    ang[-1] = 0.0  # the ring closes exactly
    for t in threats_at(data):
        if t["popup"] and is_mission(data) and t["detected_s"] is None:
            continue  # a pop-up the team never met
        ring = np.column_stack([t["center_km"][0] + t["radius_km"] * np.cos(ang),
                                t["center_km"][1] + t["radius_km"] * np.sin(ang)])
        features.append({
            "type": "Feature",
            "geometry": {"type": "Polygon", "coordinates": [_lonlat(ring, origin)]},
            "properties": {
                "kind": "threat", "index": t["index"], "radius_km": t["radius_km"],
                "grade": t["grade"], "popup": t["popup"], "appears_at_s": t["appears_at_s"],
                "detected_s": t["detected_s"],
            },
        })
    return {"type": "FeatureCollection",
            "properties": {"scenario": sc.name, "origin": origin.model_dump()},
            "features": features}


# -- CSV -------------------------------------------------------------------------------

CSV_COLUMNS = ("uav", "t_s", "x_km", "y_km", "lat_deg", "lon_deg", "speed_mps")


def csv_text(data: dict) -> str:
    """Per-UAV rows ``uav, t_s, x_km, y_km, lat_deg, lon_deg, speed_mps``.

    A mission gives the flown tracks; a result gives each planned trajectory sampled in
    time every ``simulation.dt_s`` from departure to arrival.
    """
    sc = scenario_of(data)
    if is_mission(data):
        tables = {u["id"]: np.asarray(u["track"], dtype=float).reshape(-1, 4)
                  for u in data["uavs"]}
    else:
        tables = {uid: _timed_plan(u, sc.simulation.dt_s)
                  for uid, (_, u) in final_plans(data).items()}
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for uid, rows in tables.items():
        lat, lon = to_geodetic(rows[:, 1:3], sc.origin)
        for r, a, b in zip(rows, lat, lon, strict=True):
            w.writerow([uid, f"{r[0]:.3f}", f"{r[1]:.5f}", f"{r[2]:.5f}", f"{a:.8f}",
                        f"{b:.8f}", f"{r[3]:.3f}"])
    return buf.getvalue()


# -- MAVLink missions ------------------------------------------------------------------


def _items(u: dict, origin: Origin) -> tuple[list[dict], tuple[float, float]]:
    """Mission items of one UAV (without home) and its home (first point) lat/lon."""
    speed = _need_speed(u["id"], u)
    corners = _corners(u)
    lat, lon = to_geodetic(corners, origin)
    alt = origin.alt_m
    items = [{"command": MAV_CMD_DO_CHANGE_SPEED, "frame": _MAV_FRAME_MISSION,
              "params": [_SPEED_TYPE_GROUND, speed, -1.0, 0.0, 0.0, 0.0, 0.0]}]
    hold = u.get("hold")
    if hold and hold.get("loops"):
        # the smoother's holding loops: circles tangent to the first leg, on its left when
        # counter-clockwise (a negative loiter radius in MAVLink), else on its right
        side = -1.0 if hold.get("clockwise") else 1.0
        d = corners[1] - corners[0]
        left = np.array([-d[1], d[0]]) / max(float(np.hypot(*d)), 1e-12)
        c_lat, c_lon = to_geodetic(corners[0] + side * left * hold["radius_km"], origin)
        items.append({"command": MAV_CMD_NAV_LOITER_TURNS, "frame": _MAV_FRAME_GLOBAL,
                      "params": [float(hold["loops"]), 0.0,
                                 -side * hold["radius_km"] * 1000.0, 1.0,
                                 float(c_lat), float(c_lon), alt]})
    for a, b in zip(lat, lon, strict=True):
        items.append({"command": MAV_CMD_NAV_WAYPOINT, "frame": _MAV_FRAME_GLOBAL,
                      "params": [0.0, 0.0, 0.0, 0.0, float(a), float(b), alt]})
    return items, (float(lat[0]), float(lon[0]))


def _num(v: float) -> str:
    return f"{v:.8f}" if math.isfinite(v) else "nan"


def wpl_text(u: dict, origin: Origin) -> str:
    """One UAV's ``QGC WPL 110`` mission: home, DO_CHANGE_SPEED, then the path's corners.

    Item 0 is home at the path's first point; item 1 sets the assigned ground speed
    (``MAV_CMD_DO_CHANGE_SPEED``, param1 = 1, param2 = m/s); holding loops, if the plan has
    any, become one ``MAV_CMD_NAV_LOITER_TURNS``; then one ``MAV_CMD_NAV_WAYPOINT`` per
    corner of the final plan's waypoints, exact start and target included. Positions are
    in ``MAV_FRAME_GLOBAL`` at ``origin.alt_m``.
    """
    items, (lat0, lon0) = _items(u, origin)
    home = {"command": MAV_CMD_NAV_WAYPOINT, "frame": _MAV_FRAME_GLOBAL,
            "params": [0.0, 0.0, 0.0, 0.0, lat0, lon0, origin.alt_m]}
    lines = ["QGC WPL 110"]
    for seq, it in enumerate([home, *items]):
        fields = [str(seq), "1" if seq == 0 else "0", str(it["frame"]), str(it["command"]),
                  *(_num(p) for p in it["params"]), "1"]
        lines.append("\t".join(fields))
    return "\n".join(lines) + "\n"


def qgc_plan(u: dict, origin: Origin) -> dict:
    """One UAV's QGroundControl ``.plan`` (JSON): the same items as :func:`wpl_text`."""
    items, (lat0, lon0) = _items(u, origin)
    out = []
    for k, it in enumerate(items, start=1):
        p = list(it["params"])
        item = {"type": "SimpleItem", "autoContinue": True, "command": it["command"],
                "doJumpId": k, "frame": it["frame"], "params": p}
        if it["frame"] == _MAV_FRAME_GLOBAL:
            item.update({"AMSLAltAboveTerrain": None, "Altitude": p[6],
                         "AltitudeMode": _QGC_ALTITUDE_ABSOLUTE})
            if it["command"] == MAV_CMD_NAV_WAYPOINT:
                p[3] = None  # yaw: unchanged
        out.append(item)
    speed = float(u["speed_mps"])
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "uavplan",
        "mission": {
            "version": 2,
            "firmwareType": _MAV_AUTOPILOT_GENERIC,
            "vehicleType": _MAV_TYPE_FIXED_WING,
            "cruiseSpeed": speed,
            "hoverSpeed": speed,
            "globalPlanAltitudeMode": _QGC_ALTITUDE_ABSOLUTE,
            "plannedHomePosition": [lat0, lon0, origin.alt_m],
            "items": out,
        },
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "rallyPoints": {"points": [], "version": 2},
    }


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


def export_files(data: dict, fmt: str, out: str | Path) -> dict[Path, str]:
    """What an export writes: ``{path: text}``.

    ``geojson`` and ``csv`` write the file ``out``; ``wpl`` and ``qgc-plan`` write one file
    per UAV into the folder ``out``, named after the UAV id (``UAV-1.waypoints``,
    ``UAV-1.plan``; characters other than letters, digits, ``.``, ``_`` and ``-`` become
    ``_``).

    Raises
    ------
    ValueError
        For an unknown format.
    ScenarioError
        When a UAV has no speed or path to export.
    """
    out = Path(out)
    if fmt == "geojson":
        return {out: json.dumps(geojson(data), indent=1) + "\n"}
    if fmt == "csv":
        return {out: csv_text(data)}
    if fmt not in FOLDER_FORMATS:
        raise ValueError(f"unknown export format {fmt!r}; choose one of {', '.join(FORMATS)}")
    origin = scenario_of(data).origin
    finals = final_plans(data)
    names = _file_names(list(finals), SUFFIX[fmt])
    files = {}
    for name, (_, u) in zip(names, finals.values(), strict=True):
        text = (wpl_text(u, origin) if fmt == "wpl"
                else json.dumps(qgc_plan(u, origin), indent=1) + "\n")
        files[out / name] = text
    return files
