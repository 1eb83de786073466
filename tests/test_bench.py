"""`uavplan bench`: its rows and JSON, the external peer's wiring, and its bad input."""

from __future__ import annotations

import contextlib
import json
import math
import random

import naive
import numba
import numpy as np
import pytest
from conftest import scenario_from
from typer.testing import CliRunner

from uavplan import bench
from uavplan.cli import app
from uavplan.mesh import Mesh

runner = CliRunner()

KEYS = {"suite", "planner", "plan_s_median", "plan_s_max", "cost_ratio_median",
        "cost_ratio_worst", "shared_nodes", "crossings", "eta_found", "eta_s"}


@pytest.fixture
def no_peer(monkeypatch):
    """aco-routing as if it could not be imported (and it is slow in pure Python)."""
    reason = "aco-routing (no turn rule) skipped: cannot import aco_routing (test)"
    monkeypatch.setattr(bench, "_peer_class", lambda: (None, reason))
    return reason


def test_bench_paper_suite_writes_sane_rows(tmp_path, no_peer):
    out = tmp_path / "bench.json"
    result = runner.invoke(app, ["bench", "--suite", "paper", "--seeds", "2", "--json",
                                 str(out)])
    assert result.exit_code == 0, result.output
    rows = json.loads(out.read_text())
    assert [r["planner"] for r in rows] == [*bench.PLANNERS]  # the peer's row is skipped
    for r in rows:
        assert KEYS <= set(r)
        assert r["suite"] == "paper" and r["runs"] == 2
        assert 0 < r["plan_s_median"] <= r["plan_s_max"]
        assert 0 < r["cost_ratio_median"] <= r["cost_ratio_worst"] < math.inf
        assert r["shared_nodes"] >= 0 and r["crossings"] >= 0
        assert 0 <= r["eta_found"] <= r["runs"]
        assert r["eta_s"] is None or r["eta_s"] > 0
        assert r["turn_violations"] == 0  # uavplan's planners obey the turning rule
    by = {r["planner"]: r for r in rows}
    assert by["exact"]["cost_ratio_median"] == by["exact"]["cost_ratio_worst"] == 1.0
    assert by["prioritized"]["shared_nodes"] == 0
    assert by[bench.DEFAULT]["eta_found"] == 2
    # the table, the skip reason and every target, met or not
    for text in (bench.DEFAULT, bench.NODES, "prioritized", no_peer,
                 "paper: default median cost ratio", "closest approach"):
        assert text in result.output
    targets = [line for line in result.output.splitlines()
               if line.startswith(("met: ", "NOT met: "))]
    assert len(targets) == 6


def test_threads_suite_times_each_scenario_on_both_counts_idle_and_loaded(monkeypatch):
    """Every scenario gets a colony solve and a plan per thread count and condition, the
    same plan whatever the count; exact runs alongside as the cost bound; the loaded
    runs' background process is gone afterwards."""
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba has one thread here")
    monkeypatch.setattr(bench, "SOLVE_ROUNDS", 2)
    monkeypatch.setattr(bench, "PLAN_ROUNDS", 1)
    loads = []
    real_load = bench.cpu_load

    @contextlib.contextmanager
    def watched_load():
        with real_load() as proc:
            loads.append(proc)
            yield proc

    monkeypatch.setattr(bench, "cpu_load", watched_load)
    items = bench._suite_scenarios("crowded", 2)
    runs, notes = {}, []
    bench._threads_suite([("t", items)], runs, notes, lambda: None)
    assert len(loads) == 1 and loads[0].returncode is not None
    first = runs[("t", bench._thread_label(1, "idle"))]
    for condition in bench.CONDITIONS:
        one = runs[("t", bench._thread_label(1, condition))]
        two = runs[("t", bench._thread_label(2, condition))]
        assert len(one) == len(two) == len(runs[("t", "exact")]) == 2
        for a, b, c in zip(one, two, first, strict=True):
            assert (a.threads, b.threads) == (1, 2)
            assert 0 < a.solve_s < math.inf and 0 < b.solve_s < math.inf
            assert (a.scenario, a.seed, a.cost, a.eta_s) == (b.scenario, b.seed, b.cost,
                                                              b.eta_s)
            assert (a.cost, a.eta_s) == (c.cost, c.eta_s)
        assert [r.seed for r in one] == [seed for _, seed in items]


def _timed(plan_s, solve_s):
    return bench.Run("s", 1, plan_s, 1.0, 0, 0, 1.0, 0, 1, solve_s=solve_s, load_1min=0.5)


