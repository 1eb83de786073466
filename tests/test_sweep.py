"""`uavplan sweep` and `uavplan sweep-report` on real Dask clusters (local and external)."""

from __future__ import annotations

import contextlib
import json
import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import yaml
from distributed import Client, LocalCluster
from typer.testing import CliRunner

from uavplan import sweep as sw
from uavplan.cli import app
from uavplan.mesh import Mesh
from uavplan.planning import plan_team
from uavplan.scenario import ScenarioError, parse_scenario

runner = CliRunner()

TINY = """\
name: tiny
region: {width_km: 12, height_km: 12, spacing_km: 1.0}
threats:
  - {center_km: [6, 6], radius_km: 2.5, grade: 2}
popup_threats:
  - {center_km: [4, 8], radius_km: 1.5, grade: 2, appears_at_s: 5}
uavs:
  - {id: UAV-1, start_km: [2, 1], target_km: [3, 11], speed_mps: [200, 300]}
  - {id: UAV-2, start_km: [9, 1], target_km: [8, 11], speed_mps: [200, 300]}
planner: {ants: 4, iterations: 4}
"""

# tau_min 50 is a valid value on its own but above tau_max: those items raise when they run
TINY_SWEEP = """\
name: tiny-grid
scenario: tiny_scenario.yaml
run: plan
grid:
  ants: [3, 6]
  tau_min: [0.1, 50]
seeds: 3
"""

# long enough (items of tens of ms on one worker) to be killed half way
KILL_SWEEP = """\
name: kill-me
scenario: paper_three_uav
grid:
  ants: [10, 20]
  iterations: [10, 20]
seeds: 10
"""

# the turn rule sets the mesh's keep-out margin: its items cannot share a mesh
TURN_SWEEP = """\
name: paper-turns
scenario: paper_three_uav
run: plan
grid:
  max_turn_deg: [45, 90]
  ants: [5, 10]
seeds: 2
"""

# missions of one scenario share its mesh, each flying on a copy
SCENARIO_MISSIONS = """\
name: tiny-scenario-missions
scenario: tiny_scenario.yaml
run: mission
grid:
  ants: [3, 6]
seeds: 2
"""

MISSION_SWEEP = """\
name: tiny-missions
generator:
  region: {width_km: [12, 16], height_km: [14, 18]}
  uavs: 2
  threats: [1, 2]
  radius_km: [1.5, 3]
  popups: 1
  popup_time_s: [2, 10]
  planner: {ants: 4, iterations: 4}
run: mission
grid:
  algorithm: [aco, prioritized]
seeds: 2
"""


def _write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(text)
    return path


def _rows(path: Path) -> list[dict]:
    """The results in item order, without the columns that depend on the machine."""
    table = sw.read_results(path).table.drop_columns(list(sw.TIMING_COLUMNS))
    return table.to_pylist()


def _run(client, sweep_path: Path, out: Path, limit: int | None = None) -> list[dict]:
    spec = sw.load_sweep(sweep_path)
    store = sw.results_store(out, spec)
    return list(sw.run_items(client, spec, sw.pending_items(spec, store, limit), store))


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sweeps")
    _write(folder, "tiny_scenario.yaml", TINY)
    return {name: _write(folder, f"{name}.yaml", text) for name, text in
            (("tiny", TINY_SWEEP), ("kill", KILL_SWEEP), ("missions", MISSION_SWEEP),
             ("turns", TURN_SWEEP), ("scenario_missions", SCENARIO_MISSIONS))}


@pytest.fixture(scope="module")
def client():
    # compile (or load) the kernels here once, so that the workers find them cached
    plan_team(parse_scenario(yaml.safe_load(TINY)))
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR) as cluster:
        with Client(cluster) as c:
            yield c


@pytest.fixture(scope="module")
def reference(client, files, tmp_path_factory):
    """The tiny sweep run once on the two-worker local cluster."""
    out = tmp_path_factory.mktemp("ref") / "results.parquet"
    _run(client, files["tiny"], out)
    return out


def test_a_failing_item_is_recorded_and_the_sweep_goes_on(reference):
    rows = _rows(reference)
    assert [r["index"] for r in rows] == list(range(12))
    assert len({r["item_id"] for r in rows}) == 12
    bad = [r for r in rows if r["tau_min"] == 50]
    good = [r for r in rows if r["tau_min"] != 50]
    assert len(bad) == 6 and all(r["status"] == "error" and "tau_min" in r["error"] for r in bad)
    assert all(r["error"] is None and r["status"] == "ok" and r["success"] for r in good)
    assert all(r["cost_ratio"] >= 1 - 1e-9 and r["eta_feasible"] for r in good)
    assert {r["seed"] for r in rows} == {0, 1, 2}


