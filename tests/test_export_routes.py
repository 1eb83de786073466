"""Exports of the whole route flown, read back by real clients: pymavlink (WPL), the
QGroundControl .plan format as documented, the geojson package, fastkml and ElementTree
(KML), rasterio (a DEM the tests write)."""

from __future__ import annotations

import csv
import io
import itertools
import json
import math
import sys
import xml.etree.ElementTree as ET

import geojson as gj
import numpy as np
import pymap3d
import pytest
import rasterio
from fastkml import kml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink import mavwp
from rasterio.transform import from_origin
from samples import real_mission, real_result
from test_fuzz_outputs import mutation
from typer.testing import CliRunner

from uavplan import export, geodesy
from uavplan.cli import app
from uavplan.mission import simulate
from uavplan.outputs import check_output, final_plans, scenario_of
from uavplan.planning import plan_team
from uavplan.results import write_json
from uavplan.scenario import Origin, ScenarioError, builtin_scenario, parse_scenario
from uavplan.terrain import Terrain

runner = CliRunner()
PLANS = list(export.PLANS)


def _paper_mission(shortcut: bool) -> dict:
    data = builtin_scenario("paper_three_uav").model_dump(mode="json")
    data["planner"]["shortcut"] = shortcut
    return json.loads(json.dumps(simulate(parse_scenario(data, "paper")).to_dict()))


@pytest.fixture(scope="module")
def paper_mission():
    """The paper's three-UAV mission: two pop-ups, two replans, holding loops; flown on its
    mesh paths (without shortcuts), which the exports follow waypoint by waypoint."""
    return _paper_mission(shortcut=False)


def test_the_wpl_export_of_a_shortcut_plan_flies_its_corners(tmp_path):
    data = json.loads(json.dumps(plan_team(builtin_scenario("paper_three_uav")).to_dict()))
    origin = scenario_of(data).origin
    missions = _wpl(tmp_path, data)
    for u in data["uavs"]:
        nav = [w for w in _positional(missions[u["id"]])
               if w.command == export.MAV_CMD_NAV_WAYPOINT]
        got = _km([w.x for w in nav], [w.y for w in nav], origin)
        assert np.abs(got - export.merge_collinear(u["corners_km"])).max() < 1e-6


def _km(lat, lon, origin) -> np.ndarray:
    e, n, _ = pymap3d.geodetic2enu(np.asarray(lat, dtype=float), np.asarray(lon, dtype=float),
                                   origin.alt_m, origin.lat_deg, origin.lon_deg, origin.alt_m)
    return np.column_stack([e, n]).reshape(-1, 2) / 1000.0


def _wpl(tmp_path, data, plan="flown", heights=None) -> dict[str, list]:
    """Each UAV's WPL export as pymavlink loads it."""
    out = {}
    for path, text in export.export_files(data, "wpl", tmp_path / plan, plan=plan,
                                          heights=heights).items():
        path.parent.mkdir(exist_ok=True)
        path.write_text(text)
        loader = mavwp.MAVWPLoader()
        n = loader.load(str(path))
        out[path.name.split(".")[0]] = [loader.wp(i) for i in range(n)]
    return out


def _positional(items) -> list:
    return [w for w in items[1:] if w.command in (export.MAV_CMD_NAV_WAYPOINT,
                                                  export.MAV_CMD_NAV_LOITER_TURNS)]


def _csv(text: str) -> dict[str, np.ndarray]:
    rows = list(csv.DictReader(io.StringIO(text)))
    out: dict[str, list] = {}
    for r in rows:
        out.setdefault(r["uav"], []).append(
            [float(r[k]) for k in ("t_s", "x_km", "y_km", "speed_mps")])
    return {k: np.array(v) for k, v in out.items()}


def _turns(points: np.ndarray) -> np.ndarray:
    """Heading change (rad) at each interior point of a polyline."""
    d = np.diff(points, axis=0)
    d = d[np.hypot(*d.T) > 1e-9]
    a = np.arctan2(d[:, 1], d[:, 0])
    return np.abs((np.diff(a) + np.pi) % (2 * np.pi) - np.pi)


def _chord_loss_km(step_km: float, radius_km: float) -> float:
    """What one sample step of ``step_km`` flown on a circle of ``radius_km`` loses to its
    chord."""
    return step_km - 2 * radius_km * math.sin(step_km / (2 * radius_km))


# -- the paper mission, flown ---------------------------------------------------------


