"""Exports: GeoJSON, CSV and MAVLink missions (read back with pymavlink and pymap3d)."""

from __future__ import annotations

import copy
import csv
import io
import json

import numpy as np
import pymap3d
import pytest
from pymavlink import mavwp
from typer.testing import CliRunner

from uavplan import export, geodesy
from uavplan.cli import app
from uavplan.outputs import final_plans, scenario_of
from uavplan.scenario import Origin, ScenarioError
from uavplan.smoothing import merge_collinear

runner = CliRunner()

def _enu_km(lat, lon, alt, origin: Origin) -> np.ndarray:
    e, n, _ = pymap3d.geodetic2enu(np.asarray(lat), np.asarray(lon), np.asarray(alt),
                                   origin.lat_deg, origin.lon_deg, origin.alt_m)
    return np.column_stack([e, n]) / 1000.0


def test_kilometres_map_to_geodetic_and_back_at_the_origin_altitude():
    origin = Origin(lat_deg=-33.9, lon_deg=151.2, alt_m=120.0)
    xy = np.array([[0.0, 0.0], [60.0, 0.0], [0.0, 70.0], [60.0, 70.0], [12.3, 45.6]])
    lat, lon = geodesy.to_geodetic(xy, origin)
    assert lat[0] == pytest.approx(origin.lat_deg) and lon[0] == pytest.approx(origin.lon_deg)
    assert lat[2] > lat[0] and lon[1] > lon[0]  # north is +y, east is +x
    assert np.abs(_enu_km(lat, lon, origin.alt_m, origin) - xy).max() < 1e-6  # < 1 mm
    assert np.abs(geodesy.to_local_km(lat, lon, origin) - xy).max() < 1e-6
    _, _, h = pymap3d.enu2geodetic(xy[:, 0] * 1000, xy[:, 1] * 1000, 0.0, origin.lat_deg,
                                   origin.lon_deg, origin.alt_m)
    assert np.max(h - origin.alt_m) > 100  # the plane rises off the Earth: the fix matters


@pytest.mark.parametrize("which", ["result_data", "mission_data", "hand_mission_data"])
def test_final_wpl_missions_load_in_pymavlink_and_map_back_to_the_last_plan(
    which, request, tmp_path
):
    data = request.getfixturevalue(which)
    origin = scenario_of(data).origin
    written = export.export_files(data, "wpl", tmp_path, plan="final")
    finals = final_plans(data)
    assert sorted(p.name for p in written) == sorted(f"{uid}.final.waypoints" for uid in finals)
    for (_, u), (path, text) in zip(finals.values(), written.items(), strict=True):
        path.write_text(text)
        loader = mavwp.MAVWPLoader()
        n = loader.load(str(path))
        items = [loader.wp(i) for i in range(n)]
        sc = {v.id: v for v in scenario_of(data).uavs}[u["id"]]
        home = items[0]
        assert home.command == export.MAV_CMD_NAV_WAYPOINT and home.current == 1
        # home is the launch point, also for a plan that starts in mid-air
        assert _enu_km([home.x], [home.y], origin.alt_m, origin)[0] == pytest.approx(
            sc.start_km, abs=1e-6)
        assert home.z == 0 and home.frame == export.MAV_FRAME_GLOBAL_RELATIVE_ALT
        speed = [w for w in items if w.command == export.MAV_CMD_DO_CHANGE_SPEED]
        assert len(speed) == 1 and speed[0].seq == 2  # after the plan's first waypoint
        assert speed[0].param1 == 1 and speed[0].param2 == pytest.approx(u["speed_mps"], 1e-9)
        nav = [w for w in items[1:] if w.command == export.MAV_CMD_NAV_WAYPOINT]
        got = _enu_km([w.x for w in nav], [w.y for w in nav], origin.alt_m, origin)
        want = merge_collinear(u["corners_km"])
        assert got.shape == want.shape
        assert np.abs(got - want).max() * 1000 < 1.0  # metres
        # heights above home, at the default flight height
        assert all(w.z == 100.0 and w.frame == export.MAV_FRAME_GLOBAL_RELATIVE_ALT
                   for w in nav)
        assert got[-1] == pytest.approx(sc.target_km, abs=1e-6)  # exact ends included
        if which == "result_data":  # a replan starts where the UAV leaves its old path
            assert got[0] == pytest.approx(sc.start_km, abs=1e-6)
        assert len(nav) < len(u["waypoints_km"])  # corners only, not every mesh node


