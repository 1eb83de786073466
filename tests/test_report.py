"""The self-contained HTML report (also opened in chromium)."""

from __future__ import annotations

import base64
import hashlib
import html
import json
import re
import shutil
import subprocess

import numpy as np
import pytest
from typer.testing import CliRunner

from uavplan.cli import app
from uavplan.report import report_html, write_report

runner = CliRunner()


# -- the report ------------------------------------------------------------------------

_SRC = re.compile(r'\b(?:src|href)\s*=\s*"([^"]*)"')


def test_mission_report_embeds_everything_and_holds_the_numbers(tmp_path, mission_data):
    path = tmp_path / "report.html"
    write_report(mission_data, path, frames=6)
    text = path.read_text()
    srcs = _SRC.findall(text)
    assert srcs and all(s.startswith("data:image/") for s in srcs)
    assert sum(s.startswith("data:image/png;base64,") for s in srcs) == 7
    assert sum(s.startswith("data:image/gif;base64,") for s in srcs) == 1
    assert "<script" not in text and "http://" not in text and "https://" not in text
    assert "default-src 'none'" in text
    for word in ("Scenario", "Per-UAV numbers", "Event timeline", "Mission replay",
                 "threat flown", "min turn radius km", "UAV-1", "UAV-2"):
        assert word in text
    timeline = text.split("Event timeline")[1]
    assert timeline.count("<tr>") == len(mission_data["events"]) + 1
    gif = next(s for s in srcs if s.startswith("data:image/gif"))
    assert base64.b64decode(gif.split(",", 1)[1])[:6] == b"GIF89a"


def test_result_report_has_no_mission_parts(result_data):
    text = report_html(result_data, {"battlefield": b"\x89PNG"})
    assert "Per-UAV numbers" in text and "Event timeline" not in text
    assert "Mission replay" not in text and "threat cost" in text


def test_report_command_writes_once_and_refuses_to_overwrite(tmp_path, files):
    out = tmp_path / "r.html"
    ok = runner.invoke(app, ["report", str(files / "mission.json"), "--out", str(out),
                             "--frames", "4"])
    assert ok.exit_code == 0, ok.output
    first = out.read_bytes()
    again = runner.invoke(app, ["report", str(files / "result.json"), "--out", str(out)])
    assert again.exit_code == 2 and "exists" in again.output and out.read_bytes() == first
    forced = runner.invoke(app, ["report", str(files / "result.json"), "--out", str(out),
                                 "--force", "--quiet"])
    assert forced.exit_code == 0 and forced.output == ""
    assert "Event timeline" not in out.read_text()


def test_report_command_rejects_bad_input_without_writing(tmp_path, files):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": "uavplan-result/1"}))
    out = tmp_path / "r.html"
    for args in (["report", str(bad)], ["report", str(tmp_path / "none.json")],
                 ["report", str(files / "mission.json"), "--frames", "0"]):
        res = runner.invoke(app, [*args, "--out", str(out)])
        assert res.exit_code == 2, res.output
        assert "error:" in res.output and "Traceback" not in res.output
        assert len(res.output.strip().splitlines()) == 1
        assert not out.exists() and not list(tmp_path.glob(".r.html*"))


# -- in a real browser -----------------------------------------------------------------

_PROBE = (
    "window.__errs=[];"
    "window.addEventListener('error',e=>window.__errs.push(String(e.message||e.type)),true);"
    "window.addEventListener('load',()=>{const im=[...document.images];"
    "document.body.setAttribute('data-probe',JSON.stringify({images:im.length,"
    "broken:im.filter(i=>!i.complete||i.naturalWidth===0).length,errors:window.__errs}));});"
)


def _chromium(tmp_path, url: str, *args: str) -> subprocess.CompletedProcess:
    exe = shutil.which("chromium")
    profile = tmp_path / f"profile{len(list(tmp_path.glob('profile*')))}"
    cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
           "--no-first-run", "--disable-background-networking", "--disable-component-update",
           "--disable-sync", f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0",
           *args, url]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


@pytest.mark.skipif(shutil.which("chromium") is None,
                    reason="chromium is not installed (.ci/run installs Debian's package)")
def test_report_opens_in_headless_chromium_without_errors(tmp_path, mission_data):
    from PIL import Image

    page = tmp_path / "report.html"
    write_report(mission_data, page, frames=6)
    shot = tmp_path / "shot.png"
    run = _chromium(tmp_path, page.as_uri(), f"--screenshot={shot}", "--window-size=1280,2000")
    console = [line for line in run.stderr.splitlines() if ":CONSOLE" in line]
    assert console == [], console  # no script errors, no blocked (external) loads
    pixels = np.asarray(Image.open(shot).convert("RGB"), dtype=float)
    assert pixels.shape[:2] == (2000, 1280)
    background = np.median(pixels.reshape(-1, 3), axis=0)
    differs = np.abs(pixels - background).sum(axis=2) > 30
    assert differs.mean() > 0.1 and pixels.std() > 20  # header, tables and figures drawn

    # every image decodes: a probe script, allowed by its hash and nothing else
    text = page.read_text()
    digest = base64.b64encode(hashlib.sha256(_PROBE.encode()).digest()).decode()
    text = text.replace("default-src 'none';", f"default-src 'none'; script-src "
                                               f"'sha256-{digest}';", 1)
    csp_end = text.index(">", text.index("Content-Security-Policy")) + 1
    probed = tmp_path / "probed.html"
    probed.write_text(text[:csp_end] + f"<script>{_PROBE}</script>" + text[csp_end:])
    run = _chromium(tmp_path, probed.as_uri(), "--virtual-time-budget=5000", "--dump-dom")
    found = re.search(r'data-probe="([^"]*)"', run.stdout)
    assert found, run.stdout[:500]
    probe = json.loads(html.unescape(found.group(1)))
    assert probe == {"images": 8, "broken": 0, "errors": []}


def test_the_report_opens_with_every_warning_and_puts_each_in_the_timeline(hand_mission_data):
    import copy

    data = copy.deepcopy(hand_mission_data)
    data["plans"][1]["notes"] = ["no common arrival window: UAV-1 fly <holding> loops"]
    data["plans"][1]["status"] = "timeout"
    text = report_html(data, {})
    panel = text.split('<section class="warnings">')[1].split("</section>")[0]
    assert "Warnings (2)" in panel
    assert "replan 1: no common arrival window: UAV-1 fly &lt;holding&gt; loops" in panel
    assert "replan 1: planning hit its deadline" in panel
    assert text.index('class="warnings"') < text.index("<h2>Scenario</h2>")
    rows = text.split("Event timeline")[1].split("<tr")[2:]
    replan = next(k for k, r in enumerate(rows) if "<td>replan</td>" in r)
    assert 'class="warning"' in rows[replan + 1] and "fly &lt;holding&gt; loops" in rows[replan + 1]
    assert 'class="warning"' in rows[replan + 2] and "deadline" in rows[replan + 2]
    assert sum('class="warning"' in r for r in rows) == 2


def test_a_report_without_warnings_has_no_panel_and_shows_loops_and_km_inside(result_data):
    text = report_html(result_data, {})
    assert 'class="warnings"' not in text
    for head in ("holding loops", "inside threats km"):
        assert f"<th class=\"n\">{head}</th>" in text