def test_flown_export_of_the_paper_mission_flies_launch_to_target_with_its_loops(
    paper_mission, tmp_path
):
    data = paper_mission
    sc = scenario_of(data)
    origin = sc.origin
    dt_s = sc.simulation.dt_s
    missions = _wpl(tmp_path, data)
    tracks = _csv(export.csv_text(data))
    plans = data["plans"]
    # the scenario exercises what this test is about: replans and holding loops
    assert len(plans) >= 2 and any(u.get("hold") for p in plans for u in p["uavs"])
    for spec in sc.uavs:
        items = missions[spec.id]
        home = items[0]
        assert _km(home.x, home.y, origin)[0] == pytest.approx(spec.start_km, abs=1e-6)
        pos = _positional(items)
        wps = [w for w in pos if w.command == export.MAV_CMD_NAV_WAYPOINT]
        xy = _km([w.x for w in wps], [w.y for w in wps], origin)
        assert xy[0] == pytest.approx(spec.start_km, abs=1e-6)  # the launch point
        assert xy[-1] == pytest.approx(spec.target_km, abs=1e-6)
        # every holding loop of every plan, around its circle: tangent at the plan's start
        mine = [(k, u) for k, p in enumerate(plans) for u in p["uavs"] if u["id"] == spec.id]
        for (_, u), nxt in zip(mine, [*mine[1:], None], strict=True):
            if nxt is not None:  # no plan here was replaced before the UAV took it up
                assert u["departure_s"] <= plans[nxt[0]]["t_s"]
        holds = [u for _, u in mine if u.get("hold")]
        loiters = [w for w in pos if w.command == export.MAV_CMD_NAV_LOITER_TURNS]
        assert len(loiters) == len(holds)
        for w, u in zip(loiters, holds, strict=True):
            h = u["hold"]
            assert w.param1 == h["loops"]
            assert w.param3 == pytest.approx((1 if h["clockwise"] else -1) * h["radius_km"]
                                             * 1000, abs=1e-6)
            centre = _km(w.x, w.y, origin)[0]
            assert np.hypot(*(centre - u["waypoints_km"][0])) == pytest.approx(
                h["radius_km"], abs=1e-6)
        # every speed change of the flight, in order; the track, sampled every dt_s, can
        # miss a stretch of a speed profile shorter than that, and only such a stretch
        flown = tracks[spec.id][:, 3]
        changes = flown[np.r_[True, np.abs(np.diff(flown)) > 5e-4]].tolist()
        speeds = [w.param2 for w in items if w.command == export.MAV_CMD_DO_CHANGE_SPEED]
        rest = iter(speeds)
        assert all(any(abs(a - b) <= 5e-4 for b in rest) for a in changes)  # in order
        short = sum(b["t_s"] - a["t_s"] < dt_s for _, u in mine
                    for a, b in itertools.pairwise(u["speed_profile"] or []))
        assert len(changes) <= len(speeds) <= len(changes) + short

        # length along the waypoints plus the loops against the track flown (CSV). The
        # track flies each corner on an arc of the UAV's turn radius r (none smaller here),
        # which cuts r (2 tan(theta/2) - theta) off the waypoint polyline at a turn of
        # theta; the track's samples, every dt_s, are chords of the arcs: a step of c km
        # on a circle of radius r loses c - 2 r sin(c / 2r), and an arc of A km is met by
        # at most A/c + 2 steps; a step across a speed change is at most c_max long.
        mission_uav = next(u for u in data["uavs"] if u["id"] == spec.id)
        r = spec.min_turn_radius_km
        assert mission_uav["min_turn_radius_km"] == pytest.approx(min(
            [r, *(u["hold"]["radius_km"] for u in holds)]))
        arcs, corners, speed = [], [], None  # arcs: (length, radius, speed flown)
        nav = []  # waypoints: [xy, speed on leaving it]
        for w in items[1:]:
            if w.command == export.MAV_CMD_DO_CHANGE_SPEED:
                speed = w.param2
                if nav:
                    nav[-1][1] = speed
            elif w.command == export.MAV_CMD_NAV_LOITER_TURNS:
                arcs.append((2 * math.pi * abs(w.param3) / 1000 * w.param1,
                             abs(w.param3) / 1000, speed))
            else:
                nav.append([_km(w.x, w.y, origin)[0], speed])
        theta = _turns(xy)
        assert len(theta) == len(nav) - 2  # no repeated waypoint
        corners = [(r * t, r, nav[k + 1][1]) for k, t in enumerate(theta) if t > 1e-9]
        cut = sum(r * (2 * math.tan(t / 2) - t) for t in theta)
        chords = sum((a / (v * dt_s / 1000) + 2) * _chord_loss_km(v * dt_s / 1000, rad)
                     for a, rad, v in corners + arcs)
        chords += (len(speeds) - 1) * _chord_loss_km(max(speeds) * dt_s / 1000,
                                                     min(rad for _, rad, _ in corners + arcs))
        along = float(np.hypot(*np.diff(xy, axis=0).T).sum()) + sum(a for a, _, _ in arcs)
        flown_km = float(np.hypot(*np.diff(tracks[spec.id][:, 1:3], axis=0).T).sum())
        assert cut - 1e-4 <= along - flown_km <= cut + chords + 1e-4, (spec.id, along,
                                                                        flown_km, cut, chords)


