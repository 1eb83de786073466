"""`uavplan import-geojson`: a GeoJSON FeatureCollection becomes a scenario file."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from uavplan.cli import app
from uavplan.geodesy import to_local_km
from uavplan.geojson_import import DEFAULT_SPEEDS_MPS, margin_km, scenario_from_geojson
from uavplan.scenario import Origin, ScenarioError, load_scenario, parse_scenario

runner = CliRunner()


def point(lon, lat, **props):
    return {"type": "Feature", "geometry": {"type": "Point", "coordinates": [lon, lat]},
            "properties": props}


SQUARE = [[8.32, 47.10], [8.38, 47.10], [8.38, 47.15], [8.32, 47.15], [8.32, 47.10]]

LAKE = {"type": "FeatureCollection", "features": [
    point(8.10, 47.05, role="start", uav="A", speed_mps=[150, 250], name="ignored"),
    point(8.40, 47.40, role="target", uav="A"),
    point(8.45, 47.38, role="target", uav="B"),
    point(8.20, 47.05, role="start", uav="B", min_turn_radius_km=0.8),
    point(8.25, 47.20, role="threat", radius_km=4, grade=2),
    {"type": "Feature", "geometry": {"type": "Polygon", "coordinates": [SQUARE]},
     "properties": {"role": "threat", "popup": True, "appears_at_s": 20}},
]}


def _import(tmp_path, data, *extra):
    src = tmp_path / "lake.geojson"
    src.write_text(json.dumps(data))
    out = tmp_path / "scenario.yaml"
    return runner.invoke(app, ["import-geojson", str(src), "--out", str(out), *extra]), out


def test_a_feature_collection_becomes_a_scenario_that_plans(tmp_path):
    result, out = _import(tmp_path, LAKE)
    assert result.exit_code == 0, result.output
    assert f"wrote {out}" in result.stdout
    tree = yaml.safe_load(out.read_text())
    assert tree["name"] == "lake"  # the file's name, as the collection gives none
    a, b = tree["uavs"]
    assert a == {"id": "A", "start_latlon": [47.05, 8.10], "target_latlon": [47.40, 8.40],
                 "speed_mps": [150, 250]}
    assert b["start_latlon"] == [47.05, 8.20] and b["min_turn_radius_km"] == 0.8
    assert b["speed_mps"] == list(DEFAULT_SPEEDS_MPS)
    assert tree["threats"] == [{"center_latlon": [47.20, 8.25], "radius_km": 4, "grade": 2}]
    assert tree["popup_threats"][0]["appears_at_s"] == 20
    assert "start_km" not in out.read_text()
    # the file loads as written and plans
    sc = load_scenario(out)
    assert sc == parse_scenario(tree)
    planned = runner.invoke(app, ["plan", str(out), "--out", str(tmp_path / "r.json"), "-q"])
    assert planned.exit_code == 0, planned.output
    assert json.loads((tmp_path / "r.json").read_text())["eta_s"] > 0


def test_the_origin_is_the_south_west_corner_less_a_margin_and_the_region_covers_all(tmp_path):
    tree = scenario_from_geojson(copy.deepcopy(LAKE))
    sc = parse_scenario(tree)
    pts = np.array([p for u in sc.uavs for p in (u.start_km, u.target_km)])
    circles = [(t.center_km, t.radius_km) for t in sc.all_threats()]
    lo = np.min([*pts, *(np.subtract(c, r) for c, r in circles)], axis=0)
    hi = np.max([*pts, *(np.add(c, r) for c, r in circles)], axis=0)
    m = margin_km(max(hi - lo))
    assert m == 2.0
    assert lo == pytest.approx([m, m], abs=1e-3)  # the south and west sides, km as placed
    w, h = sc.region.width_km, sc.region.height_km
    assert hi[0] + m <= w < hi[0] + m + 1 and hi[1] + m <= h < hi[1] + m + 1
    assert w == int(w) and h == int(h)  # whole mesh steps
    # the km are the points' local km at that origin
    lon, lat = 8.45, 47.38
    assert sc.uavs[1].target_km == pytest.approx(tuple(to_local_km(lat, lon, sc.origin)),
                                                 abs=1e-9)


def test_a_polygon_threat_becomes_its_smallest_enclosing_circle():
    sc = parse_scenario(scenario_from_geojson(copy.deepcopy(LAKE)))
    popup = sc.popup_threats[0]
    corners = to_local_km(np.array(SQUARE)[:, 1], np.array(SQUARE)[:, 0], sc.origin)
    d = np.hypot(*(corners - popup.center_km).T)
    assert d.max() <= popup.radius_km <= d.max() + 2e-6  # rounded up to a millimetre
    # smallest: no circle is smaller than half the longest chord, and it is about that
    chord = max(math.dist(p, q) for p in corners for q in corners)
    assert chord / 2 <= popup.radius_km <= chord / 2 + 1e-4
    assert (d > popup.radius_km - 2e-6).sum() >= 2  # at least two corners on the circle


def test_the_collections_properties_give_name_origin_and_region():
    data = copy.deepcopy(LAKE)
    data["properties"] = {"name": "over the lake", "origin": {"lat_deg": 47.0, "lon_deg": 8.0},
                          "region": {"width_km": 60, "height_km": 50, "spacing_km": 0.5}}
    tree = scenario_from_geojson(data)
    assert tree["name"] == "over the lake"
    assert tree["origin"] == {"lat_deg": 47.0, "lon_deg": 8.0, "alt_m": 1000.0}
    assert tree["region"] == {"width_km": 60, "height_km": 50, "spacing_km": 0.5}
    data["properties"] = {"region": {"spacing_km": 2.0}}
    region = scenario_from_geojson(data)["region"]
    assert region["spacing_km"] == 2.0 and region["width_km"] % 2.0 == 0


def _features(*changes):
    data = copy.deepcopy(LAKE)
    for fn in changes:
        fn(data)
    return data


def _props(k, **props):
    return lambda d: d["features"][k]["properties"].update(props)


BAD = [
    ({"type": "Feature", "geometry": None, "properties": {}}, "not a GeoJSON FeatureCollection"),
    ([1, 2], "not a GeoJSON FeatureCollection"),
    ({"type": "FeatureCollection", "features": []}, "no features"),
    (_features(_props(4, role="radar")), "features[4].properties.role: 'radar' is not start"),
    (_features(lambda d: d["features"][4]["properties"].pop("role")),
     "features[4].properties.role: missing"),
    (_features(lambda d: d["features"].pop(2)), "UAV 'B' has no target"),
    (_features(lambda d: d["features"].pop(3)), "UAV 'B' has no start"),
    (_features(lambda d: d["features"][4]["properties"].pop("radius_km")),
     "features[4].properties: a Point threat needs radius_km"),
    (_features(_props(5, radius_km=3)), "features[5].properties: a Polygon threat's radius"),
    (_features(_props(4, radius_km=-1)), "features[4].properties.radius_km: Input should be "
                                         "greater than 0"),
    (_features(_props(0, speed_mps=[300])), "features[0].properties.speed_mps"),
    (_features(lambda d: d["features"].append(point(8.3, 47.3, role="start", uav="A"))),
     "features[6]: UAV 'A' has a second start (features[0])"),
    (_features(lambda d: d["features"][1]["geometry"].update(coordinates=[8.4, 97.0])),
     "features[1].geometry: coordinates must be [lon, lat]"),
    (_features(lambda d: d["features"][1].update(geometry={"type": "Polygon",
                                                           "coordinates": [SQUARE]})),
     "features[1].geometry: a target is a Point, not a Polygon"),
    (_features(lambda d: d["features"][1].update(geometry={"type": "Point"})),
     "features[1].geometry: not a valid GeoJSON geometry"),
    (_features(lambda d: d.update(properties={"nmae": "x"})),
     "properties.nmae: unknown key; did you mean 'name'?"),
    (_features(lambda d: d.update(properties={"region": {"width_km": 5, "height_km": 5}})),
     "as a scenario: uavs[0].target_latlon"),
]


@pytest.mark.parametrize(("data", "words"), BAD, ids=[b[1][:40] for b in BAD])
def test_bad_geojson_is_one_line_and_no_file(tmp_path, data, words):
    result, out = _import(tmp_path, data)
    assert result.exit_code == 2, result.output
    lines = result.stderr.splitlines()
    assert "Traceback" not in result.output
    # a scenario that does not validate tells every problem, as a scenario file does
    assert len(lines) == 1 or words.startswith("as a scenario"), result.output
    assert all(line.startswith(f"error: {tmp_path / 'lake.geojson'}: ") for line in lines)
    assert words in lines[0], lines[0]
    assert not out.exists()
    with pytest.raises(ScenarioError):
        scenario_from_geojson(data)


def test_not_json_is_one_line_naming_the_place(tmp_path):
    src = tmp_path / "lake.geojson"
    src.write_text('{"type": "FeatureCollection",\n "features": [}\n')
    result = runner.invoke(app, ["import-geojson", str(src), "--out", str(tmp_path / "s.yaml")])
    assert result.exit_code == 2
    assert "not valid JSON at line 2, column 15" in result.stderr


def test_an_existing_scenario_is_replaced_only_with_force(tmp_path):
    out = tmp_path / "scenario.yaml"
    out.write_text("mine")
    result, _ = _import(tmp_path, LAKE)
    assert result.exit_code == 2 and "--force" in result.stderr and out.read_text() == "mine"
    result, _ = _import(tmp_path, LAKE, "--force", "--quiet")
    assert result.exit_code == 0 and result.output == ""
    assert load_scenario(out).name == "lake"


def test_a_start_inside_a_threat_is_written_with_a_warning(tmp_path):
    data = _features(lambda d: d["features"][4]["geometry"].update(coordinates=[8.1, 47.05]))
    result, out = _import(tmp_path, data)
    assert result.exit_code == 0
    assert result.stderr.startswith("warning: A start_km ") and "inside threat 0" in result.stderr
    assert isinstance(Origin(**yaml.safe_load(out.read_text())["origin"]), Origin)
