"""What the command line shows: help, version, text printed as written, and one rule for
output paths (a folder is never replaced; an existing file only with --force)."""

from __future__ import annotations

import io
import json
import re
from importlib.metadata import version
from types import SimpleNamespace

import pytest
import yaml
from rich.console import Console
from typer.testing import CliRunner

from uavplan import cli
from uavplan.cli import app

runner = CliRunner()

COMMANDS = ["plan", "schema", "simulate", "demo", "plot", "animate", "report", "export",
            "sweep", "sweep-report", "bench", "scenarios", "import-geojson"]

SMALL = {
    "name": "small",
    "region": {"width_km": 12, "height_km": 12},
    "uavs": [{"id": "UAV-1", "start_km": [1, 1], "target_km": [10, 11],
              "speed_mps": [200, 300]}],
    "planner": {"ants": 4, "iterations": 2},
}


def _help(*args: str) -> str:
    result = runner.invoke(app, [*args, "--help"], env={"COLUMNS": "100"})
    assert result.exit_code == 0, result.output
    return result.output


def test_every_command_is_listed_and_its_help_names_no_developer_document():
    top = _help()
    for name in COMMANDS:
        assert re.search(rf"^  {re.escape(name)}\s", top, re.M), name
    for text in [top, *(_help(name) for name in COMMANDS)]:
        assert "SPEC" not in text and "§" not in text


@pytest.mark.parametrize("command", COMMANDS)
def test_flags_are_shown_as_flags_not_as_taking_a_value(command):
    text = _help(command)
    assert "<bool>" not in text and "BOOL" not in text
    flags = [line for line in text.splitlines()
             if re.match(r"\s+(-\w, )?--(force|quiet|svg|help|animation)\b", line)]
    assert any("--help" in line for line in flags)
    for line in flags:
        # the flag, then at least two spaces and its help: no value between
        assert re.match(r"\s+(-\w, )?--[a-z-]+( / --no-[a-z-]+)?\s{2,}\S", line), line


def test_version_is_the_installed_package_version():
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0
    assert result.output == f"uavplan {version('uavplan')}\n"


# -- text is printed as written ----------------------------------------------------------------


def test_bench_notes_keep_their_brackets_on_any_console():
    note = "aco-routing (no turn rule) skipped: pip install 'uavplan[bench]' to compare"
    result = SimpleNamespace(rows=[], notes=[note], targets=[
        SimpleNamespace(met=False, text="[bold]x[/bold] :smile: target")])
    buf = io.StringIO()
    cli.print_bench(result, Console(file=buf, width=120, markup=True, emoji=True))
    text = buf.getvalue()
    assert f"note: {note}" in text
    assert "NOT met: [bold]x[/bold] :smile: target" in text


def test_names_from_files_are_printed_as_written(tmp_path):
    data = {**SMALL, "name": "[red]alpha[/red] :rocket:",
            "threats": [{"center_km": [1, 1.5], "radius_km": 1}]}
    data["uavs"] = [{**data["uavs"][0], "id": "[b]one[/b]"}]
    src = tmp_path / "sc.yaml"
    src.write_text(yaml.safe_dump(data))
    result = runner.invoke(app, ["plan", str(src), "--out", str(tmp_path / "r.json")],
                           env={"COLUMNS": "150"})
    assert result.exit_code == 0, result.output
    assert "[red]alpha[/red] :rocket:" in result.stdout
    assert "[b]one[/b]" in result.stdout
    assert "warning: [b]one[/b] start_km [1.0, 1.0] is inside threat 0" in result.stderr


def test_an_error_naming_a_bracketed_key_keeps_it(tmp_path):
    src = tmp_path / "sc.yaml"
    src.write_text(yaml.safe_dump({**SMALL, "[bold]": 1}))
    result = runner.invoke(app, ["plan", str(src), "--out", str(tmp_path / "r.json")])
    assert result.exit_code == 2
    assert result.stderr == f"error: {src}: [bold]: unknown key\n"


# -- output paths ----------------------------------------------------------------------------


def _refused(result, words, out_existing=None):
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.output
    for word in words:
        assert word in lines[0], lines[0]
    return lines[0]


@pytest.fixture
def small_file(tmp_path):
    src = tmp_path / "small.yaml"
    src.write_text(yaml.safe_dump(SMALL))
    return src