def test_a_speed_change_inside_a_segment_keeps_the_corners_after_it():
    """Speed-profile stretches split the corners' polyline where the speed changes: a
    change inside a segment starts the next stretch there, and that segment's end corner
    stays in it."""
    corners = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    knots = [(0.0, 0.0, (0.0, 0.0), 200.0), (1.0, 5.0, (1.0, 0.0), 250.0),
             (3.0, 13.0, (2.0, 1.0), 300.0)]
    u = {"speed_profile": [{"from_km": a, "t_s": t, "at_km": list(p), "speed_mps": v}
                           for a, t, p, v in knots]}
    rows = np.array([[0.0, 0.0, 0.0], [20.0, 0.0, 2.0]])
    got = [(v, pts.tolist()) for _, _, v, pts in export._stretches(u, 200.0, corners, rows)]
    assert got == [(200.0, [[0.0, 0.0], [1.0, 0.0]]),
                   (250.0, [[1.0, 0.0], [2.0, 0.0], [2.0, 1.0]]),
                   (300.0, [[2.0, 1.0], [2.0, 2.0], [0.0, 2.0]])]


def test_the_route_is_where_the_mission_flew_at_every_tracked_instant(paper_mission):
    """The legs' timing (departure_s, speeds, loops) puts the UAV where the mission's
    track has it, within the sampling of smoothed_km (0.1 km chords on 0.5 km arcs)."""
    for u in paper_mission["uavs"]:
        legs = export.route(paper_mission, u["id"])
        tr = np.asarray(u["track"])
        at = np.array([export._at(legs, t) for t in tr[:, 0]])
        assert np.hypot(*(at - tr[:, 1:3]).T).max() < 0.005
        assert legs[0].t0_s == 0 and legs[-1].t1_s == pytest.approx(u["arrival_s"], abs=1e-9)


def test_final_and_pre_are_the_last_plan_and_the_pre_plan(paper_mission, tmp_path):
    data = paper_mission
    sc = scenario_of(data)
    origin = sc.origin
    finals = final_plans(data)
    for plan, pick in (("final", lambda uid: finals[uid][1]),
                       ("pre", lambda uid: next(u for u in data["plans"][0]["uavs"]
                                                if u["id"] == uid))):
        written = export.export_files(data, "wpl", tmp_path / plan, plan=plan)
        assert sorted(p.name for p in written) == [f"UAV-{k}.{plan}.waypoints"
                                                   for k in (1, 2, 3)]
        for spec, items in _wpl(tmp_path, data, plan).items():
            u = pick(spec)
            launch = next(x for x in sc.uavs if x.id == spec).start_km
            assert _km(items[0].x, items[0].y, origin)[0] == pytest.approx(launch, abs=1e-6)
            wps = [w for w in _positional(items) if w.command == export.MAV_CMD_NAV_WAYPOINT]
            got = _km([w.x for w in wps], [w.y for w in wps], origin)
            assert np.abs(got - export.merge_collinear(u["corners_km"])).max() < 1e-6
            speeds = [w.param2 for w in items if w.command == export.MAV_CMD_DO_CHANGE_SPEED]
            assert speeds == pytest.approx([u["speed_mps"]])
        rows = _csv(export.csv_text(data, plan))
        for uid, r in rows.items():
            u = pick(uid)
            assert r[0, 0] == pytest.approx(u["departure_s"], abs=1e-3)
            assert r[-1, 0] == pytest.approx(u["arrival_s"], abs=2e-3)
            assert np.all(r[:, 3] == round(u["speed_mps"], 3))
            assert r[0, 1:3] == pytest.approx(u["smoothed_km"][0], abs=1e-4)
            assert r[-1, 1:3] == pytest.approx(u["smoothed_km"][-1], abs=1e-4)
    # UAV-1's final plan begins in mid-air, where it left its previous plan
    assert finals["UAV-1"][1]["waypoints_km"][0] != list(sc.uavs[0].start_km)
    plan = export.qgc_plan(data, "UAV-1", "final")
    assert plan["uavplan"]["plan"] == "final" and "in flight" in plan["uavplan"]["route"]
    assert export.geojson(data, "final")["properties"]["plan"] == "final"


