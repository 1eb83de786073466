"""`uavplan simulate` and `uavplan demo` end to end."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from uavplan.cli import app

runner = CliRunner()


def test_simulate_the_paper_mission_writes_mission_json_and_a_timeline(tmp_path):
    out = tmp_path / "run"
    result = runner.invoke(app, ["simulate", "scenarios/paper_three_uav.yaml", "--out", str(out)])
    assert result.exit_code == 0, result.output
    data = json.loads((out / "mission.json").read_text())
    kinds = [e["kind"] for e in data["events"]]
    assert kinds.count("detect") == 2 and kinds.count("replan") >= 2
    assert kinds.count("arrive") == 3
    for word in ("detect", "replan", "arrive", "arrival spread", "closest approach"):
        assert word in result.output
    assert data["arrival_spread_s"] <= data["scenario_data"]["simulation"]["dt_s"]


def test_simulate_does_not_overwrite_without_force(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "mission.json").write_text("mine")
    result = runner.invoke(app, ["simulate", "scenarios/paper_three_uav.yaml", "--out", str(out)])
    assert result.exit_code == 2
    assert "--force" in result.output
    assert (out / "mission.json").read_text() == "mine"


def test_simulate_rejects_a_bad_scenario_with_one_line(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("region: {width_km: 10, height_km: 10}\nuavs: []\n")
    result = runner.invoke(app, ["simulate", str(bad), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    assert "uavs" in result.output
    assert "Traceback" not in result.output
    assert not (tmp_path / "o").exists()
