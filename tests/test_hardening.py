"""Deadlines, reproducibility, atomic output and a long soak."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from uavplan.generate import random_scenario
from uavplan.mesh import Mesh, allowed_turn
from uavplan.mission import simulate
from uavplan.planning import plan_team
from uavplan.scenario import parse_scenario

REPO = Path(__file__).resolve().parents[1]
PAPER = str(REPO / "scenarios" / "paper_three_uav.yaml")
TIMING = {"timing", "plan_s", "compute_s", "simulate_s"}


def _uavplan(*args, env=None, **kw):
    return subprocess.run([sys.executable, "-m", "uavplan", *args], capture_output=True,
                          text=True, env={**os.environ, **(env or {})}, timeout=300, **kw)


def _without_timing(node):
    if isinstance(node, dict):
        return {k: _without_timing(v) for k, v in node.items() if k not in TIMING}
    if isinstance(node, list):
        return [_without_timing(v) for v in node]
    return node


def _canonical(path: Path) -> bytes:
    return json.dumps(_without_timing(json.loads(path.read_text())), sort_keys=True).encode()


# -- deadline ------------------------------------------------------------------------------


def test_a_deadline_stops_a_huge_colony_with_a_valid_path_and_status_timeout(paper):
    data = paper.model_dump(mode="json")
    data["planner"].update(ants=20_000, iterations=50, time_limit_s=0.5)
    sc = parse_scenario(data, "huge")
    mesh = Mesh.from_scenario(sc)
    plan = plan_team(sc, mesh)
    assert plan.status == "timeout" and plan.planner_status == "timeout"
    assert all(u.status == "timeout" for u in plan.uavs)
    # it stopped early: far fewer iterations than asked for
    assert all(len(c) < 50 for c in plan.convergence.values())
    for u in plan.uavs:
        nodes = u.chosen.nodes
        assert len(np.unique(nodes)) == len(nodes)
        dirs = mesh.directions(nodes)
        assert all(allowed_turn(a, b, 1) for a, b in zip(dirs[:-1], dirs[1:], strict=True))
    assert plan.eta_s is not None


# -- reproducibility -----------------------------------------------------------------------


def test_same_scenario_and_seed_give_identical_files_across_processes(tmp_path):
    """Two processes, two PYTHONHASHSEEDs, one and two numba threads: the same bytes,
    timing fields aside."""
    runs = [{"PYTHONHASHSEED": "1", "NUMBA_NUM_THREADS": "1"},
            {"PYTHONHASHSEED": "977", "NUMBA_NUM_THREADS": "2"},
            {"PYTHONHASHSEED": "5", "NUMBA_NUM_THREADS": "2"}]
    plans, missions = [], []
    for k, env in enumerate(runs):
        out = tmp_path / f"r{k}.json"
        assert _uavplan("plan", PAPER, "--out", str(out), "-q", env=env).returncode == 0
        plans.append(_canonical(out))
        folder = tmp_path / f"m{k}"
        assert _uavplan("simulate", PAPER, "--out", str(folder), "-q", env=env).returncode == 0
        missions.append(_canonical(folder / "mission.json"))
    assert plans[0] == plans[1] == plans[2]
    assert missions[0] == missions[1] == missions[2]
    # and another seed is another run
    other = tmp_path / "other.json"
    assert _uavplan("plan", PAPER, "--out", str(other), "--seed", "2", "-q").returncode == 0
    assert _canonical(other) != plans[0]


# -- atomic output -------------------------------------------------------------------------


def test_a_run_killed_mid_write_leaves_the_old_file_or_the_new_one(tmp_path):
    """SIGKILL at random points of `uavplan simulate --force` over an existing file."""
    folder = tmp_path / "run"
    assert _uavplan("simulate", PAPER, "--out", str(folder), "-q").returncode == 0
    target = folder / "mission.json"
    old = target.read_bytes()
    rng = np.random.default_rng(7)
    outcomes = set()
    for delay in rng.uniform(0.2, 2.5, size=6):
        proc = subprocess.Popen(
            [sys.executable, "-m", "uavplan", "simulate", PAPER, "--out", str(folder),
             "--force", "-q", "--seed", str(int(delay * 1000))],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(delay)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        now = target.read_bytes()
        if now == old:
            outcomes.add("old")
        else:
            data = json.loads(now)  # complete, or this raises
            assert data["format"] == "uavplan-mission/1"
            outcomes.add("new")
            old = now
    assert outcomes


def test_existing_outputs_are_not_overwritten_without_force(tmp_path):
    out = tmp_path / "result.json"
    out.write_text("mine")
    r = _uavplan("plan", PAPER, "--out", str(out))
    assert r.returncode == 2 and "--force" in r.stderr and out.read_text() == "mine"
    assert _uavplan("plan", PAPER, "--out", str(out), "--force", "-q").returncode == 0
    assert json.loads(out.read_text())["format"] == "uavplan-result/1"


# -- soak ------------------------------------------------------------------------------------


def _rss_mib() -> float:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


SOAK = {"width_km": 24.0, "height_km": 24.0, "uavs": (2, 3), "threats": (2, 4),
        "radius_km": (2.0, 4.0), "popups": (1, 3), "popup_time_s": (5.0, 40.0),
        "planner": {"ants": 6, "iterations": 6}}


@pytest.mark.skipif(not Path("/proc/self/statm").exists(), reason="needs /proc (Linux)")
def test_soak_200_missions_in_one_process():
    """200 random missions with pop-ups: memory stays flat (numba caches and arrays do not
    leak) and every UAV of every mission ends arrived or explicitly aborted."""
    for seed in range(10):  # warm-up: caches, allocator pools
        simulate(random_scenario(10_000 + seed, **SOAK))
    before = _rss_mib()
    ended = 0
    for seed in range(200):
        mission = simulate(random_scenario(seed, **SOAK))
        assert all(u.status in ("arrived", "aborted") for u in mission.uavs)
        aborted = [e for e in mission.events if e.kind == "abort"]
        assert len(aborted) == sum(u.status == "aborted" for u in mission.uavs)
        ended += len(mission.uavs)
    growth = _rss_mib() - before
    assert growth < 50, f"resident memory grew {growth:.1f} MiB over 200 missions"
    assert ended >= 400


def test_an_output_that_cannot_be_written_is_one_line_not_a_traceback():
    r = _uavplan("plan", PAPER, "--out", "/sys/uavplan-result.json", "-q")
    assert r.returncode == 2
    assert r.stderr.startswith("error: /sys/uavplan-result.json: cannot write")
    assert "Traceback" not in r.stderr and r.stderr.count("\n") == 1