def test_pyarrow_and_pandas_read_the_folder(reference):
    assert pq.read_table(reference).num_rows == 12
    pd = pytest.importorskip("pandas")
    frame = pd.read_parquet(reference)
    assert len(frame) == 12 and {"ants", "tau_min", "cost_ratio", "error"} <= set(frame)


def test_the_dask_rows_equal_a_plain_loop(reference, files):
    spec = sw.load_sweep(files["tiny"])
    base = spec.base_scenario(0)
    mesh = Mesh.from_scenario(base)
    bound = sum(u.chosen.cost for u in plan_team(base, mesh, algorithm="exact").uavs)
    assert sw.exact_cost(spec.scenario_data(base, spec.items()[0])) == bound
    loop = [sw.run_item(it, spec.run, spec.scenario_data(base, it), mesh, bound)
            for it in spec.items()]
    for row in loop:
        for col in sw.TIMING_COLUMNS:
            row.pop(col)
    assert loop == _rows(reference)


def _alone(spec: sw.Sweep) -> list[dict]:
    """Each item's row when it builds its own mesh and bound, timing columns dropped."""
    rows = []
    for it in spec.items():
        row = sw.run_item(it, spec.run, spec.scenario_data(spec.base_scenario(it.seed), it))
        rows.append({k: v for k, v in row.items() if k not in sw.TIMING_COLUMNS})
    return rows


def test_items_of_other_turn_rules_get_their_own_mesh_and_bound(client, files, tmp_path):
    """A grid over the turn rule gives each item the rows it gets alone: the mesh's
    keep-out margin, and so the edge costs, depend on the turn rule."""
    spec = sw.load_sweep(files["turns"])
    assert spec.sharing() == 4  # 2 seeds x 2 ant counts per turn rule
    rows = _run(client, files["turns"], tmp_path / "results.parquet")
    assert len(rows) == 8
    alone = _alone(spec)
    assert alone == _rows(tmp_path / "results.parquet")
    by_turn = {r["max_turn_deg"]: r["exact_cost"] for r in alone}
    assert by_turn[45] != by_turn[90]  # the case is one where the margin matters


def test_missions_sharing_a_mesh_match_missions_alone(client, files, tmp_path):
    """Every mission flies on a copy of the shared mesh: the pop-ups one learns do not
    reach the others."""
    spec = sw.load_sweep(files["scenario_missions"])
    assert spec.sharing() == 4
    rows = _run(client, files["scenario_missions"], tmp_path / "results.parquet")
    assert all(r["status"] == "ok" for r in rows) and sum(r["replans"] for r in rows) > 0
    assert _alone(spec) == _rows(tmp_path / "results.parquet")


def test_random_scenarios_without_a_grid_match_a_plain_loop(client, files, tmp_path):
    # one item per random scenario: each item builds its own mesh and exact bound
    text = MISSION_SWEEP.replace("run: mission", "run: plan").split("grid:")[0] + "seeds: 3\n"
    spec = sw.parse_sweep(yaml.safe_load(text), "no-grid")
    assert spec.sharing() == 1
    store = sw.results_store(tmp_path / "results.parquet", spec)
    rows = list(sw.run_items(client, spec, sw.pending_items(spec, store), store))
    loop = []
    for it in spec.items():
        data = spec.scenario_data(spec.base_scenario(it.seed), it)
        loop.append(sw.run_item(it, spec.run, data, None, sw.exact_cost(data)))
    timing = set(sw.TIMING_COLUMNS)
    assert ([{k: v for k, v in r.items() if k not in timing} for r in loop]
            == _rows(tmp_path / "results.parquet"))
    assert len({r["scenario"] for r in rows}) == 3
    assert all(r["cost_ratio"] >= 1 - 1e-9 for r in rows)