# -- the formats agree ------------------------------------------------------------------


@pytest.fixture(params=["mission_data", "paper_mission"])
def a_mission(request):
    return request.getfixturevalue(request.param)


@pytest.mark.parametrize("plan", PLANS)
def test_wpl_plan_geojson_kml_and_csv_hold_the_same_route(a_mission, plan, tmp_path):
    data = a_mission
    origin = scenario_of(data).origin
    wpl = _wpl(tmp_path, data, plan)
    doc = export.geojson(data, plan)
    feats = doc["features"]
    rows = _csv(export.csv_text(data, plan))
    root = ET.fromstring(export.kml_text(data, plan).split("\n", 1)[1])
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    kml_lines = {pm.findtext("k:name", namespaces=ns): pm.findtext(
        ".//k:LineString/k:coordinates", namespaces=ns)
        for pm in root.iter("{http://www.opengis.net/kml/2.2}Placemark")
        if pm.find(".//k:LineString", ns) is not None}
    for uid, items in wpl.items():
        qgc = export.qgc_plan(data, uid, plan)["mission"]["items"]
        assert [it["command"] for it in qgc] == [w.command for w in items[1:]]
        for it, w in zip(qgc, items[1:], strict=True):
            p = [0.0 if v is None else v for v in it["params"]]
            want = [w.param1, w.param2, w.param3, w.param4, w.x, w.y, w.z]
            if it["command"] == export.MAV_CMD_NAV_WAYPOINT:
                want[3] = 0.0  # the .plan leaves the yaw unchanged (null)
            assert p == pytest.approx(want, abs=1e-8)
        pos = _positional(items)
        line = next(f for f in feats if f["properties"]["kind"] == "waypoints"
                    and f["properties"]["id"] == uid)["geometry"]["coordinates"]
        nav = [w for w in pos if w.command == export.MAV_CMD_NAV_WAYPOINT]
        assert np.asarray(line) == pytest.approx(np.array([[w.y, w.x, w.z] for w in nav]),
                                                 abs=1e-8)
        loiters = [f for f in feats if f["properties"]["kind"] == "loiter"
                   and f["properties"]["id"] == uid]
        got = np.array([f["geometry"]["coordinates"] for f in loiters]).reshape(-1, 3)
        want = np.array([[w.y, w.x, w.z] for w in pos
                         if w.command == export.MAV_CMD_NAV_LOITER_TURNS]).reshape(-1, 3)
        assert got == pytest.approx(want, abs=1e-8)
        traj = next(f for f in feats if f["properties"]["kind"] == "trajectory"
                    and f["properties"]["id"] == uid)
        lonlat = np.asarray(traj["geometry"]["coordinates"])[:, :2]
        drawn = np.array([[float(v) for v in c.split(",")] for c in kml_lines[uid].split()])
        assert drawn == pytest.approx(lonlat, abs=1e-9)
        # the CSV's rows lie on the trajectory (the flown track: within its chords' sag)
        xy = _km(lonlat[:, 1], lonlat[:, 0], origin)
        r = rows[uid]
        a, b = xy[:-1], xy[1:]
        seg = b - a
        u = np.clip(np.einsum("pkd,kd->pk", r[:, None, 1:3] - a, seg)
                    / np.maximum(np.sum(seg**2, axis=1), 1e-300), 0, 1)
        gap = np.linalg.norm(a + u[..., None] * seg - r[:, None, 1:3], axis=2).min(axis=1)
        assert gap.max() < (0.005 if plan == "flown" else 1e-4)
        legs = traj["properties"]["legs"]
        assert r[0, 0] == pytest.approx(legs[0]["t0_s"], abs=1e-3)
        assert r[-1, 0] == pytest.approx(legs[-1]["t1_s"], abs=2e-3)


# -- real clients ----------------------------------------------------------------------


@pytest.mark.parametrize("which", ["result_data", "mission_data", "hand_mission_data",
                                   "paper_mission"])