@pytest.mark.parametrize(("idle_two", "loaded_two", "verdicts"), [
    ((0.5, 0.05), (1.2, 0.1), [True, True, None, True]),  # 2.0x, 2.0x; 1.2 loaded
    ((0.8, 0.07), (1.3, 0.2), [False, False, None, False]),  # 1.25x, 1.43x; 1.3 loaded
])
def test_threads_verdicts(idle_two, loaded_two, verdicts):
    """Idle: the colonies' speed-up >= 1.6x and the whole plan's >= 1.4x on the 20-UAV
    map; loaded: the plan on 2 threads at most 1.25 times as long as on 1."""
    suite = bench.THREADS_LARGE
    runs = {(suite, bench._thread_label(1, "idle")): [_timed(1.0, 0.1)],
            (suite, bench._thread_label(2, "idle")): [_timed(*idle_two)],
            (suite, bench._thread_label(1, "loaded")): [_timed(1.0, 0.1)],
            (suite, bench._thread_label(2, "loaded")): [_timed(*loaded_two)]}
    targets = bench._thread_targets(runs, suite)
    assert [t.met for t in targets] == verdicts
    assert targets[0].text.startswith(f"{suite}, idle: AntColonies.solve speed-up")
    assert targets[3].text.startswith(f"{suite}, loaded: whole plan time 2 threads / 1")
    # on the crowded scenarios the whole plan's speed-up is measured, not a target
    runs = {(bench.THREADS_CROWDED, label): rs for (_, label), rs in runs.items()}
    assert bench._thread_targets(runs, bench.THREADS_CROWDED)[1].met is None


def test_bench_rows_of_each_planner_share_scenarios_and_seeds(no_peer):
    res = bench.run_bench(["paper"], seeds=2)
    seen = {planner: [(r.scenario, r.seed) for r in runs]
            for (_, planner), runs in res.runs.items()}
    assert len(set(map(tuple, seen.values()))) == 1
    assert seen["exact"] == [("paper-three-uav", 1), ("paper-three-uav", 2)]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--suite", "nope"], "--suite: 'nope' is not one of"),
        (["--seeds", "0"], "--seeds: 0 is outside"),
        (["--json", "missing/rows.json"], "--json: folder missing does not exist"),
    ],
)
def test_bench_bad_options_fail_with_one_line(args, message, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(app, ["bench", *args])
    assert result.exit_code == 2
    assert message in result.output
    assert "Traceback" not in result.output


def test_bench_keeps_an_existing_json_without_force(tmp_path):
    out = tmp_path / "rows.json"
    out.write_text("keep")
    result = runner.invoke(app, ["bench", "--suite", "paper", "--json", str(out)])
    assert result.exit_code == 2
    assert "--force" in result.output
    assert out.read_text() == "keep"


# -- turning rule check and the external peer -------------------------------------------------


def _naive_violations(nodes, nx, turn):
    dirs = [naive.step_dir(a, b, nx) for a, b in zip(nodes[:-1], nodes[1:], strict=True)]
    return sum(not naive.turn_ok(a, b, turn) for a, b in zip(dirs[:-1], dirs[1:], strict=True))


@pytest.mark.parametrize("max_turn_deg", [45, 90, 135])
def test_turn_violations_count_sharp_turns(max_turn_deg):
    nx = 10
    rng = np.random.default_rng(max_turn_deg)
    for _ in range(20):  # random walks of 8-connected steps (revisits do not matter here)
        x, y = 5, 5
        nodes = [y * nx + x]
        for d in rng.integers(0, 8, size=12):
            dx, dy = naive.STEPS[d]
            if 0 <= x + dx < nx and 0 <= y + dy < nx:
                x, y = x + dx, y + dy
                nodes.append(y * nx + x)
        got = bench.turn_violations(nodes, nx, max_turn_deg)
        assert got == _naive_violations(nodes, nx, max_turn_deg // 45)
    # east, east, north, west: two right angles
    assert bench.turn_violations([0, 1, 2, 2 + nx, 1 + nx], nx, 45) == 2
    assert bench.turn_violations([0, 1, 2, 2 + nx, 1 + nx], nx, 90) == 0
    assert bench.turn_violations([0, 1, 2, 3 + nx], nx, 45) == 0


def test_mesh_graph_has_every_edge_with_its_mesh_cost():
    pytest.importorskip("networkx")
    mesh = Mesh(4, 3, 1.0, [], 0.75)
    graph = bench.mesh_graph(mesh)
    assert graph.number_of_nodes() == mesh.n_nodes
    assert graph.number_of_edges() == int(np.isfinite(mesh.cost).sum())
    assert 0 not in graph  # node n is labelled n + 1
    for n in range(mesh.n_nodes):
        for d in range(8):
            u = mesh.neighbor[n, d]
            if u >= 0:
                assert graph[n + 1][u + 1]["cost"] == mesh.cost[n, d]


def test_peer_runs_per_uav_and_counts_turn_violations():
    pytest.importorskip("aco_routing")
    sc = scenario_from([((1, 1), (6, 6)), ((6, 1), (1, 6))], width_km=7, height_km=7,
                       ants=5, iterations=3)
    state = random.getstate()
    run = bench.run_peer(sc, 1)
    assert random.getstate() == state  # aco-routing's draws leave the global generator alone
    assert run.turn_violations >= 0 and run.plan_s > 0
    again = bench.run_peer(sc, 1)
    assert (again.cost, again.turn_violations, again.shared_nodes) == (
        run.cost, run.turn_violations, run.shared_nodes)


def test_large_scenario_scales_uavs_and_threats():
    sc = bench.large_scenario(1, 12, 121)
    assert len(sc.uavs) == 12
    assert (sc.region.width_km, sc.region.height_km) == (120.0, 120.0)
    per_area = 120 * 120 / (60 * 70)
    assert round(4 * per_area) <= len(sc.threats) <= round(10 * per_area)