def test_the_same_table_from_an_external_scheduler_and_worker(reference, files, tmp_path):
    address_file = tmp_path / "scheduler.json"
    env = {**os.environ, "NUMBA_NUM_THREADS": "1"}
    procs = []
    try:
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1",
             "--port", "0", "--no-dashboard", "--dashboard-address", "127.0.0.1:0",
             "--scheduler-file", str(address_file)],
            env=env, start_new_session=True, stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL))
        deadline = time.monotonic() + 60
        while not address_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(address_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "dask", "worker", address, "--host", "127.0.0.1",
             "--nworkers", "1", "--nthreads", "1", "--no-dashboard"],
            env=env, start_new_session=True, stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL))
        with Client(address, timeout="30s") as probe:
            probe.wait_for_workers(1, timeout=60)
            out = tmp_path / "results.parquet"
            result = runner.invoke(app, ["sweep", str(files["tiny"]), "--out", str(out),
                                         "--scheduler", address])
            assert result.exit_code == 0, result.output
            assert "6 failed" in result.output, {r["error"] for r in _rows(out)}
            assert _rows(out) == _rows(reference)
            # the cluster is the caller's: still there, with its worker
            assert len(probe.scheduler_info()["workers"]) == 1
    finally:
        for p in reversed(procs):
            _stop(p)