@pytest.mark.parametrize(("clockwise", "side"), [(None, 1.0), (False, 1.0), (True, -1.0)])
def test_holding_loops_become_one_loiter_turns_item(result_data, clockwise, side):
    data = copy.deepcopy(result_data)
    u = data["uavs"][0]
    u["hold"] = {"loops": 2, "radius_km": 1.5}
    if clockwise is not None:
        u["hold"]["clockwise"] = clockwise
    origin = scenario_of(data).origin
    lines = export.wpl_text(data, u["id"]).splitlines()[1:]
    rows = [ln.split("\t") for ln in lines]
    loiter = [r for r in rows if int(r[3]) == export.MAV_CMD_NAV_LOITER_TURNS]
    # home, the start (where the loops are flown), the speed, then the loops
    assert len(loiter) == 1 and int(loiter[0][0]) == 3
    turns, radius_m = float(loiter[0][4]), float(loiter[0][6])
    # MAVLink: a negative radius loiters counter-clockwise, as the smoother flies by default
    assert turns == 2 and radius_m == -side * 1500.0
    centre = _enu_km([float(loiter[0][8])], [float(loiter[0][9])], origin.alt_m, origin)[0]
    start, second = np.asarray(u["waypoints_km"][0]), np.asarray(u["waypoints_km"][1])
    assert np.hypot(*(centre - start)) == pytest.approx(1.5, abs=1e-6)
    leg, to_centre = second - start, centre - start
    assert np.sign(leg[0] * to_centre[1] - leg[1] * to_centre[0]) == side  # left or right


def test_qgc_plan_has_the_speed_item_and_the_same_waypoints(result_data, tmp_path):
    origin = scenario_of(result_data).origin
    written = export.export_files(result_data, "qgc-plan", tmp_path / "plans")
    for (_, u), text in zip(final_plans(result_data).values(), written.values(), strict=True):
        plan = json.loads(text)
        assert plan["fileType"] == "Plan" and plan["version"] == 1
        assert plan["geoFence"]["version"] == 2 and plan["rallyPoints"]["version"] == 2
        m = plan["mission"]
        assert m["version"] == 2 and m["cruiseSpeed"] == pytest.approx(u["speed_mps"])
        items = m["items"]
        assert [it["doJumpId"] for it in items] == list(range(1, len(items) + 1))
        assert all(it["type"] == "SimpleItem" and len(it["params"]) == 7 for it in items)
        assert items[1]["command"] == 178 and items[1]["params"][:2] == [1, u["speed_mps"]]
        wps = [it for it in items if it["command"] == 16]
        assert all(it["Altitude"] == 100.0 and it["AltitudeMode"] == 1 and it["frame"] == 3
                   for it in wps)  # relative to home
        got = _enu_km([it["params"][4] for it in wps], [it["params"][5] for it in wps],
                      origin.alt_m, origin)
        assert np.abs(got - merge_collinear(u["corners_km"])).max() * 1000 < 1.0
        home = m["plannedHomePosition"]  # AMSL, unknown without a DEM
        assert home == [wps[0]["params"][4], wps[0]["params"][5], 0.0]


