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


def test_demo_shows_each_plans_warnings_on_stderr_and_in_the_timeline(tmp_path, monkeypatch):
    import io

    from rich.console import Console

    from uavplan import cli

    table = io.StringIO()
    monkeypatch.setattr(cli, "out", Console(file=table, width=250, markup=False))
    result = runner.invoke(app, ["demo", "--out", str(tmp_path / "demo")])
    assert result.exit_code == 0, result.output
    data = json.loads((tmp_path / "demo" / "mission.json").read_text())
    note = "no common arrival window: UAV-1, UAV-2 fly holding loops"
    assert note in data["plans"][1]["notes"]
    warnings = [line for line in result.stderr.splitlines() if line.startswith("warning: ")]
    assert f"warning: replan 1: {note}" in warnings
    # one line per note of every plan, and nothing else
    told = sum(len(p["notes"]) + (p["status"] != "ok") for p in data["plans"])
    assert len(warnings) == told
    rows = [line for line in table.getvalue().splitlines() if line.startswith("│")]
    replan = next(k for k, row in enumerate(rows) if "│ replan " in row)
    after = rows[replan + 1:replan + 1 + len(data["plans"][1]["notes"])]
    assert "│ warning " in after[0] and f"replan 1: {note}" in after[0]
    assert all("│ warning " in row for row in after)
    html = (tmp_path / "demo" / "report.html").read_text()
    assert f"replan 1: {note}" in html.split("Event timeline")[1]
    assert html.index("Warnings (") < html.index("<h2>Scenario</h2>")
