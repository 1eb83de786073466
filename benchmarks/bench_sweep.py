"""Sweep throughput on Dask: missions per second with 1 and 2 local workers, and the
per-item overhead of the Dask path against a plain in-process loop.

    python benchmarks/bench_sweep.py [--items 40] [--repeat 3] [--json out.json]

The items are whole missions on random scenarios (about 50 ms each). The plain loop does
what the sweep does per item (random scenario, mesh, exact bound, mission) in this process;
the Dask path is ``uavplan.sweep.run_items`` writing one parquet part per item. Every
process, workers included, uses one numba thread, so one worker and the loop use the same
compute, and the workers run as ``uavplan sweep``'s local cluster's do
(``uavplan.sweep.LOCAL_CLUSTER_CONFIG``). Times are the best of ``--repeat`` interleaved
runs, after a warm-up.
"""

from __future__ import annotations

import os

os.environ["NUMBA_NUM_THREADS"] = "1"  # before numba loads, here and in the workers

import argparse  # noqa: E402
import contextlib  # noqa: E402
import json  # noqa: E402
import logging  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import dask  # noqa: E402
from distributed import Client, LocalCluster  # noqa: E402

from uavplan import sweep as sw  # noqa: E402


def bench_sweep(items: int) -> sw.Sweep:
    return sw.parse_sweep({
        "name": "bench-missions",
        "generator": {
            "region": {"width_km": 60, "height_km": 60}, "uavs": 6, "threats": [3, 5],
            "radius_km": [3, 6], "popups": [1, 2], "popup_time_s": [10, 60],
            "planner": {"ants": 20, "iterations": 20},
        },
        "run": "mission",
        "seeds": items,
    }, "bench")


def plain_loop(spec: sw.Sweep, items: list[sw.Item]) -> list[dict]:
    """The sweep's work, item by item, in this process: as on a worker, each item builds
    its one mesh and computes the exact bound on it."""
    rows = []
    for it in items:  # one item per seed, so one scenario each
        data = spec.scenario_data(spec.base_scenario(it.seed), it)
        rows.append(sw.run_item(it, spec.run, data))
    return rows


def dask_path(client: Client, spec: sw.Sweep, items: list[sw.Item], folder: Path) -> list:
    out = Path(tempfile.mkdtemp(dir=folder)) / "results.parquet"
    store = sw.results_store(out, spec)
    return list(sw.run_items(client, spec, items, store))


def compared(rows: list[dict]) -> list[dict]:
    keep = [{k: v for k, v in r.items() if k not in sw.TIMING_COLUMNS} for r in rows]
    return sorted(keep, key=lambda r: r["index"])


def machine_parallelism() -> float:
    """How many times the work of one busy process two of them do at once (2.0 on two idle
    cores; less when others share the machine), to read the scaling efficiency against."""
    cmd = [sys.executable, "-c", "sum(range(4 * 10**7))"]

    def wall(n: int) -> float:
        t0 = time.perf_counter()
        for p in [subprocess.Popen(cmd) for _ in range(n)]:
            p.wait()
        return time.perf_counter() - t0

    return 2 * wall(1) / wall(2)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--items", type=int, default=40, help="missions per run")
    ap.add_argument("--repeat", type=int, default=3, help="runs per measurement (best kept)")
    ap.add_argument("--json", type=Path, help="write the numbers here")
    args = ap.parse_args()

    load_before = os.getloadavg()[0]
    parallelism = machine_parallelism()
    spec = bench_sweep(args.items + 2)
    warm, items = spec.items()[:2], spec.items()[2:]
    plain_loop(spec, warm)
    times: dict[str, list[float]] = {"loop": [], "dask1": [], "dask2": []}
    same = True
    # as uavplan sweep starts its local cluster (see sweep.LOCAL_CLUSTER_CONFIG)
    with tempfile.TemporaryDirectory() as tmp, contextlib.ExitStack() as stack:
        with dask.config.set(sw.LOCAL_CLUSTER_CONFIG):
            clients = {w: stack.enter_context(Client(stack.enter_context(LocalCluster(
                n_workers=w, threads_per_worker=1, processes=True,
                dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)),
                set_as_default=False)) for w in (1, 2)}
        for client in clients.values():
            client.run(plain_loop, spec, warm)  # load the kernels in every worker
        for _ in range(args.repeat):  # interleaved, so that load from elsewhere hits all
            t0 = time.perf_counter()
            loop_rows = plain_loop(spec, items)
            times["loop"].append(time.perf_counter() - t0)
            for w, client in clients.items():
                t0 = time.perf_counter()
                rows = dask_path(client, spec, items, Path(tmp))
                times[f"dask{w}"].append(time.perf_counter() - t0)
                same &= compared(rows) == compared(loop_rows)
    loop_s = min(times["loop"])
    item_s = sum(r["item_s"] for r in loop_rows) / len(loop_rows)
    results = {"items": len(items), "item_mean_s": item_s, "loop_s": loop_s,
               "dask1_s": min(times["dask1"]), "dask2_s": min(times["dask2"]),
               "runs_s": times}
    n = len(items)
    rate = {w: n / results[f"dask{w}_s"] for w in (1, 2)}
    overhead_s = (results["dask1_s"] - loop_s) / n
    results.update({
        "loop_missions_per_s": n / loop_s,
        "dask1_missions_per_s": rate[1], "dask2_missions_per_s": rate[2],
        "scaling_efficiency": rate[2] / (2 * rate[1]),
        "overhead_per_item_s": overhead_s,
        "overhead_fraction": overhead_s / (loop_s / n),
        "rows_equal": same,
        "load_1min": [load_before, os.getloadavg()[0]],  # the machine may be shared
        "machine_parallelism_2_processes": parallelism,
    })

    print(f"{n} missions, mean item time {item_s * 1000:.1f} ms (in-process)")
    print(f"{'path':<22}{'wall s':>9}{'missions/s':>12}")
    print(f"{'plain loop':<22}{loop_s:>9.2f}{n / loop_s:>12.1f}")
    for w in (1, 2):
        print(f"{f'dask, {w} worker(s)':<22}{results[f'dask{w}_s']:>9.2f}{rate[w]:>12.1f}")
    print(f"scaling efficiency 1 -> 2 workers: {results['scaling_efficiency']:.0%}")
    print(f"dask overhead per item (1 worker vs loop): {overhead_s * 1000:+.1f} ms "
          f"({results['overhead_fraction']:+.0%} of an item; target at most +20%)")
    print(f"rows equal to the loop's: {'yes' if same else 'NO'}")
    print(f"load average before/after: {load_before:.2f} / {os.getloadavg()[0]:.2f} "
          f"on {os.cpu_count()} cores; two busy processes did {parallelism:.2f}x the work "
          "of one (the ceiling of 2-worker scaling here)")
    if args.json:
        args.json.write_text(json.dumps(results, indent=1) + "\n")
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