@pytest.mark.parametrize("plan", PLANS)
def test_every_wpl_export_loads_in_pymavlink(which, plan, request, tmp_path):
    data = request.getfixturevalue(which)
    for uid, items in _wpl(tmp_path, data, plan).items():
        text = (tmp_path / plan / next(p.name for p in (tmp_path / plan).iterdir()
                                       if p.name.startswith(uid + "."))).read_text()
        assert len(items) == len(text.splitlines()) - 1 >= 3
        assert [w.seq for w in items] == list(range(len(items)))
        assert all(w.frame in (export.MAV_FRAME_GLOBAL_RELATIVE_ALT, 2) for w in items)
        assert all(w.autocontinue == 1 for w in items)


_ITEM_KEYS = {"type", "autoContinue", "command", "doJumpId", "frame", "params"}
_POSITION_KEYS = _ITEM_KEYS | {"AMSLAltAboveTerrain", "Altitude", "AltitudeMode"}


@pytest.mark.parametrize("plan", PLANS)
def test_qgc_plan_files_follow_the_documented_plan_format(paper_mission, plan):
    """QGroundControl's "Plan File Format": top level, mission, SimpleItem, geoFence
    (circles and polygons), rallyPoints, field by field."""
    data = paper_mission
    sc = scenario_of(data)
    for spec in sc.uavs:
        doc = json.loads(json.dumps(export.qgc_plan(data, spec.id, plan)))
        assert {"fileType", "version", "groundStation", "mission", "geoFence",
                "rallyPoints"} <= set(doc)
        assert doc["fileType"] == "Plan" and doc["version"] == 1
        assert isinstance(doc["groundStation"], str)
        m = doc["mission"]
        assert m["version"] == 2 and m["firmwareType"] == 0 and m["vehicleType"] == 1
        assert m["globalPlanAltitudeMode"] == 1
        assert m["cruiseSpeed"] > 0 and m["hoverSpeed"] > 0
        home = m["plannedHomePosition"]
        assert len(home) == 3 and all(isinstance(v, float) for v in home)
        assert _km(home[0], home[1], sc.origin)[0] == pytest.approx(spec.start_km, abs=1e-6)
        assert len(m["items"]) >= 1
        for k, it in enumerate(m["items"], start=1):
            assert it["type"] == "SimpleItem" and it["autoContinue"] is True
            assert it["doJumpId"] == k and len(it["params"]) == 7
            assert isinstance(it["command"], int) and isinstance(it["frame"], int)
            if it["frame"] == 3:  # positions: relative to home
                assert set(it) == _POSITION_KEYS and it["AltitudeMode"] == 1
                assert it["Altitude"] == it["params"][6] and it["AMSLAltAboveTerrain"] is None
                assert all(isinstance(v, float) for v in it["params"][4:])
            else:
                assert set(it) == _ITEM_KEYS and it["frame"] == 2
        fence = doc["geoFence"]
        assert fence["version"] == 2 and set(fence) >= {"circles", "polygons"}
        (region,) = fence["polygons"]
        assert region["version"] == 1 and region["inclusion"] is True
        ring = _km(*np.asarray(region["polygon"]).T, sc.origin)
        w, h = sc.region.width_km, sc.region.height_km
        assert ring == pytest.approx(np.array([[0, 0], [0, h], [w, h], [w, 0]]), abs=1e-6)
        area2 = np.sum(ring[:, 0] * np.roll(ring[:, 1], -1) - np.roll(ring[:, 0], -1)
                       * ring[:, 1])
        assert area2 < 0  # clockwise, as the format wants
        # every threat the route's last plan knew of: known ones and pop-ups detected by
        # then, at their radius then
        last = (0 if plan == "pre" else max(k for k, p in enumerate(data["plans"])
                                            if any(u["id"] == spec.id for u in p["uavs"])))
        t_s = data["plans"][last]["t_s"]
        known = [t for t in data["threats"] if not t["popup"]
                 or (t["detected_s"] is not None and t["detected_s"] <= t_s)]
        assert len(fence["circles"]) == len(known)
        assert (len(known) > len(sc.threats)) is (plan != "pre")  # pop-ups met by then
        for c, t in zip(fence["circles"], known, strict=True):
            assert set(c) == {"circle", "inclusion", "version"}
            assert c["version"] == 1 and c["inclusion"] is False
            assert c["circle"]["radius"] == pytest.approx(t["radius_km"] * 1000)
            centre = _km(*c["circle"]["center"], sc.origin)[0]
            assert centre == pytest.approx(t["center_km"], abs=1e-6)
        assert doc["rallyPoints"] == {"points": [], "version": 2}


