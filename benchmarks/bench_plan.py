"""Coordinated pre-planning: speed, kernel throughput and plan quality against the optimum.

A script, not a test. On the paper's scenario with the paper's parameters (3 UAVs, 61 x 71
mesh, 20 ants, 20 iterations) it times ``plan_team`` on a prepared mesh and with the mesh
built, ``uavplan plan`` as a subprocess, and the ant walk kernel on one core; then it
divides each planner's chosen-path team cost by the exact optimum's (algorithm
``exact``) over several seeds, on the paper scenario and on seeded random scenarios.

    python benchmarks/bench_plan.py [--json PATH] [--seeds 10] [--scenarios 12]

Every target is printed as met or MISSED; nothing is hidden.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from importlib import resources
from pathlib import Path

import numba
import numpy as np
from rich.console import Console
from rich.table import Table

from uavplan.aco import _kernels as K
from uavplan.aco.colony import cost_to_go_tables, step_cap
from uavplan.generate import random_scenario
from uavplan.mesh import Mesh, turn_steps
from uavplan.planning import plan_team
from uavplan.scenario import load_scenario, parse_scenario

REPO = Path(__file__).resolve().parents[1]
PLANNERS = [("aco", "cost-to-go"), ("aco", "paper"), ("ant-system", "cost-to-go"),
            ("ant-system", "paper"), ("prioritized", None), ("exact", None)]
console = Console(highlight=False, width=132)


def paper_file() -> Path:
    path = REPO / "scenarios" / "paper_three_uav.yaml"
    if path.exists():
        return path
    return Path(str(resources.files("uavplan") / "scenarios" / "paper_three_uav.yaml"))


def with_planner(scenario, **changes):
    data = scenario.model_dump(mode="json")
    data["planner"].update({k: v for k, v in changes.items() if v is not None})
    return parse_scenario(data, scenario.name)


def median_s(fn, repeats: int, warmup: int = 2) -> tuple[float, float]:
    """Median and best wall time of ``fn()`` in seconds, after ``warmup`` calls."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), min(times)


def with_threads(n: int, fn):
    before = numba.get_num_threads()
    numba.set_num_threads(n)
    try:
        return fn()
    finally:
        numba.set_num_threads(before)


# -- speed -------------------------------------------------------------------------------------


def time_planning(scenario, repeats: int) -> dict:
    mesh = Mesh.from_scenario(scenario)
    out = {}
    for threads in sorted({numba.get_num_threads(), 1}, reverse=True):
        prepared = with_threads(threads, lambda: median_s(lambda: plan_team(scenario, mesh),
                                                          repeats))
        built = with_threads(threads, lambda: median_s(lambda: plan_team(scenario), repeats))
        out[threads] = {"prepared_mesh_s": prepared[0], "prepared_mesh_best_s": prepared[1],
                        "with_mesh_s": built[0], "with_mesh_best_s": built[1]}
    return out


