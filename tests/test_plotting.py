"""Figures and the mission animation: which are drawn, that they are readable, the CLI."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
from matplotlib.colors import to_hex
from PIL import Image
from rich.console import Console
from samples import real_mission
from typer.testing import CliRunner

from uavplan import cli, plotting
from uavplan.cli import app

runner = CliRunner()

MAPS = ("battlefield", "popups", "replanned", "flown")


@pytest.fixture(scope="module")
def mission_figs():
    return plotting.figures(real_mission())


def test_a_result_gets_the_plan_figures_only(result_data):
    assert list(plotting.figures(result_data)) == ["battlefield", "convergence", "eta", "speed"]


def test_a_mission_gets_every_figure(mission_figs, hand_mission_data):
    assert tuple(mission_figs) == plotting.FIGURES
    assert tuple(plotting.figures(hand_mission_data)) == plotting.FIGURES


def _line_colors(fig) -> set[str]:
    return {to_hex(line.get_color()) for ax in fig.axes for line in ax.get_lines()}


def test_map_figures_have_units_equal_aspect_a_legend_and_one_colour_per_uav(
    mission_figs, mission_data
):
    colors = plotting.uav_colors(mission_data)
    assert len(set(colors.values())) == len(colors) == 2
    for name in MAPS:
        fig = mission_figs[name]
        ax = fig.axes[0]
        assert ax.get_aspect() == 1.0
        assert "[km]" in ax.get_xlabel() and "[km]" in ax.get_ylabel()
        texts = [t.get_text() for leg in fig.legends for t in leg.get_texts()]
        assert any(t.startswith("UAV-1") for t in texts) and "target" in texts, (name, texts)
        assert set(colors.values()) <= _line_colors(fig), name
    assert set(colors.values()) <= _line_colors(mission_figs["speed"])
    assert set(colors.values()) <= _line_colors(mission_figs["convergence"])
    speed_ax = mission_figs["speed"].axes[0]
    assert "[s]" in speed_ax.get_xlabel() and "[m/s]" in speed_ax.get_ylabel()


def test_eta_figure_shows_every_candidate_window_and_the_chosen_eta(mission_figs, mission_data):
    fig = mission_figs["eta"]
    plans = mission_data["plans"]
    assert len(fig.axes) == len(plans)
    for ax, plan in zip(fig.axes, plans, strict=True):
        bars = [p for p in ax.patches if p.get_height() == pytest.approx(0.7)]
        windows = [c["window_s"] for u in plan["uavs"] for c in u["candidates"]]
        assert len(bars) == len(windows)
        assert sorted(round(b.get_x(), 6) for b in bars) == sorted(round(w[0], 6)
                                                                    for w in windows)
        eta = [line.get_xdata()[0] for line in ax.get_lines()]
        assert eta == [pytest.approx(plan["eta_s"])]


def test_figures_render_to_non_blank_png_and_to_svg(mission_figs):
    for name in ("battlefield", "eta"):
        png = plotting.render(mission_figs[name], "png")
        pixels = np.asarray(Image.open(io.BytesIO(png)).convert("L"), dtype=float)
        assert min(pixels.shape) > 300 and pixels.std() > 20, name
    svg = plotting.render(mission_figs["flown"], "svg").decode()
    assert "<svg" in svg and "</svg>" in svg


def test_the_animation_replays_the_mission(tmp_path, mission_data):
    path = tmp_path / "m.gif"
    plotting.animate(mission_data, path, frames=8, fps=4)
    with Image.open(path) as gif:
        assert gif.n_frames == 8 and gif.info["duration"] == 250
        gif.seek(0)
        first = np.asarray(gif.convert("RGB"), dtype=float)
        gif.seek(7)
        last = np.asarray(gif.convert("RGB"), dtype=float)
    assert np.abs(first - last).mean() > 0.5  # things moved
    assert plotting.frame_count(mission_data) <= 150
    assert [p.name for p in tmp_path.iterdir()] == ["m.gif"]


@pytest.mark.skipif(not plotting.can_write_mp4(), reason="ffmpeg is not installed")
def test_the_animation_can_be_an_mp4_where_ffmpeg_exists(tmp_path, mission_data):
    path = tmp_path / "m.mp4"
    plotting.animate(mission_data, path, frames=5, fps=5, dpi=67)  # an odd frame size
    assert path.read_bytes()[4:8] == b"ftyp"
    assert [p.name for p in tmp_path.iterdir()] == ["m.mp4"]


def test_popups_appear_when_detected_and_replans_draw_new_paths(mission_data):
    replay = plotting._Replay(mission_data, dpi=40)
    popup = next(p for t, p, _ in replay.threats if t["popup"])
    detected = next(t["detected_s"] for t in mission_data["threats"] if t["popup"])
    t_replan = mission_data["plans"][1]["t_s"]
    replay.show(detected - 1.0)
    assert not popup.get_visible()
    assert sum(line.get_visible() for _, _, line in replay.paths) == 2
    replay.show(max(detected, t_replan) + 1.0)
    assert popup.get_visible()
    assert sum(line.get_visible() for _, _, line in replay.paths) == 4
    assert "t =" in replay.clock.get_text()
    big = next(p for t, p, _ in replay.threats if t["index"] == 0)
    assert big.get_radius() == 4.0  # the threat update of the small scenario
    replay.show(0.0)
    assert big.get_radius() == 3.0


# -- the commands ----------------------------------------------------------------------


def test_plot_command_writes_png_and_svg_and_keeps_existing_files(tmp_path, files):
    out = tmp_path / "figs"
    res = runner.invoke(app, ["plot", str(files / "result.json"), "--out", str(out), "--svg"])
    assert res.exit_code == 0, res.output
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(f"{n}.{e}" for n in ("battlefield", "convergence", "eta", "speed")
                           for e in ("png", "svg"))
    before = (out / "eta.png").read_bytes()
    again = runner.invoke(app, ["plot", str(files / "mission.json"), "--out", str(out)])
    assert again.exit_code == 2 and "battlefield.png exists" in again.output
    assert not (out / "flown.png").exists() and (out / "eta.png").read_bytes() == before
    forced = runner.invoke(app, ["plot", str(files / "mission.json"), "--out", str(out),
                                 "--force", "-q"])
    assert forced.exit_code == 0 and forced.output == ""
    assert (out / "flown.png").exists() and (out / "popups.png").exists()


def test_plot_command_rejects_bad_input_in_one_line(tmp_path, files):
    (tmp_path / "x.json").write_text(json.dumps({"format": "uavplan-mission/1"}))
    (tmp_path / "afile").write_text("")
    cases = [
        (["plot", str(tmp_path / "x.json"), "--out", str(tmp_path / "a")], "scenario_data"),
        (["plot", str(files / "result.json"), "--out", str(tmp_path / "afile")],
         "not a folder"),
        (["plot", str(files / "result.json"), "--out", str(tmp_path / "no" / "dir")],
         "does not exist"),
    ]
    for args, words in cases:
        res = runner.invoke(app, args)
        assert res.exit_code == 2 and words in res.output, res.output
        assert len(res.output.strip().splitlines()) == 1
    assert not (tmp_path / "a").exists()


def test_animate_command_checks_its_input_and_options(tmp_path, files, monkeypatch):
    mission = str(files / "mission.json")
    cases = [
        ([str(files / "result.json"), "--out", str(tmp_path / "a.gif")], "not a mission"),
        ([mission, "--out", str(tmp_path / "a.avi")], "must end in .gif or .mp4"),
        ([mission, "--out", str(tmp_path / "a.gif"), "--fps", "0"], "--fps"),
        ([mission, "--out", str(tmp_path / "a.gif"), "--frames", "1"], "--frames"),
    ]
    monkeypatch.setattr(plotting, "can_write_mp4", lambda: False)
    cases.append(([mission, "--out", str(tmp_path / "a.mp4")], "needs ffmpeg"))
    for args, words in cases:
        res = runner.invoke(app, ["animate", *args])
        assert res.exit_code == 2 and words in res.output, res.output
    assert list(tmp_path.iterdir()) == []


def test_animate_shows_a_progress_bar_on_a_terminal_only(tmp_path, files, monkeypatch):
    mission = str(files / "mission.json")
    plain = runner.invoke(app, ["animate", mission, "--out", str(tmp_path / "a.gif"),
                                "--frames", "3"])
    assert plain.exit_code == 0 and "animating" not in plain.output
    buf = io.StringIO()
    monkeypatch.setattr(cli, "err", Console(file=buf, force_terminal=True, width=100))
    tty = runner.invoke(app, ["animate", mission, "--out", str(tmp_path / "b.gif"),
                              "--frames", "3"])
    assert tty.exit_code == 0 and "animating" in buf.getvalue()
    buf.truncate(0)
    quiet = runner.invoke(app, ["animate", mission, "--out", str(tmp_path / "c.gif"),
                                "--frames", "3", "--quiet"])
    assert quiet.exit_code == 0 and quiet.output == "" and buf.getvalue() == ""
    with Image.open(tmp_path / "c.gif") as gif:
        assert gif.n_frames == 3