@pytest.mark.parametrize("which", ["result_data", "mission_data", "paper_mission"])
@pytest.mark.parametrize("plan", PLANS)
def test_geojson_exports_are_valid_geojson(which, plan, request):
    data = request.getfixturevalue(which)
    (text,) = export.export_files(data, "geojson", "m.geojson", plan=plan).values()
    obj = gj.loads(text)
    assert obj.is_valid, obj.errors()
    assert all(f.is_valid for f in obj["features"])
    kinds = {f["properties"]["kind"] for f in obj["features"]}
    assert {"trajectory", "waypoints", "threat"} <= kinds


@pytest.mark.parametrize("plan", PLANS)
def test_kml_parses_with_tracks_threats_and_positions_at_the_eta(paper_mission, plan):
    data = paper_mission
    sc = scenario_of(data)
    text = export.kml_text(data, plan)
    doc = kml.KML.from_string(text.split("\n", 1)[1]).features[0]
    folders = {f.name: f for f in doc.features}
    assert set(folders) == {"trajectories", "threats", "positions at the ETA"}
    tracks = {p.name: np.asarray(p.geometry.coords) for p in folders["trajectories"].features}
    assert list(tracks) == [u.id for u in sc.uavs]
    threats = folders["threats"].features
    assert len(threats) == sum(1 for t in data["threats"]
                               if not t["popup"] or t["detected_s"] is not None)
    for p in threats:
        ring = np.asarray(p.geometry.exterior.coords)
        t = data["threats"][int(p.name.split()[-1])]
        xy = _km(ring[:, 1], ring[:, 0], sc.origin)
        assert np.hypot(*(xy - t["center_km"]).T) == pytest.approx(t["radius_km"], abs=1e-6)
    at_eta = {p.name.split()[0]: p.geometry for p in folders["positions at the ETA"].features}
    for spec in sc.uavs:
        line = tracks[spec.id]
        start = _km(line[0, 1], line[0, 0], sc.origin)[0]
        if plan != "final":
            assert start == pytest.approx(spec.start_km, abs=1e-6)
        where = _km(at_eta[spec.id].y, at_eta[spec.id].x, sc.origin)[0]
        # all arrive together at the ETA of the plan the route ends with
        assert where == pytest.approx(spec.target_km, abs=1e-3)


# -- heights over terrain ----------------------------------------------------------------

_HILL_KM = (4.0, 10.0)  # on UAV-1's way in the small scenario


def _write_dem(path, origin, ground=None, nodata_corner=False):
    """A GeoTIFF in lat/lon over the small scenario's region: 500 m, and an 800 m hill of
    2 km sigma at _HILL_KM (or ``ground`` everywhere)."""
    res = 0.0015
    west, north = origin.lon_deg - 0.05, origin.lat_deg + 0.25
    rows, cols = 240, 300
    lon = west + (np.arange(cols) + 0.5) * res
    lat = north - (np.arange(rows) + 0.5) * res
    glat, glon = np.meshgrid(lat, lon, indexing="ij")
    xy = geodesy.to_local_km(glat, glon, origin)
    z = (np.full((rows, cols), float(ground)) if ground is not None else
         500 + 800 * np.exp(-np.sum((xy - _HILL_KM) ** 2, axis=-1) / (2 * 2.0**2)))
    if nodata_corner:
        z[xy[..., 1] > 10] = -9999
    with rasterio.open(path, "w", driver="GTiff", height=rows, width=cols, count=1,
                       dtype="float32", crs="EPSG:4326", nodata=-9999,
                       transform=from_origin(west, north, res, res)) as ds:
        ds.write(z.astype("float32"), 1)
    return path


def _ground(path, lat, lon) -> np.ndarray:
    with rasterio.open(path) as ds:
        return np.array([v[0] for v in ds.sample(list(zip(lon, lat, strict=True)))], float)


