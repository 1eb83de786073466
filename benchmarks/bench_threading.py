"""numba's threading layers and OpenMP wait policies side by side, idle and loaded.

Run: ``python benchmarks/bench_threading.py [--rounds N] [--config NAME ...] [--json PATH]``.

Each configuration is a set of environment variables, given to its own worker process
(the threading runtime reads them when it loads, once per process); an explicit setting
wins over uavplan's own, so every configuration is what it says. The workers stay up and
are asked for one round each in turn, ``--rounds`` times, first with the machine as it
is ("idle") and then with one CPU-bound background process running ("loaded"): every
configuration meets the same spells of a shared machine. A round times, on 1 and on 2
numba threads, the paper scenario's plan (median of 5), the colonies' solve of 3 crowded
scenarios (8-12 UAVs) and of the 20-UAV map of ``uavplan bench --suite threads``, and
one paper mission's replans on 2 threads. The table gives each configuration's median
over the rounds, of the times and of the ratios taken within each round; the load
average is the highest seen.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from contextlib import ExitStack, nullcontext

from rich.console import Console
from rich.table import Table

#: name -> environment of the worker; "uavplan" sets nothing (uavplan's own choice).
CONFIGS = {
    "uavplan": {},
    "omp, libgomp's default (300k spins)": {"NUMBA_THREADING_LAYER": "omp",
                                            "GOMP_SPINCOUNT": "300000"},
    "omp, passive": {"NUMBA_THREADING_LAYER": "omp", "OMP_WAIT_POLICY": "passive"},
    **{f"omp, passive, {k}k spins": {"NUMBA_THREADING_LAYER": "omp",
                                     "OMP_WAIT_POLICY": "passive",
                                     "GOMP_SPINCOUNT": str(1000 * k)} for k in (1, 2, 3, 10)},
    "tbb": {"NUMBA_THREADING_LAYER": "tbb"},
    "workqueue": {"NUMBA_THREADING_LAYER": "workqueue"},
}
#: What uavplan's runtime set-up changes; cleared in the workers' environments.
_RUNTIME_VARS = ("NUMBA_THREADING_LAYER", "OMP_WAIT_POLICY", "GOMP_SPINCOUNT",
                 "KMP_BLOCKTIME", "NUMBA_NUM_THREADS")
CONDITIONS = ("idle", "loaded")


# -- the worker ----------------------------------------------------------------------------------


def _worker() -> None:
    """Answer each line on stdin with one round's times, as a JSON line."""
    if os.environ.get("NUMBA_THREADING_LAYER") == "tbb":
        # PyPI's tbb puts libtbb in the environment's lib/, off the loader's path in a venv:
        # loaded first, it is found by name when numba loads its tbb layer
        import ctypes

        lib = os.path.join(sys.prefix, "lib", "libtbb.so.12")
        if os.path.exists(lib):
            ctypes.CDLL(lib, mode=ctypes.RTLD_GLOBAL)
    import numba
    import numpy as np

    from uavplan.bench import THREADS_LARGE_CASE, _colony_solver, large_scenario
    from uavplan.generate import crossing_scenario
    from uavplan.mission import simulate
    from uavplan.planning import plan_team
    from uavplan.scenario import builtin_scenario

    paper = builtin_scenario("paper_three_uav")
    solvers = {"crowded": [_colony_solver(crossing_scenario(s), s) for s in (1, 2, 3)],
               "20 UAVs": [_colony_solver(large_scenario(1, *THREADS_LARGE_CASE), 1)]}
    counts = (1, 2)

    def one_round() -> dict:
        out = {}
        for n in counts:
            numba.set_num_threads(n)
            out[f"plan_ms_{n}"] = 1e3 * statistics.median(
                plan_team(paper, seed=s).plan_s for s in range(1, 6))
            for name, group in solvers.items():
                out[f"solve_ms_{name}_{n}"] = 1e3 * sum(solve() for solve in group)
        m = simulate(paper, seed=1)
        out["replan_ms_2"] = 1e3 * float(np.median(
            [e.compute_s for e in m.events if e.kind == "replan"]))
        return out

    one_round()  # loads the numba cache, starts the threads
    print(json.dumps({"layer": numba.threading_layer()}), flush=True)
    for _ in sys.stdin:
        print(json.dumps(one_round()), flush=True)


# -- the parent ----------------------------------------------------------------------------------


