"""Scenario files as users write them: syntax errors with their place, every validation
error at once, suggestions for misspelt keys, and points given in lat/lon."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
import yaml
from conftest import paper_scenario_file
from typer.testing import CliRunner

from uavplan.cli import app
from uavplan.geodesy import to_geodetic, to_local_km
from uavplan.scenario import (
    LATLON_DECIMALS,
    MAX_ERRORS,
    Origin,
    Scenario,
    ScenarioError,
    parse_scenario,
    read_tree,
)

runner = CliRunner()

SMALL = {
    "name": "small",
    "region": {"width_km": 12, "height_km": 12, "spacing_km": 1.0},
    "threats": [{"center_km": [6, 6], "radius_km": 2, "grade": 1.5}],
    "popup_threats": [{"center_km": [3, 8], "radius_km": 1.5, "grade": 2, "appears_at_s": 5}],
    "uavs": [
        {"id": "UAV-1", "start_km": [1, 1], "target_km": [10, 11], "speed_mps": [200, 300]},
        {"id": "UAV-2", "start_km": [4, 1], "target_km": [11, 10], "speed_mps": [200, 300]},
    ],
    "planner": {"ants": 8, "iterations": 4},
}


def _errors(data) -> list[str]:
    with pytest.raises(ScenarioError) as err:
        parse_scenario(data, "sc.yaml")
    return str(err.value).split("\n")


def _plan(tmp_path, text: str, name: str = "sc.yaml"):
    src = tmp_path / name
    src.write_text(text)
    out = tmp_path / "result.json"
    return runner.invoke(app, ["plan", str(src), "--out", str(out)]), out


# -- syntax errors -------------------------------------------------------------------------


@pytest.mark.parametrize(("text", "line", "column"), [
    ("name: x\nregion: {width_km: 10, height_km: 10}\nuavs:\n  - id: [a\n  - id: b\n", 5, 7),
    ("name: x\n\tregion: 1\n", 2, 1),
    ("a: b: c\n", 1, 5),
])
def test_a_yaml_syntax_error_names_its_line_and_column(tmp_path, text, line, column):
    result, out = _plan(tmp_path, text)
    assert result.exit_code == 2 and not out.exists()
    lines = result.stderr.splitlines()
    assert len(lines) == 1
    assert f"sc.yaml: not valid YAML at line {line}, column {column}: " in lines[0], lines[0]


def test_a_json_syntax_error_names_its_line_and_column(tmp_path):
    result, out = _plan(tmp_path, '{\n  "name": "x",\n  "region": {"width_km": 10,}\n}\n',
                        "sc.json")
    assert result.exit_code == 2 and not out.exists()
    assert result.stderr.splitlines() == [
        "error: " + str(tmp_path / "sc.json") + ": not valid JSON at line 3, column 29: "
        "Expecting property name enclosed in double quotes"]


def test_the_reported_place_is_where_the_parser_stopped(tmp_path):
    path = tmp_path / "sc.yaml"
    path.write_text("uavs:\n  - {id: a, start_km: [1, 2}\n")
    with pytest.raises(ScenarioError) as err:
        read_tree(path)
    text = str(err.value)
    line, column = (int(x) for x in text.split(" at line ")[1].split(":")[0].split(", column "))
    assert path.read_text().splitlines()[line - 1][column - 1] == "}"


# -- every validation error, one per line ------------------------------------------------


def test_every_error_of_a_scenario_is_shown_one_per_line(tmp_path):
    data = copy.deepcopy(SMALL)
    data["region"]["spacing_km"] = -1
    data["uavs"][0]["speed_mps"] = [300, 200]
    data["uavs"][1]["target_km"] = [30, 5]
    data["planner"]["rho"] = 2
    result, out = _plan(tmp_path, yaml.safe_dump(data))
    assert result.exit_code == 2 and not out.exists()
    assert "Traceback" not in result.output
    lines = result.stderr.splitlines()
    assert all(line.startswith(f"error: {tmp_path / 'sc.yaml'}: ") for line in lines)
    text = "\n".join(lines)
    for words in ("region.spacing_km", "uavs[0].speed_mps", "planner.rho"):
        assert words in text
    # the checks across fields (a point in the region) need valid fields: they come next
    assert len(lines) == 3
    data["region"]["spacing_km"], data["uavs"][0]["speed_mps"] = 1, [200, 300]
    del data["planner"]["rho"]
    assert _errors(data) == [
        "sc.yaml: uavs[1].target_km: [30.0, 5.0] is outside the region [0, 12] x [0, 12]"]


def test_checks_across_the_scenario_report_every_problem():
    data = copy.deepcopy(SMALL)
    data["uavs"][1]["id"] = "UAV-1"
    data["uavs"][0]["start_km"] = [-1, 1]
    data["threats"][0]["center_km"] = [40, 40]
    data["threat_updates"] = [{"threat": 7, "at_s": 1, "grade": 2}]
    lines = _errors(data)
    assert len(lines) == 4
    assert lines[0] == ("sc.yaml: uavs[0].start_km: [-1.0, 1.0] is outside the region "
                        "[0, 12] x [0, 12]")
    assert any("uavs[1].id: duplicate UAV id 'UAV-1'" in x for x in lines)
    assert any(x.startswith("sc.yaml: threats[0].center_km: [40.0, 40.0]") for x in lines)
    assert any("threat_updates[0].threat: 7 names no threat" in x for x in lines)


def test_a_single_error_keeps_the_one_line_form():
    data = copy.deepcopy(SMALL)
    data["planner"]["ants"] = 0
    assert _errors(data) == ["sc.yaml: planner.ants: Input should be greater than or equal to 1 "
                             "(got 0)"]


def test_at_most_ten_errors_are_shown_and_the_rest_counted(tmp_path):
    data = copy.deepcopy(SMALL)
    data["uavs"] = [{"id": f"U{k}", "start_km": [1, 1], "target_km": [2, 2],
                     "speed_mps": [0, 1]} for k in range(14)]
    lines = _errors(data)
    assert len(lines) == MAX_ERRORS + 1
    assert all(f"uavs[{k}].speed_mps[0]" in lines[k] for k in range(MAX_ERRORS))
    assert lines[-1] == "sc.yaml: and 4 more errors"
    result, out = _plan(tmp_path, yaml.safe_dump(data))
    assert result.exit_code == 2 and len(result.stderr.splitlines()) == MAX_ERRORS + 1


# -- unknown keys --------------------------------------------------------------------------


def test_a_misspelt_key_suggests_the_right_one_and_is_not_also_missing():
    data = copy.deepcopy(SMALL)
    data["uavs"][0]["strat_km"] = data["uavs"][0].pop("start_km")
    data["planner"]["itterations"] = 3
    assert _errors(data) == [
        "sc.yaml: uavs[0].strat_km: unknown key; did you mean 'start_km'?",
        "sc.yaml: planner.itterations: unknown key; did you mean 'iterations'?",
    ]


def test_an_unknown_key_far_from_every_field_gets_no_suggestion():
    data = copy.deepcopy(SMALL)
    data["region"]["zzz"] = 1
    assert _errors(data) == ["sc.yaml: region.zzz: unknown key"]


def test_a_missing_field_far_from_the_unknown_key_is_still_reported():
    data = copy.deepcopy(SMALL)
    del data["uavs"][1]["speed_mps"]
    data["uavs"][1]["colour"] = "red"
    lines = _errors(data)
    assert "sc.yaml: uavs[1].speed_mps: Field required" in lines
    assert any(x.startswith("sc.yaml: uavs[1].colour: unknown key") for x in lines)


# -- points in lat/lon ------------------------------------------------------------------------


def _in_latlon(data: dict) -> dict:
    """``data`` with every point given in lat/lon (computed by to_geodetic) instead of km."""
    data = copy.deepcopy(data)
    origin = Origin(**data.get("origin", {}))
    for group, names in (("uavs", ("start", "target")), ("threats", ("center",)),
                         ("popup_threats", ("center",))):
        for item in data.get(group, []):
            for name in names:
                lat, lon = to_geodetic(item.pop(f"{name}_km"), origin)
                item[f"{name}_latlon"] = [float(lat), float(lon)]
    return data


def test_the_km_round_trip_through_lat_lon_is_far_below_the_rounding():
    """Over a 1000 km region, to_local_km(to_geodetic(p)) is within 1e-10 km of p, so that
    rounding to 1e-9 km gives back points written with up to 9 decimals exactly."""
    rng = np.random.default_rng(5)
    for origin in (Origin(), Origin(lat_deg=-70, lon_deg=179.9, alt_m=-300),
                   Origin(lat_deg=0, lon_deg=0, alt_m=15_000)):
        xy = rng.uniform(0, 1000, (5000, 2))
        xy[:500] = np.round(xy[:500], 3)
        lat, lon = to_geodetic(xy, origin)
        back = to_local_km(lat, lon, origin)
        assert np.abs(back - xy).max() < 1e-10
        assert [[round(float(v), LATLON_DECIMALS) for v in p] for p in back[:500]] == \
            xy[:500].tolist()


def test_the_paper_scenario_in_lat_lon_plans_byte_for_byte_like_in_km(tmp_path):
    km = yaml.safe_load(paper_scenario_file().read_text())
    ll = _in_latlon(km)
    assert "start_km" not in ll["uavs"][0] and "center_km" not in ll["popup_threats"][0]
    texts = []
    for name, data in (("km", km), ("latlon", ll)):
        src = tmp_path / f"{name}.yaml"
        src.write_text(yaml.safe_dump(data))
        out = tmp_path / f"{name}.json"
        result = runner.invoke(app, ["plan", str(src), "--out", str(out), "-q"])
        assert result.exit_code == 0, result.output
        data = json.loads(out.read_text())
        del data["timing"]
        texts.append(json.dumps(data, indent=1))
    assert texts[0] == texts[1]
    assert json.loads(texts[0])["scenario_data"]["uavs"][0]["start_km"] == [6.0, 20.0]


def test_a_validated_scenario_holds_only_km():
    data = _in_latlon(SMALL)
    sc = parse_scenario(data)
    assert sc == parse_scenario(SMALL)
    assert sc.uavs[1].start_km == (4.0, 1.0) and sc.uavs[1].start_latlon is None
    dumped = sc.model_dump(mode="json")
    assert "start_latlon" not in dumped["uavs"][0] and "center_latlon" not in dumped["threats"][0]


def test_a_point_given_twice_or_not_at_all_is_an_error_naming_the_field():
    data = _in_latlon(SMALL)
    data["uavs"][0]["target_km"] = [10, 11]
    del data["popup_threats"][0]["center_latlon"]
    assert _errors(data) == [
        "sc.yaml: popup_threats[0].center_km: Field required (or give center_latlon)",
        "sc.yaml: uavs[0]: target_km and target_latlon are both given; give one",
    ]


def test_a_bad_lat_lon_names_the_lat_lon_field_and_nothing_else():
    data = _in_latlon(SMALL)
    data["uavs"][1]["start_latlon"] = [95, 8]
    data["threats"][0]["center_latlon"] = "north"
    lines = _errors(data)
    assert len(lines) == 2
    assert lines[0].startswith("sc.yaml: threats[0].center_latlon: ")
    assert lines[1] == ("sc.yaml: uavs[1].start_latlon[0]: Input should be less than or "
                        "equal to 90 (got 95)")


def test_a_lat_lon_outside_the_region_is_named_as_written(tmp_path):
    data = _in_latlon(SMALL)
    data["uavs"][0]["target_latlon"] = [46.99, 8.05]  # south of the origin
    data["popup_threats"][0]["center_latlon"] = [48.0, 8.0]
    result, out = _plan(tmp_path, yaml.safe_dump(data))
    assert result.exit_code == 2 and not out.exists()
    lines = result.stderr.splitlines()
    assert len(lines) == 2
    assert "uavs[0].target_latlon: [46.99, 8.05] is at [3.8" in lines[0]
    assert "outside the region [0, 12] x [0, 12]" in lines[0]
    assert "popup_threats[0].center_latlon: [48.0, 8.0] (at [0.0, 111.19" in lines[1]
    assert "does not reach the region" in lines[1]


def test_lat_lon_goes_through_the_scenarios_own_origin():
    data = copy.deepcopy(SMALL)
    data["origin"] = {"lat_deg": -33.9, "lon_deg": 151.2, "alt_m": 50}
    sc = parse_scenario(_in_latlon(data))
    assert sc.uavs[0].target_km == (10.0, 11.0) and sc.threats[0].center_km == (6.0, 6.0)
    bad = _in_latlon(data)
    bad["origin"]["lat_deg"] = 95  # nothing can be placed: the origin is the one error told
    assert _errors(bad) == [
        "sc.yaml: origin.lat_deg: Input should be less than or equal to 89 (got 95)"]


def test_the_json_schema_shows_the_lat_lon_fields():
    result = runner.invoke(app, ["schema"])
    assert result.exit_code == 0
    schema = json.loads(result.stdout)
    defs = schema["$defs"]
    for model, names in (("Uav", ("start", "target")), ("Threat", ("center",)),
                         ("PopupThreat", ("center",))):
        props = defs[model]["properties"]
        for name in names:
            assert f"{name}_latlon" in props and "lat_deg" in props[f"{name}_latlon"]["description"]
            assert f"{name}_km" not in defs[model].get("required", [])
            assert {"oneOf": [{"required": [f"{name}_km"]}, {"required": [f"{name}_latlon"]}]} \
                in defs[model]["allOf"]
    assert Scenario.model_json_schema() == schema