@pytest.mark.parametrize("plan", PLANS)
def test_a_dem_raises_the_route_to_keep_its_clearance_above_the_ground(
    mission_data, plan, tmp_path
):
    origin = scenario_of(mission_data).origin
    dem = _write_dem(tmp_path / "dem.tif", origin)
    heights = export.Heights(100.0, Terrain.open(dem), clearance_m=150.0)
    missions = _wpl(tmp_path, mission_data, plan, heights)
    doc = export.geojson(mission_data, plan, heights)
    raised = False
    for spec in scenario_of(mission_data).uavs:
        items = missions[spec.id]
        home_m = _ground(dem, [items[0].x], [items[0].y])[0]
        plan_file = export.qgc_plan(mission_data, spec.id, plan, heights)
        assert plan_file["mission"]["plannedHomePosition"][2] == pytest.approx(home_m)
        pos = _positional(items)
        assert all(w.z >= 100.0 for w in pos)
        raised |= max(w.z for w in pos) > 200.0
        # the straight climb or descent between waypoints keeps the clearance (up to the
        # hill's rise within half a DEM cell, where a sample can miss the top cell)
        for a, b in zip(pos[:-1], pos[1:], strict=True):
            f = np.linspace(0, 1, 200)
            lat, lon = a.x + f * (b.x - a.x), a.y + f * (b.y - a.y)
            height = a.z + f * (b.z - a.z)
            assert np.all(home_m + height >= _ground(dem, lat, lon) + 150.0 - 10.0)
        # the trajectory flown (corner arcs cut inside the waypoints) too, at the GeoJSON's
        # heights
        traj = next(f for f in doc["features"] if f["properties"]["kind"] == "trajectory"
                    and f["properties"]["id"] == spec.id)
        lon, lat, h = np.asarray(traj["geometry"]["coordinates"]).T
        assert np.all(home_m + h >= _ground(dem, lat, lon) + 150.0 - 10.0)
    assert raised  # the hill mattered
    assert doc["properties"]["heights"]["dem"] == str(dem)


def test_over_flat_ground_the_dem_changes_nothing_but_the_home_altitude(
    mission_data, tmp_path
):
    origin = scenario_of(mission_data).origin
    dem = _write_dem(tmp_path / "flat.tif", origin, ground=432.0)
    flat = export.Heights(120.0, Terrain.open(dem))
    for uid in final_plans(mission_data):
        a = export.qgc_plan(mission_data, uid, heights=flat)
        b = export.qgc_plan(mission_data, uid, heights=export.Heights(120.0))
        assert a["mission"]["items"] == b["mission"]["items"]
        assert a["mission"]["plannedHomePosition"][2] == pytest.approx(432.0)
        assert b["mission"]["plannedHomePosition"][2] == 0.0


def test_a_dem_that_does_not_cover_the_route_is_refused(mission_data, tmp_path):
    origin = scenario_of(mission_data).origin
    dem = _write_dem(tmp_path / "holes.tif", origin, nodata_corner=True)
    with pytest.raises(ScenarioError, match=r"holes.tif: the DEM has no height at lat .*nodata"):
        export.export_files(mission_data, "wpl", tmp_path / "o",
                            heights=export.Heights(terrain=Terrain.open(dem)))


# -- the command -----------------------------------------------------------------------


def _one_line_error(res, words):
    assert res.exit_code == 2, res.output
    assert words in res.output, res.output
    assert len(res.output.strip().splitlines()) == 1 and "Traceback" not in res.output


def test_export_command_plans_heights_and_dem(files, mission_data, tmp_path):
    origin = scenario_of(mission_data).origin
    dem = _write_dem(tmp_path / "dem.tif", origin)
    mission = str(files / "mission.json")
    res = runner.invoke(app, ["export", mission, "-f", "wpl", "--out", str(tmp_path / "w"),
                              "--plan", "final", "--height-m", "250", "--dem", str(dem),
                              "--clearance-m", "60"])
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in (tmp_path / "w").iterdir()) == [
        "UAV-1.final.waypoints", "UAV-2.final.waypoints"]
    want = export.export_files(mission_data, "wpl", tmp_path / "w", plan="final",
                               heights=export.Heights(250.0, Terrain.open(dem), 60.0))
    for path, text in want.items():
        assert path.read_text() == text
    res = runner.invoke(app, ["export", mission, "-f", "geojson", "--out",
                              str(tmp_path / "p.geojson"), "--plan", "pre"])
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "p.geojson").read_text())["properties"]["plan"] == "pre"