@pytest.fixture
def geojson_file(tmp_path):
    def point(lon, lat, **props):
        return {"type": "Feature", "geometry": {"type": "Point", "coordinates": [lon, lat]},
                "properties": props}

    src = tmp_path / "m.geojson"
    src.write_text(json.dumps({"type": "FeatureCollection", "features": [
        point(8.0, 47.0, role="start", uav="A"), point(8.1, 47.1, role="target", uav="A")]}))
    return src


def test_a_folder_given_as_an_output_file_is_refused_with_or_without_force(
        tmp_path, small_file, geojson_file, files):
    folder = tmp_path / "taken.gif"  # a name animate accepts
    folder.mkdir()
    (folder / "mine.txt").write_text("mine")
    result_json, mission_json = str(files / "result.json"), str(files / "mission.json")
    cases = [
        ["plan", str(small_file), "--out", str(folder)],
        ["animate", mission_json, "--out", str(folder)],
        ["report", result_json, "--out", str(folder)],
        ["export", result_json, "-f", "geojson", "--out", str(folder)],
        ["export", result_json, "-f", "csv", "--out", str(folder)],
        ["import-geojson", str(geojson_file), "--out", str(folder)],
    ]
    for args in cases:
        for force in ([], ["--force"]):
            line = _refused(runner.invoke(app, [*args, *force]), [str(folder), "is a folder"])
            assert "--force" not in line
    for force in ([], ["--force"]):
        line = _refused(runner.invoke(app, ["bench", "--suite", "paper", "--json", str(folder),
                                            *force]), ["--json", "is a folder"])
        assert "--force" not in line
    assert (folder / "mine.txt").read_text() == "mine"


def test_a_folder_where_a_command_writes_one_of_its_files_is_refused(
        tmp_path, small_file, files):
    runs = tmp_path / "runs"
    (runs / "mission.json").mkdir(parents=True)
    for force in ([], ["--force"]):
        _refused(runner.invoke(app, ["simulate", str(small_file), "--out", str(runs), *force]),
                 ["mission.json", "is a folder"])
    demo = tmp_path / "demo"
    (demo / "report.html").mkdir(parents=True)
    _refused(runner.invoke(app, ["demo", "--out", str(demo)]), ["report.html", "is a folder"])
    assert not (demo / "mission.json").exists()
    figures = tmp_path / "figures"
    (figures / "battlefield.png").mkdir(parents=True)
    for force in ([], ["--force"]):
        _refused(runner.invoke(app, ["plot", str(files / "result.json"), "--out", str(figures),
                                     *force]), ["battlefield.png", "is a folder"])
    wpl = tmp_path / "wpl"
    (wpl / "UAV-1.waypoints").mkdir(parents=True)
    for force in ([], ["--force"]):
        _refused(runner.invoke(app, ["export", str(files / "result.json"), "-f", "wpl",
                                     "--out", str(wpl), *force]),
                 ["UAV-1.waypoints", "is a folder"])


def test_an_existing_output_file_is_replaced_only_with_force(tmp_path, small_file, files):
    out = tmp_path / "r.json"
    out.write_text("mine")
    line = _refused(runner.invoke(app, ["plan", str(small_file), "--out", str(out)]),
                    ["exists", "--force"])
    assert str(out) in line and out.read_text() == "mine"
    result = runner.invoke(app, ["plan", str(small_file), "--out", str(out), "--force", "-q"])
    assert result.exit_code == 0 and out.read_text().startswith("{")
    bench = tmp_path / "bench.json"
    bench.write_text("mine")
    _refused(runner.invoke(app, ["bench", "--suite", "paper", "--json", str(bench)]),
             ["--json", "exists", "--force"])
    assert bench.read_text() == "mine"


def test_a_sweep_offers_force_only_where_it_starts_over(tmp_path, small_file):
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(f"name: s\nscenario: {small_file.name}\nrun: plan\nseeds: 1\n")
    taken = tmp_path / "taken"
    taken.mkdir()
    (taken / "mine.txt").write_text("mine")
    a_file = tmp_path / "file.parquet"
    a_file.write_text("mine")
    for out in (taken, a_file):
        for force in ([], ["--force"]):
            line = _refused(runner.invoke(app, ["sweep", str(sweep), "--out", str(out),
                                                *force]), [str(out)])
            assert "--force" not in line
    assert (taken / "mine.txt").read_text() == "mine" and a_file.read_text() == "mine"