@pytest.mark.parametrize("plan", ["flown", "final"])
def test_geojson_has_a_trajectory_per_uav_and_a_polygon_per_threat(mission_data, plan):
    gj = export.geojson(mission_data, plan)
    origin = scenario_of(mission_data).origin
    assert gj["type"] == "FeatureCollection" and gj["properties"]["plan"] == plan
    lines = [f for f in gj["features"] if f["properties"]["kind"] == "trajectory"]
    polys = [f for f in gj["features"] if f["geometry"]["type"] == "Polygon"]
    finals = final_plans(mission_data)
    starts = {u.id: u.start_km for u in scenario_of(mission_data).uavs}
    assert [f["properties"]["id"] for f in lines] == list(finals)
    for f, (plan_, u) in zip(lines, finals.values(), strict=True):
        p = f["properties"]
        assert p["speed_mps"] == u["speed_mps"] and p["eta_s"] == plan_["eta_s"]
        lon, lat, h = np.asarray(f["geometry"]["coordinates"]).T  # RFC 7946: [lon, lat]
        assert np.all(h == 100.0)  # height above home
        got = _enu_km(lat, lon, origin.alt_m, origin)
        if plan == "final":
            assert np.abs(got - np.asarray(u["smoothed_km"])).max() * 1000 < 1.0
        else:  # the pre-plan up to the replan, then the replan
            assert got[0] == pytest.approx(starts[p["id"]], abs=1e-6)
            assert [leg["plan"] for leg in p["legs"]] == [0, 1]
            assert np.abs(got[-len(u["smoothed_km"]):] - np.asarray(u["smoothed_km"])).max(
                ) * 1000 < 1.0
    assert len(polys) == len(mission_data["threats"])  # the pop-up was met: it is there
    for f in polys:
        ring = np.asarray(f["geometry"]["coordinates"][0])
        assert ring[0].tolist() == ring[-1].tolist()
        xy = _enu_km(ring[:, 1], ring[:, 0], origin.alt_m, origin)
        t = mission_data["threats"][f["properties"]["index"]]
        r = np.hypot(*(xy - t["center_km"]).T)
        assert r == pytest.approx(f["properties"]["radius_km"], abs=1e-6)
        area2 = np.sum(xy[:-1, 0] * xy[1:, 1] - xy[1:, 0] * xy[:-1, 1])
        assert area2 > 0  # counter-clockwise exterior ring
    assert polys[0]["properties"]["radius_km"] == 4.0  # after the update


def _csv_rows(text: str) -> list[dict]:
    return list(csv.DictReader(io.StringIO(text)))


def test_csv_of_a_mission_is_the_flown_track(mission_data):
    rows = _csv_rows(export.csv_text(mission_data))
    assert list(rows[0]) == list(export.CSV_COLUMNS)
    origin = scenario_of(mission_data).origin
    for u in mission_data["uavs"]:
        mine = [r for r in rows if r["uav"] == u["id"]]
        track = np.asarray(u["track"])
        assert len(mine) == len(track)
        got = np.array([[float(r[k]) for k in ("t_s", "x_km", "y_km", "speed_mps")]
                        for r in mine])
        assert np.abs(got - track).max() < 2e-3
        ll = np.array([[float(r["lat_deg"]), float(r["lon_deg"])] for r in mine])
        assert np.abs(_enu_km(ll[:, 0], ll[:, 1], origin.alt_m, origin)
                      - track[:, 1:3]).max() * 1000 < 1.0


def test_csv_of_a_result_samples_the_plan_in_time(result_data):
    rows = _csv_rows(export.csv_text(result_data))
    sc = scenario_of(result_data)
    for u, spec in zip(result_data["uavs"], sc.uavs, strict=True):
        mine = [r for r in rows if r["uav"] == u["id"]]
        t = np.array([float(r["t_s"]) for r in mine])
        assert t[0] == 0.0 and t[-1] == pytest.approx(result_data["eta_s"], abs=1e-3)
        assert np.allclose(np.diff(t)[:-1], sc.simulation.dt_s)
        assert {float(r["speed_mps"]) for r in mine} == {round(u["speed_mps"], 3)}
        xy = np.array([[float(r["x_km"]), float(r["y_km"])] for r in mine])
        assert xy[0] == pytest.approx(spec.start_km, abs=1e-4)
        assert xy[-1] == pytest.approx(spec.target_km, abs=1e-4)
        step = np.hypot(*np.diff(xy, axis=0).T)[:-1]
        assert step.max() <= u["speed_mps"] * sc.simulation.dt_s / 1000 + 1e-4