def test_export_command_refuses_bad_plans_heights_and_dems(files, tmp_path, monkeypatch):
    result, mission = str(files / "result.json"), str(files / "mission.json")
    (tmp_path / "bad.tif").write_text("not a raster")
    out = str(tmp_path / "o")
    cases = [
        (["export", mission, "-f", "wpl", "-o", out, "--plan", "last"],
         "--plan: 'last' is not one of flown, final, pre"),
        (["export", result, "-f", "wpl", "-o", out, "--plan", "final"],
         "--plan final: " + result + " is a plan result"),
        (["export", result, "-f", "kml", "-o", out, "--plan", "pre"],
         "--plan pre: " + result + " is a plan result"),
        (["export", mission, "-f", "wpl", "-o", out, "--dem", str(tmp_path / "bad.tif")],
         "--dem: " + str(tmp_path / "bad.tif") + ": not a DEM rasterio can read"),
        (["export", mission, "-f", "wpl", "-o", out, "--dem", str(tmp_path / "none.tif")],
         "--dem: " + str(tmp_path / "none.tif") + ": not a DEM rasterio can read"),
        (["export", mission, "-f", "wpl", "-o", out, "--clearance-m", "50"],
         "--clearance-m: a clearance above the ground needs --dem"),
        (["export", mission, "-f", "csv", "-o", out, "--height-m", "50"],
         "--height-m: the csv export has no heights"),
        (["export", mission, "-f", "qgc-plan", "-o", out, "--height-m", "0"],
         "--height-m: 0 is outside (0, 20000] m"),
    ]
    for args, words in cases:
        _one_line_error(runner.invoke(app, args), words)
    far = _write_dem(tmp_path / "far.tif", Origin(lat_deg=10.0, lon_deg=10.0))
    _one_line_error(runner.invoke(app, ["export", mission, "-f", "geojson", "-o", out,
                                        "--dem", str(far)]),
                    "--dem: " + str(far) + ": the DEM does not cover the route at lat")
    monkeypatch.setitem(sys.modules, "rasterio", None)  # as if uavplan[terrain] were absent
    _one_line_error(runner.invoke(app, ["export", mission, "-f", "wpl", "-o", out, "--dem",
                                        str(far)]),
                    "--dem: reading a DEM needs rasterio, which is not installed: "
                    "pip install 'uavplan[terrain]'")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.tif", "far.tif"]


def test_the_paper_mission_exports_from_the_command_line(paper_mission, tmp_path):
    write_json(tmp_path / "mission.json", paper_mission)
    for fmt, out in (("wpl", "w"), ("qgc-plan", "q"), ("kml", "m.kml"),
                     ("geojson", "m.geojson"), ("csv", "m.csv")):
        res = runner.invoke(app, ["export", str(tmp_path / "mission.json"), "-f", fmt,
                                  "-o", str(tmp_path / out), "-q"])
        assert res.exit_code == 0 and res.output == "", res.output
    assert (tmp_path / "w" / "UAV-1.waypoints").read_text() == export.wpl_text(
        paper_mission, "UAV-1")


# -- fuzzed files --------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["result", "mission"])
@settings(max_examples=120, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_fuzzed_files_are_exported_in_every_format_and_plan_or_refused(kind, data):
    mutated = data.draw(mutation(real_result() if kind == "result" else real_mission()))
    plan = data.draw(st.sampled_from(PLANS))
    try:
        check_output(mutated, "f.json")
    except ScenarioError:
        return
    for fmt in export.FORMATS:
        try:
            export.export_files(mutated, fmt, "out", plan=plan)
        except ScenarioError as e:
            assert "\n" not in str(e)


def test_a_speed_profile_is_one_speed_change_per_stretch_at_its_waypoint(tmp_path):
    """A space-time plan's speed changes are waypoint-level events: each stretch of its
    ``speed_profile`` is one DO_CHANGE_SPEED, issued at the waypoint where it begins."""
    from uavplan.generate import crossing_scenario

    sc = crossing_scenario(3)
    data = plan_team(sc).to_dict()
    profiled = {u["id"]: u for u in data["uavs"] if u["speed_profile"]}
    assert profiled, "the case needs a UAV that changes speed"
    for uid, items in _wpl(tmp_path, data, "final").items():
        u = next(v for v in data["uavs"] if v["id"] == uid)
        stretches = u["speed_profile"] or [{"speed_mps": u["speed_mps"],
                                            "at_km": u["waypoints_km"][0]}]
        changes = [k for k, w in enumerate(items)
                   if w.command == export.MAV_CMD_DO_CHANGE_SPEED]
        assert [items[k].param2 for k in changes] == pytest.approx(
            [s["speed_mps"] for s in stretches], abs=1e-6)  # as the file writes them
        for k, s in zip(changes, stretches, strict=True):
            before = items[k - 1]  # the waypoint the stretch starts at
            assert before.command == export.MAV_CMD_NAV_WAYPOINT
            assert _km(before.x, before.y, sc.origin)[0] == pytest.approx(s["at_km"], abs=1e-6)