def _stop(proc: subprocess.Popen) -> None:
    """Stop the process group (its own session) that this test started: SIGTERM, SIGKILL."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGTERM)
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=10)
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)  # what is left of the group
    proc.wait(timeout=10)


def test_results_do_not_depend_on_the_worker_count(reference, files, tmp_path):
    out = tmp_path / "results.parquet"
    result = runner.invoke(app, ["sweep", str(files["tiny"]), "--out", str(out),
                                 "--workers", "1"])
    assert result.exit_code == 0, result.output
    assert _rows(out) == _rows(reference)


def test_limit_runs_the_first_items_and_a_later_run_continues(client, reference, files,
                                                               tmp_path):
    out = tmp_path / "results.parquet"
    first = _run(client, files["tiny"], out, limit=5)
    assert sorted(r["index"] for r in first) == [0, 1, 2, 3, 4]
    rest = _run(client, files["tiny"], out)
    assert sorted(r["index"] for r in rest) == list(range(5, 12))
    assert _rows(out) == _rows(reference)
    assert _run(client, files["tiny"], out) == []


def test_a_killed_sweep_resumes_without_duplicates_or_gaps(client, files, tmp_path):
    out = tmp_path / "results.parquet"
    cmd = [sys.executable, "-m", "uavplan.cli", "sweep", str(files["kill"]), "--out", str(out),
           "--workers", "1", "--quiet"]
    total = len(sw.load_sweep(files["kill"]).items())
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if out.is_dir() and len(list(out.glob("part-*.parquet"))) >= 3:
                break
            time.sleep(0.02)
        assert proc.poll() is None, proc.stderr.read().decode()
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        _stop(proc)
        proc.stderr.close()
    kept = len(list(out.glob("part-*.parquet")))
    assert 3 <= kept < total

    result = runner.invoke(app, cmd[3:])
    assert result.exit_code == 0, (result.output, repr(result.exception))
    rows = _rows(out)
    assert [r["index"] for r in rows] == list(range(total))
    assert len({r["item_id"] for r in rows}) == total
    assert not list(out.glob(".*"))
    fresh = tmp_path / "fresh.parquet"
    _run(client, files["kill"], fresh)
    assert rows == _rows(fresh)


def test_mission_items_and_their_report(client, files, tmp_path):
    out = tmp_path / "missions.parquet"
    rows = _run(client, files["missions"], out)
    assert len(rows) == 4 and all(r["error"] is None for r in rows), rows
    for r in rows:
        assert r["run"] == "mission" and r["status"] in ("ok", "aborted")
        assert r["replans"] >= 0 and r["arrived"] <= r["uavs"] == 2
        assert r["exact_cost"] > 0 and r["threat_flown"] >= 0
        if r["status"] == "ok":
            assert r["arrival_spread_s"] is not None
    # the same seed gives the same random scenario whatever the algorithm
    assert len({(r["seed"], r["scenario"]) for r in rows}) == 2

    report = tmp_path / "report"
    result = runner.invoke(app, ["sweep-report", str(out), "--out", str(report)])
    assert result.exit_code == 0, result.output
    header = (report / "summary.csv").read_text().splitlines()[0].split(",")
    assert header[:3] == ["algorithm", "items", "errors"]
    assert {"success_rate", "cost_ratio_mean", "replans_mean", "arrival_spread_s_max",
            "eta_feasible_rate", "plan_s_median", "shared_nodes_mean"} <= set(header)
    assert (report / "by_algorithm.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "| prioritized |" in (report / "summary.md").read_text()
    assert "prioritized" in result.output


def test_sweep_report_of_a_plan_sweep(reference, tmp_path):
    report = tmp_path / "report"
    result = runner.invoke(app, ["sweep-report", str(reference), "--out", str(report), "-q"])
    assert result.exit_code == 0, result.output
    lines = (report / "summary.csv").read_text().splitlines()
    assert len(lines) == 5  # header and one line per (ants, tau_min)
    rows = sw.summarize(sw.read_results(reference))
    assert [(r["ants"], r["tau_min"], r["errors"]) for r in rows] == [
        (3, 0.1, 0), (3, 50.0, 3), (6, 0.1, 0), (6, 50.0, 3)]
    assert all(r["success_rate"] == (1.0 if r["tau_min"] == 0.1 else 0.0) for r in rows)
    assert "replans_mean" not in rows[0]  # plans do not replan
    assert {p.name for p in report.iterdir()} == {"summary.csv", "summary.md", "by_ants.png",
                                                   "by_tau_min.png"}
    again = runner.invoke(app, ["sweep-report", str(reference), "--out", str(report)])
    assert again.exit_code == 2 and "--force" in again.output


@pytest.mark.parametrize(("text", "message"), [
    ("scenario: nowhere.yaml\n", "no file"),
    ("scenario: tiny_scenario.yaml\ngrid: {ants: [0, 5]}\n", "grid.ants[0]"),
    ("scenario: tiny_scenario.yaml\ngrid: {antz: [5]}\n", "grid.antz: unknown planner field"),
    ("scenario: tiny_scenario.yaml\ngrid: {region.width_km: [5]}\n", "grid.region.width_km"),
    ("scenario: tiny_scenario.yaml\ngrid: {max_turn_deg: [50]}\n", "grid.max_turn_deg[0]"),
    ("scenario: tiny_scenario.yaml\nseeds: [1, 1]\n", "seeds"),
    ("scenario: tiny_scenario.yaml\nrun: fly\n", "run"),
    ("generator: {uavs: [4, 2]}\n", "generator.uavs"),
    ("grid: {ants: [5]}\n", "either scenario"),
    ("scenario: tiny_scenario.yaml\nplanner: {ants: 5}\n", "planner: unknown key"),
])
def test_a_bad_sweep_file_is_one_line_and_exit_2(files, tmp_path, text, message):
    bad = _write(files["tiny"].parent, "bad.yaml", text)
    with pytest.raises(ScenarioError, match=message.replace("[", r"\[").replace("]", r"\]")):
        sw.load_sweep(bad)
    out = tmp_path / "results.parquet"
    result = runner.invoke(app, ["sweep", str(bad), "--out", str(out)])
    assert result.exit_code == 2
    assert len(result.output.strip().splitlines()) == 1 and message in result.output
    assert not out.exists()


def test_bad_options_and_a_folder_of_another_sweep_are_refused(reference, files, tmp_path):
    for args, message in ((["--workers", "0"], "--workers"), (["--limit", "0"], "--limit"),
                          (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "--workers"),
                          (["--out", str(tmp_path / "no" / "r.parquet")], "--out")):
        result = runner.invoke(app, ["sweep", str(files["tiny"]), *args])
        assert result.exit_code == 2 and message in result.output, result.output
    before = sorted(p.name for p in reference.iterdir())
    result = runner.invoke(app, ["sweep", str(files["kill"]), "--out", str(reference)])
    assert result.exit_code == 2
    assert "another sweep" in result.output and "--force" in result.output
    assert sorted(p.name for p in reference.iterdir()) == before
    result = runner.invoke(app, ["sweep", str(files["tiny"]), "--out", str(reference)])
    assert result.exit_code == 0 and "nothing to run" in result.output


def test_the_local_cluster_keeps_glibc_malloc_thresholds():
    """``uavplan sweep``'s own workers run without the malloc trim threshold Dask sets in
    its workers (it makes missions about 20% slower) and without the sampling profiler."""
    code = ("import os, dask\n"
            "from uavplan.cli import _sweep_client\n"
            "client, cluster = _sweep_client(None, 1)\n"
            "print(list(client.run(lambda: (os.environ.get('MALLOC_TRIM_THRESHOLD_'),\n"
            "    dask.config.get('distributed.worker.profile.enabled'))).values()))\n"
            "client.close()\n"
            "cluster.close()\n")
    env = {k: v for k, v in os.environ.items() if k != "MALLOC_TRIM_THRESHOLD_"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, timeout=120)
    assert out.stdout.strip().splitlines()[-1] == "[(None, False)]", out.stderr[-2000:]