def test_a_uav_without_a_speed_cannot_be_exported_as_a_mission(result_data, tmp_path):
    data = copy.deepcopy(result_data)
    data["uavs"][1]["speed_mps"] = None
    for fmt in ("wpl", "qgc-plan", "csv"):
        with pytest.raises(ScenarioError, match="UAV-2"):
            export.export_files(data, fmt, tmp_path / "x")
    drawn = {f["properties"]["id"]: f for f in export.geojson(data)["features"]
             if f["properties"]["kind"] == "trajectory"}
    assert drawn["UAV-2"]["properties"]["speed_mps"] is None  # drawn, without heights
    assert len(drawn["UAV-2"]["geometry"]["coordinates"][0]) == 2


def test_uav_ids_become_safe_distinct_file_names():
    assert export._file_names(["a/b", "a b", "../x", "UAV-1"], ".plan") == [
        "a_b.plan", "a_b_2.plan", "x.plan", "UAV-1.plan"]


# -- the command -----------------------------------------------------------------------


def test_export_command_writes_each_format(tmp_path, files):
    mission = str(files / "mission.json")
    for fmt, out in (("geojson", "m.geojson"), ("csv", "m.csv"), ("kml", "m.kml"),
                     ("wpl", "wpl"), ("qgc-plan", "plans")):
        res = runner.invoke(app, ["export", mission, "--format", fmt, "--out",
                                  str(tmp_path / out)])
        assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "m.geojson").read_text())["type"] == "FeatureCollection"
    assert (tmp_path / "m.csv").read_text().startswith("uav,t_s,")
    assert sorted(p.name for p in (tmp_path / "wpl").iterdir()) == [
        "UAV-1.waypoints", "UAV-2.waypoints"]
    assert sorted(p.name for p in (tmp_path / "plans").iterdir()) == ["UAV-1.plan",
                                                                     "UAV-2.plan"]


def test_export_command_refuses_to_overwrite_without_force(tmp_path, files):
    result = str(files / "result.json")
    (tmp_path / "keep.csv").write_text("mine")
    (tmp_path / "wpl").mkdir()
    (tmp_path / "wpl" / "UAV-2.waypoints").write_text("mine")
    for fmt, out in (("csv", "keep.csv"), ("wpl", "wpl")):
        res = runner.invoke(app, ["export", result, "-f", fmt, "--out", str(tmp_path / out)])
        assert res.exit_code == 2 and "exists; pass --force" in res.output, res.output
    assert (tmp_path / "keep.csv").read_text() == "mine"
    assert sorted(p.name for p in (tmp_path / "wpl").iterdir()) == ["UAV-2.waypoints"]
    res = runner.invoke(app, ["export", result, "-f", "wpl", "--out", str(tmp_path / "wpl"),
                              "--force"])
    assert res.exit_code == 0 and len(list((tmp_path / "wpl").iterdir())) == 2
    assert (tmp_path / "wpl" / "UAV-2.waypoints").read_text().startswith("QGC WPL 110")


def test_export_command_rejects_bad_input_and_unknown_formats(tmp_path, files):
    (tmp_path / "scenario.json").write_text(json.dumps({"region": {}}))
    cases = [
        (["export", str(files / "result.json"), "-f", "kmz", "--out", str(tmp_path / "o")],
         "--format: 'kmz' is not one of geojson, csv, kml, wpl, qgc-plan"),
        (["export", str(tmp_path / "scenario.json"), "-f", "csv", "--out",
          str(tmp_path / "o")], "not a uavplan result or mission"),
        (["export", str(files / "result.json"), "-f", "csv", "--out",
          str(tmp_path / "no" / "o.csv")], "does not exist"),
    ]
    for args, words in cases:
        res = runner.invoke(app, args)
        assert res.exit_code == 2 and words in res.output, res.output
        assert len(res.output.strip().splitlines()) == 1 and "Traceback" not in res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scenario.json"]
