"""`uavplan plan` end to end, and its answers to bad input (one line, exit status 2)."""

from __future__ import annotations

import copy
import json
import math
import shutil
import subprocess

import pytest
import yaml
from conftest import REPO, paper_scenario_file
from typer.testing import CliRunner

from uavplan.cli import app

runner = CliRunner()

SPEEDS = (200.0, 300.0)


def _polyline_km(points):
    return sum(math.dist(p, q) for p, q in zip(points[:-1], points[1:], strict=True))


def test_plan_the_paper_scenario_end_to_end(tmp_path):
    out = tmp_path / "result.json"
    scenario = "scenarios/paper_three_uav.yaml"
    cwd = REPO if (REPO / scenario).exists() else tmp_path
    if cwd is tmp_path:  # run the same command on the packaged copy
        (tmp_path / "scenarios").mkdir()
        shutil.copy(paper_scenario_file(), tmp_path / scenario)
    proc = subprocess.run(["uavplan", "plan", scenario, "--out", str(out)], cwd=cwd,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    data = json.loads(out.read_text())
    sc = yaml.safe_load((cwd / scenario).read_text())

    assert data["scenario"] == "paper-three-uav"
    assert isinstance(data["planner"], str) and data["seed"] == 1
    eta = data["eta_s"]
    assert isinstance(eta, float) and eta > 0
    assert [u["id"] for u in data["uavs"]] == ["UAV-1", "UAV-2", "UAV-3"]
    for u, spec in zip(data["uavs"], sc["uavs"], strict=True):
        wp = u["waypoints_km"]
        assert wp[0] == pytest.approx(spec["start_km"]) and wp[-1] == pytest.approx(
            spec["target_km"])
        assert u["length_km"] == pytest.approx(_polyline_km(wp))
        assert SPEEDS[0] - 1e-9 <= u["speed_mps"] <= SPEEDS[1] + 1e-9
        assert u["arrival_s"] == pytest.approx(eta)
        assert u["speed_mps"] * eta == pytest.approx(u["flown_length_km"] * 1000.0, rel=1e-6)
        cost = u["cost"]
        assert cost["fuel"] == pytest.approx(u["length_km"])
        assert cost["total"] == pytest.approx(0.75 * cost["threat"] + 0.25 * cost["fuel"])
        assert 1 <= len(u["candidates"])
        for c in u["candidates"]:
            assert c["length_km"] == pytest.approx(_polyline_km(c["waypoints_km"]))
            assert isinstance(c["cost"], float)
        smoothed = u["smoothed_km"]
        assert smoothed[0] == pytest.approx(wp[0]) and smoothed[-1] == pytest.approx(wp[-1])
        assert _polyline_km(smoothed) == pytest.approx(u["flown_length_km"], rel=1e-3)
        # None: a straight trajectory (shortcuts can take a whole path straight)
        assert u["min_turn_radius_km"] is None or u["min_turn_radius_km"] >= 0.5 - 1e-9
        assert len(data["convergence"][u["id"]]) == sc["planner"]["iterations"]
    conflicts = data["conflicts"]
    assert conflicts["shared_nodes"] == 0
    assert isinstance(conflicts["crossings"], int)
    assert conflicts["min_separation_km"] > 0
    assert data["timing"]["plan_s"] > 0


# -- bad input ---------------------------------------------------------------------------------

BASE = {
    "name": "small",
    "region": {"width_km": 12, "height_km": 12, "spacing_km": 1.0},
    "cost": {"threat_weight": 0.75},
    "threats": [{"center_km": [6, 6], "radius_km": 2, "grade": 1.5}],
    "popup_threats": [{"center_km": [3, 8], "radius_km": 1.5, "grade": 2, "appears_at_s": 5}],
    "uavs": [
        {"id": "UAV-1", "start_km": [1, 1], "target_km": [10, 11], "speed_mps": [200, 300]},
        {"id": "UAV-2", "start_km": [4, 1], "target_km": [11, 10], "speed_mps": [200, 300]},
    ],
    "planner": {"ants": 8, "iterations": 4},
    "simulation": {"dt_s": 1.0, "sensor_range_km": 3},
}

NAN, INF = float("nan"), float("inf")

#: (what, where, value, words the message must contain)
BAD_VALUES = [
    ("unknown key", (), ("colour", "red"), ["colour"]),
    ("unknown key", ("region",), ("depth_km", 3), ["region.depth_km"]),
    ("unknown key", ("uavs", 0), ("altitude_m", 3), ["uavs[0].altitude_m"]),
    ("start outside", ("uavs", 0, "start_km"), [13, 1], ["uavs[0].start_km", "13"]),
    ("target outside", ("uavs", 1, "target_km"), [5, -1], ["uavs[1].target_km", "-1"]),
    ("start = target", ("uavs", 0, "target_km"), [1, 1], ["uavs[0]", "start_km", "[1"]),
    ("min > max", ("uavs", 0, "speed_mps"), [300, 200], ["uavs[0].speed_mps", "300"]),
    ("zero speed", ("uavs", 0, "speed_mps"), [0, 300], ["speed_mps", "0"]),
    ("negative speed", ("uavs", 1, "speed_mps"), [200, -5], ["speed_mps", "-5"]),
    ("negative radius", ("threats", 0, "radius_km"), -1, ["threats[0].radius_km", "-1"]),
    ("zero radius", ("popup_threats", 0, "radius_km"), 0, ["popup_threats[0].radius_km", "0"]),
    ("zero turn radius", ("uavs", 0, "min_turn_radius_km"), 0,
     ["uavs[0].min_turn_radius_km", "0"]),
    ("zero spacing", ("region", "spacing_km"), 0, ["region.spacing_km", "0"]),
    ("negative spacing", ("region", "spacing_km"), -0.5, ["region.spacing_km", "-0.5"]),
    ("nan", ("region", "width_km"), NAN, ["region.width_km", "nan"]),
    ("inf", ("region", "height_km"), INF, ["region.height_km", "inf"]),
    ("nan", ("threats", 0, "center_km"), [NAN, 3], ["threats[0].center_km", "nan"]),
    ("inf", ("threats", 0, "grade"), INF, ["threats[0].grade", "inf"]),
    ("nan", ("popup_threats", 0, "appears_at_s"), NAN, ["appears_at_s", "nan"]),
    ("nan", ("uavs", 0, "start_km"), [1, NAN], ["uavs[0].start_km", "nan"]),
    ("inf", ("uavs", 1, "speed_mps"), [200, INF], ["uavs[1].speed_mps", "inf"]),
    ("nan", ("cost", "threat_weight"), NAN, ["cost.threat_weight", "nan"]),
    ("nan", ("planner", "alpha"), NAN, ["planner.alpha", "nan"]),
    ("inf", ("planner", "q"), INF, ["planner.q", "inf"]),
    ("nan", ("planner", "rho"), NAN, ["planner.rho", "nan"]),
    ("nan", ("simulation", "dt_s"), NAN, ["simulation.dt_s", "nan"]),
    ("turn 30", ("planner", "max_turn_deg"), 30, ["planner.max_turn_deg", "30"]),
    ("turn 60", ("planner", "max_turn_deg"), 60, ["planner.max_turn_deg", "60"]),
    ("turn 0", ("planner", "max_turn_deg"), 0, ["planner.max_turn_deg", "0"]),
    ("turn 225", ("planner", "max_turn_deg"), 225, ["planner.max_turn_deg", "225"]),
    ("turn -45", ("planner", "max_turn_deg"), -45, ["planner.max_turn_deg", "-45"]),
    ("ants 0", ("planner", "ants"), 0, ["planner.ants", "0"]),
    ("iterations 0", ("planner", "iterations"), 0, ["planner.iterations", "0"]),
    ("candidates 0", ("planner", "candidates"), 0, ["planner.candidates", "0"]),
    ("ants -3", ("planner", "ants"), -3, ["planner.ants", "-3"]),
    ("tau_min = tau_max", ("planner",), {"tau_min": 10, "tau_max": 10}, ["tau_min", "10"]),
    ("tau_min > tau_max", ("planner",), {"tau_min": 5, "tau_max": 2}, ["tau_min", "5"]),
    ("rho 0", ("planner", "rho"), 0, ["planner.rho", "0"]),
    ("rho 1", ("planner", "rho"), 1, ["planner.rho", "1"]),
    ("rho 1.5", ("planner", "rho"), 1.5, ["planner.rho", "1.5"]),
    ("rho < 0", ("planner", "rho"), -0.2, ["planner.rho", "-0.2"]),
    ("duplicate id", ("uavs", 1, "id"), "UAV-1", ["uavs[1].id", "UAV-1", "duplicate"]),
]


def _mutated(where, value):
    data = copy.deepcopy(BASE)
    node = data
    for key in where[:-1]:
        node = node[key]
    if not where:
        data[value[0]] = value[1]
    elif isinstance(value, tuple):  # a new key
        node[where[-1]][value[0]] = value[1]
    elif isinstance(value, dict):  # several keys at once
        node[where[-1]].update(value)
    else:
        node[where[-1]] = value
    return data


def plan_cli(args, tmp_path):
    out = tmp_path / "result.json"
    return runner.invoke(app, ["plan", *map(str, args), "--out", str(out)]), out


def assert_rejected(result, out, words):
    assert result.exit_code == 2, result.output
    assert isinstance(result.exception, SystemExit)  # no other exception escaped
    assert "Traceback" not in result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    for word in words:
        assert word.lower() in lines[0].lower(), f"{word!r} not in {lines[0]!r}"
    assert not out.exists()


@pytest.mark.parametrize(("what", "where", "value", "words"), BAD_VALUES,
                         ids=[f"{b[0]}-{'.'.join(map(str, b[1]))}" for b in BAD_VALUES])
@pytest.mark.parametrize("fmt", ["yaml", "json"])
def test_bad_value_is_one_line_naming_field_and_value(tmp_path, what, where, value, words,
                                                      fmt):
    data = _mutated(where, value)
    path = tmp_path / f"bad.{fmt}"
    # NaN and Infinity: YAML .nan/.inf, JSON's usual NaN/Infinity tokens
    path.write_text(yaml.safe_dump(data) if fmt == "yaml" else json.dumps(data))
    result, out = plan_cli([path], tmp_path)
    assert_rejected(result, out, words)


def test_the_base_scenario_is_valid(tmp_path):
    """The bad cases above differ from a scenario that plans fine."""
    path = tmp_path / "ok.yaml"
    path.write_text(yaml.safe_dump(BASE))
    result, out = plan_cli([path], tmp_path)
    assert result.exit_code == 0, result.output
    assert out.exists()
    assert result.stderr == ""


def test_missing_file(tmp_path):
    result, out = plan_cli([tmp_path / "nowhere.yaml"], tmp_path)
    assert_rejected(result, out, ["nowhere.yaml"])


@pytest.mark.parametrize("content", [b"\xff\xfe\x00bad", None])
def test_unreadable_file(tmp_path, content):
    path = tmp_path / "scenario.yaml"
    if content is None:
        path.mkdir()  # a folder where a file should be
    else:
        path.write_bytes(content)
    result, out = plan_cli([path], tmp_path)
    assert_rejected(result, out, ["scenario.yaml"])


@pytest.mark.parametrize("text", ["region: {width_km: 10\n", "uavs: [\n  - id: a\n", "\t- x"])
def test_bad_yaml(tmp_path, text):
    path = tmp_path / "broken.yaml"
    path.write_text(text)
    result, out = plan_cli([path], tmp_path)
    assert_rejected(result, out, ["broken.yaml", "yaml"])


def test_bad_json(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{"region": {"width_km": 10,}')
    result, out = plan_cli([path], tmp_path)
    assert_rejected(result, out, ["broken.json", "json"])


def test_not_a_mapping(tmp_path):
    path = tmp_path / "list.yaml"
    path.write_text("- 1\n- 2\n")
    result, out = plan_cli([path], tmp_path)
    assert_rejected(result, out, ["list.yaml", "mapping"])


@pytest.mark.parametrize(("option", "value"), [("--seed", "-1"), ("--algorithm", "magic"),
                                               ("--time-limit", "0"), ("--threads", "0")])
def test_bad_option_value(tmp_path, option, value):
    path = tmp_path / "ok.yaml"
    path.write_text(yaml.safe_dump(BASE))
    result, out = plan_cli([path, option, value], tmp_path)
    assert_rejected(result, out, [option, value])


def test_start_inside_a_threat_is_allowed_with_a_warning(tmp_path):
    data = _mutated(("uavs", 0, "start_km"), [6, 5])  # 1 km from the centre of threat 0
    path = tmp_path / "inside.yaml"
    path.write_text(yaml.safe_dump(data))
    result, out = plan_cli([path], tmp_path)
    assert result.exit_code == 0, result.output
    assert "warning" in result.stderr and "UAV-1" in result.stderr
    assert "inside" in result.stderr
    assert json.loads(out.read_text())["uavs"][0]["waypoints_km"][0] == [6, 5]


def test_existing_output_needs_force(tmp_path):
    path = tmp_path / "ok.yaml"
    path.write_text(yaml.safe_dump(BASE))
    out = tmp_path / "result.json"
    out.write_text("keep me")
    result = runner.invoke(app, ["plan", str(path), "--out", str(out)])
    assert result.exit_code == 2
    assert "--force" in result.stderr and str(out) in result.stderr
    assert out.read_text() == "keep me"
    result = runner.invoke(app, ["plan", str(path), "--out", str(out), "--force"])
    assert result.exit_code == 0, result.output
    assert json.loads(out.read_text())["scenario"] == "small"


def test_bad_input_in_a_real_process_prints_one_line(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(_mutated(("planner", "rho"), 1.5)))
    out = tmp_path / "result.json"
    proc = subprocess.run(["uavplan", "plan", str(path), "--out", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert len(proc.stderr.strip().splitlines()) == 1
    assert "planner.rho" in proc.stderr and "1.5" in proc.stderr
    assert not out.exists()


# -- warnings ------------------------------------------------------------------------------

#: Two UAVs whose arrival windows do not meet: the near one flies holding loops.
UNEVEN = {
    "name": "uneven",
    "region": {"width_km": 12, "height_km": 12},
    "uavs": [
        {"id": "near", "start_km": [1, 1], "target_km": [4, 4], "speed_mps": [200, 220]},
        {"id": "far", "start_km": [1, 11], "target_km": [11, 1], "speed_mps": [200, 220]},
    ],
    "planner": {"ants": 8, "iterations": 4},
}


@pytest.mark.parametrize(("hold", "expected"), [
    (True, "warning: no common arrival window: near fly holding loops"),
    (False, "warning: status no_simultaneous_arrival: the UAVs cannot arrive together"),
])
def test_plan_prints_every_note_and_a_bad_status_as_a_warning(tmp_path, hold, expected):
    data = copy.deepcopy(UNEVEN)
    data["planner"]["hold"] = hold
    path = tmp_path / "uneven.yaml"
    path.write_text(yaml.safe_dump(data))
    result, out = plan_cli([path], tmp_path)
    assert result.exit_code == 0, result.output
    saved = json.loads(out.read_text())
    warnings = result.stderr.splitlines()
    assert any(line.startswith(expected) for line in warnings), warnings
    assert len(warnings) == len(saved["notes"]) + (saved["status"] != "ok")
    assert "warning" not in result.stdout  # the table stays on stdout, alone
    quiet = runner.invoke(app, ["plan", str(path), "--out", str(out), "--force", "-q"])
    assert quiet.exit_code == 0 and quiet.output == ""