def _start(env_changes: dict) -> subprocess.Popen:
    env = {k: v for k, v in os.environ.items() if k not in _RUNTIME_VARS}
    env.update(env_changes)
    return subprocess.Popen([sys.executable, __file__, "--worker"], env=env, text=True,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE)


def _ask(worker: subprocess.Popen) -> dict:
    worker.stdin.write("round\n")
    worker.stdin.flush()
    return json.loads(worker.stdout.readline())


def run(names: list[str], rounds: int) -> dict:
    from uavplan.bench import cpu_load

    layers, load, skipped = {}, dict.fromkeys(CONDITIONS, 0.0), []
    with ExitStack() as stack:
        workers = {}
        for name in names:  # one at a time: their warm-ups would crowd each other
            w = _start(CONFIGS[name])
            stack.callback(w.kill)
            line = w.stdout.readline()
            if line:
                workers[name] = w
                layers[name] = json.loads(line)["layer"]
            else:  # e.g. tbb not installed; the worker's error is on stderr
                skipped.append(name)
        names = list(workers)
        rounds_of = {(n, c): [] for n in names for c in CONDITIONS}
        for cond in CONDITIONS:
            with cpu_load() if cond == "loaded" else nullcontext():
                time.sleep(1.0)  # lets the load average see the background process
                for r in range(rounds):
                    order = names if r % 2 == 0 else names[::-1]
                    for name in order:
                        time.sleep(0.1)  # the previous worker's threads go to sleep
                        rounds_of[(name, cond)].append(_ask(workers[name]))
                    load[cond] = max(load[cond], os.getloadavg()[0])
    rows = []
    for (name, cond), rs in rounds_of.items():
        def med(key, rs=rs):
            return statistics.median(r[key] for r in rs)

        def ratio(a, b, rs=rs):
            return statistics.median(r[a] / r[b] for r in rs)

        rows.append({
            "config": name, "layer": layers[name], "condition": cond, "rounds": len(rs),
            "plan_ms_1": med("plan_ms_1"), "plan_ms_2": med("plan_ms_2"),
            "plan_2_over_1": ratio("plan_ms_2", "plan_ms_1"),
            "replan_ms_2": med("replan_ms_2"),
            **{f"solve_speedup_{g}": ratio(f"solve_ms_{g}_1", f"solve_ms_{g}_2")
               for g in ("crowded", "20 UAVs")},
            **{f"solve_ms_{g}_{n}": med(f"solve_ms_{g}_{n}")
               for g in ("crowded", "20 UAVs") for n in (1, 2)},
            "load_1min_max": load[cond],
        })
    return {"rounds": rounds, "rows": rows, "skipped": skipped}


def show(res: dict) -> None:
    con = Console(width=160, highlight=False)
    t = Table(title=f"threading configurations, median of {res['rounds']} rounds "
                    "(python benchmarks/bench_threading.py)")
    cols = ("configuration", "layer", "condition", "paper plan ms, 1 thr", "2 thr", "2/1",
            "replan ms", "crowded solve ms", "speed-up", "20-UAV solve ms", "speed-up",
            "load")
    for c in cols:
        t.add_column(c, justify="left" if c in cols[:3] else "right")
    for r in res["rows"]:
        t.add_row(
            r["config"], r["layer"], r["condition"], f"{r['plan_ms_1']:.1f}",
            f"{r['plan_ms_2']:.1f}", f"{r['plan_2_over_1']:.2f}", f"{r['replan_ms_2']:.1f}",
            f"{r['solve_ms_crowded_1']:.1f} -> {r['solve_ms_crowded_2']:.1f}",
            f"{r['solve_speedup_crowded']:.2f}x",
            f"{r['solve_ms_20 UAVs_1']:.1f} -> {r['solve_ms_20 UAVs_2']:.1f}",
            f"{r['solve_speedup_20 UAVs']:.2f}x", f"{r['load_1min_max']:.2f}",
        )
    con.print(t)
    for name in res["skipped"]:
        con.print(f"skipped: {name} (its worker did not start; see its error above)")


def main() -> None:
    if sys.argv[1:] == ["--worker"]:
        _worker()
        return
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--config", action="append", choices=list(CONFIGS),
                    help="a configuration to run (repeat; default: all)")
    ap.add_argument("--json", type=str, default=None)
    args = ap.parse_args()
    res = run(args.config or list(CONFIGS), args.rounds)
    show(res)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=2)


if __name__ == "__main__":
    main()