def time_cli(path: Path, repeats: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "result.json"
        cmd = ["uavplan", "plan", str(path), "--out", str(out), "--force", "--quiet"]

        def run():
            subprocess.run(cmd, check=True, capture_output=True, cwd=REPO)

        med, best = median_s(run, repeats, warmup=1)  # the warm-up fills the numba cache
    return {"median_s": med, "best_s": best}


def walk_throughput(scenario, heuristic: str, calls: int) -> dict:
    """Ant-steps per second of the colonies' walk on one thread, paper parameters: the
    colonies' kernel without the pheromone update (walks, and the candidates merged)."""
    mesh = Mesh.from_scenario(scenario)
    p = scenario.planner
    turn = turn_steps(p.max_turn_deg)
    starts = np.array([mesh.node_at(*u.start_km) for u in scenario.uavs], dtype=np.int64)
    targets = np.array([mesh.node_at(*u.target_km) for u in scenario.uavs], dtype=np.int64)
    heads = np.full(len(starts), -1, dtype=np.int64)
    n_col, m = len(starts), p.ants
    if heuristic == "cost-to-go":
        heur = K.HEUR_COST_TO_GO
        ctg, slot = cost_to_go_tables(mesh, targets)  # as the colonies build them
        eps = 0.2 * float(mesh.cost[np.isfinite(mesh.cost)].min())
        shortest = max(int(np.hypot(*(mesh.xy(s) - mesh.xy(t))) / mesh.spacing_km)
                       for s, t in zip(starts, targets, strict=True))
    else:
        heur, eps, shortest = K.HEUR_PAPER, 0.0, 0
        ctg, slot = np.zeros((1, 1, 8), dtype=np.float32), np.zeros(n_col, dtype=np.int64)
    max_steps = step_cap(mesh.nx, mesh.ny, shortest)
    tau_e = np.full((n_col, mesh.n_nodes, 8), p.tau_max, dtype=np.float32)
    tau_p = np.full((n_col, mesh.n_nodes), p.tau_max, dtype=np.float32)
    pheromone = K.pheromone_state(tau_e, tau_p, mesh.nx)  # with Eq. 10's sum over colonies
    rng = np.random.default_rng(0)
    seeds = rng.integers(0, 2**64, size=calls + 1, dtype=np.uint64)
    graph = (mesh.neighbor, mesh.cost, mesh.nx, mesh.spacing_km)
    team = (starts, heads, targets, turn)
    steer = (heur, ctg, slot, eps, p.alpha, p.beta, True)
    rules = (p.rho, p.q, p.tau_min, p.tau_max, K.RULE_BELOW_MEAN, True)
    walks = (np.zeros((1, mesh.n_nodes), dtype=np.int64),
             np.zeros((n_col, m, max_steps + 1), dtype=np.int32),
             np.zeros((n_col, m), dtype=np.int64), np.zeros((n_col, m)))
    found = (np.zeros((n_col, 1, max_steps + 1), dtype=np.int32),
             np.zeros((n_col, 1), dtype=np.int64), np.full((n_col, 1), np.inf),
             np.zeros(n_col, dtype=np.int64), np.empty((calls + 1, n_col)))

    def walk(k):
        K.colony_iterations(graph, team, steer, pheromone, rules, walks,
                            found, (seeds[k:k + 1], k, 0, m, False))
        return int((walks[2] - 1).sum())

    def run():
        walk(0)  # compile or load from the cache
        steps, t0 = 0, time.perf_counter()
        for k in range(1, calls + 1):
            steps += walk(k)
        return steps, time.perf_counter() - t0

    steps, elapsed = with_threads(1, run)
    return {"ant_steps": steps, "seconds": elapsed, "steps_per_s": steps / elapsed,
            "dead_ants_last_call": int(np.isinf(walks[3]).sum())}


# -- quality -----------------------------------------------------------------------------------


def team_cost(plan, mesh) -> float:
    """Sum over UAVs of the chosen node path's mesh cost: what the exact planner minimises
    (Eq. 3 plus the mesh's keep-out term, if any)."""
    total = 0.0
    for u in plan.uavs:
        nodes = u.chosen.nodes
        dirs = [mesh.direction(int(a), int(b)) for a, b in zip(nodes[:-1], nodes[1:],
                                                               strict=True)]
        total += float(sum(mesh.cost[int(a), d] for a, d in zip(nodes[:-1], dirs,
                                                               strict=True)))
    return total


def eq3_cost(plan) -> float:
    """Sum over UAVs of the chosen path's reported cost (model §2, Eq. 3)."""
    return float(sum(u.chosen.cost for u in plan.uavs))


def count_shared(plan) -> int:
    """Shared nodes of the chosen paths over all pairs, a common start or target excepted."""
    total = 0
    paths = [set(u.chosen.nodes.tolist()) for u in plan.uavs]
    ends = [(int(u.chosen.nodes[0]), int(u.chosen.nodes[-1])) for u in plan.uavs]
    for i in range(len(paths)):
        for j in range(i + 1, len(paths)):
            common = paths[i] & paths[j]
            for k in (0, 1):
                if ends[i][k] == ends[j][k]:
                    common.discard(ends[i][k])
            total += len(common)
    return total


def quality(cases) -> dict:
    """``cases``: (label, scenario, seed). Per planner: ratio to the exact team cost."""
    rows = {f"{a}/{h}" if h else a: {"ratios": [], "eq3_ratios": [], "shared": [],
                                      "pairs": [], "status": []} for a, h in PLANNERS}
    for _, scenario, seed in cases:
        mesh = Mesh.from_scenario(scenario)
        exact = plan_team(with_planner(scenario, algorithm="exact"), mesh)
        optimum, optimum_eq3 = team_cost(exact, mesh), eq3_cost(exact)
        for algorithm, heuristic in PLANNERS:
            sc = with_planner(scenario, algorithm=algorithm, heuristic=heuristic)
            plan = plan_team(sc, mesh, seed=seed)
            row = rows[f"{algorithm}/{heuristic}" if heuristic else algorithm]
            row["ratios"].append(team_cost(plan, mesh) / optimum)
            row["eq3_ratios"].append(eq3_cost(plan) / optimum_eq3)
            row["shared"].append(count_shared(plan))
            row["pairs"].append(len({tuple(v.uavs) for v in plan.violations}))
            row["status"].append(plan.status)
    for row in rows.values():
        r = row["ratios"]
        row.update(median=statistics.median(r), worst=max(r),
                   eq3_median=statistics.median(row["eq3_ratios"]),
                   eq3_worst=max(row["eq3_ratios"]), shared_total=sum(row["shared"]),
                   shared_max=max(row["shared"]), pairs_max=max(row["pairs"]),
                   not_ok=sum(1 for s in row["status"] if s != "ok"))
    return rows


# -- report ------------------------------------------------------------------------------------


def verdict(met: bool) -> str:
    return "[green]met[/]" if met else "[bold red]MISSED[/]"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path, help="also write the numbers to this JSON file")
    ap.add_argument("--seeds", type=int, default=10, help="seeds on the paper scenario")
    ap.add_argument("--scenarios", type=int, default=12, help="random scenarios")
    ap.add_argument("--repeats", type=int, default=15, help="timed runs per measurement")
    args = ap.parse_args(argv)

    path = paper_file()
    paper = load_scenario(path)
    threads = numba.get_num_threads()
    load = os.getloadavg()
    console.print(f"scenario {path}  numba threads {threads}  cpus {os.cpu_count()}  "
                  f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")

    planning = time_planning(paper, args.repeats)
    cli = time_cli(path, max(3, args.repeats // 5))
    walk = {h: walk_throughput(paper, h, calls=200) for h in ("cost-to-go", "paper")}
    paper_q = quality([("paper", paper, s) for s in range(1, args.seeds + 1)])
    random_q = quality([(f"random-{s}", random_scenario(s, uavs=(2, 5), threats=(4, 8)),
                         s) for s in range(args.scenarios)])

    default = planning[threads]
    targets = [
        ("plan_team, prepared mesh (median)", default["prepared_mesh_s"] * 1e3, "ms", 20.0,
         "<="),
        ("plan_team, building the mesh (median)", default["with_mesh_s"] * 1e3, "ms", 50.0,
         "<="),
        ("uavplan plan subprocess, warm cache (median)", cli["median_s"], "s", 3.0, "<="),
        ("ant walk, 1 thread, default heuristic", walk["cost-to-go"]["steps_per_s"] / 1e6,
         "M steps/s", 10.0, ">="),
        ("paper scenario, aco/cost-to-go median ratio", paper_q["aco/cost-to-go"]["median"],
         "", 1.02, "<="),
        ("paper scenario, aco/cost-to-go pairs closer than the separation (max)",
         paper_q["aco/cost-to-go"]["pairs_max"], "", 0, "<="),
        ("random scenarios, aco/cost-to-go median ratio", random_q["aco/cost-to-go"]["median"],
         "", 1.05, "<="),
    ]

    t = Table(title="speed (paper scenario, paper parameters)")
    for col in ("measurement", "threads", "median", "best"):
        t.add_column(col, justify="left" if col == "measurement" else "right")
    for n, row in planning.items():
        t.add_row("plan_team, prepared mesh", str(n), f"{row['prepared_mesh_s'] * 1e3:.1f} ms",
                  f"{row['prepared_mesh_best_s'] * 1e3:.1f} ms")
        t.add_row("plan_team, building the mesh", str(n), f"{row['with_mesh_s'] * 1e3:.1f} ms",
                  f"{row['with_mesh_best_s'] * 1e3:.1f} ms")
    t.add_row("uavplan plan (subprocess)", str(threads), f"{cli['median_s']:.2f} s",
              f"{cli['best_s']:.2f} s")
    for h, row in walk.items():
        note = "" if h == "cost-to-go" else " (no target)"
        t.add_row(f"ant walk, heuristic {h}{note}, {row['ant_steps']:,} ant-steps", "1",
                  f"{row['steps_per_s'] / 1e6:.1f} M steps/s", "")
    console.print(t)

    for title, rows in ((f"quality, paper scenario, seeds 1..{args.seeds}", paper_q),
                        (f"quality, {args.scenarios} random scenarios (2-5 UAVs, 4-8 threats)",
                         random_q)):
        t = Table(title=title + ": chosen team cost / exact optimum (mesh cost; Eq. 3 "
                  "reported cost alongside)")
        for col in ("planner", "median", "worst", "Eq. 3 median", "Eq. 3 worst",
                    "shared nodes (total)", "shared (max)", "pairs < sep (max)",
                    "runs not ok"):
            t.add_column(col, justify="left" if col == "planner" else "right")
        for name, row in rows.items():
            t.add_row(name, f"{row['median']:.4f}", f"{row['worst']:.4f}",
                      f"{row['eq3_median']:.4f}", f"{row['eq3_worst']:.4f}",
                      str(row["shared_total"]), str(row["shared_max"]), str(row["pairs_max"]),
                      str(row["not_ok"]))
        console.print(t)

    t = Table(title="targets")
    for col in ("target", "value", "goal", "verdict"):
        t.add_column(col, justify="left" if col in ("target", "verdict") else "right")
    results = []
    for name, value, unit, goal, op in targets:
        met = value <= goal if op == "<=" else value >= goal
        shown = f"{value:.4g} {unit}".strip()
        t.add_row(name, shown, f"{op} {goal:g} {unit}".strip(), verdict(met))
        results.append({"target": name, "value": value, "unit": unit, "goal": goal, "op": op,
                        "met": met})
    console.print(t)
    missed = [r["target"] for r in results if not r["met"]]
    console.print(f"{len(results) - len(missed)} of {len(results)} targets met"
                  + (f"; missed: {'; '.join(missed)}" if missed else ""))

    if args.json:
        args.json.write_text(json.dumps({
            "scenario": str(path), "numba_threads": threads, "cpus": os.cpu_count(),
            "load_average": list(load), "planning": {str(k): v for k, v in planning.items()},
            "cli": cli, "walk": walk, "quality_paper": paper_q,
            "quality_random": random_q, "targets": results,
        }, indent=1) + "\n")
        console.print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
