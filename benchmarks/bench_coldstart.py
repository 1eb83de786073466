"""The first ``uavplan demo`` after installing, and the kernels its compilation goes to.

Run: ``python benchmarks/bench_coldstart.py [--top N] [--json PATH]``.

A fresh install has an empty numba cache; nearly all of a first run's extra time is
numba compiling uavplan's kernels, so this script empties the cache, not the install:
``NUMBA_CACHE_DIR`` points at a new, empty folder (the user's cache is left alone). It
runs ``uavplan demo`` in a subprocess three times with that cache, timing each from
process start to exit and reading the demo's own "simulated in" line: cold, then again
(a cold run's replans can run out of time while they compile, so the second run may
take paths the first did not and compile those kernels), then warm. numba's
``numba:compile`` events (one per kernel and signature compiled; a kernel compiles the
kernels it calls inside its own event) give each uavplan kernel's signatures, its own
compile time (its code and the numba library code compiled for it) and the time with
the uavplan kernels it calls. These are the demo's own process: on a first run with two
CPUs a helper process compiles the searches' kernels (colonies, scheduler, timed search,
exact searches) into the cache meanwhile (``uavplan._warm``), and its compilations are
not in the table. Target: cold <= 30 s.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from rich.console import Console
from rich.table import Table

COLD_MAX_S = 30.0
NOTICE = "compiling kernels, first run only"

#: Run in the subprocess: ``uavplan demo`` with a recorder of compile events.
_CHILD = """\
import json, sys, threading, time
from numba.core import event

class Recorder(event.Listener):
    def __init__(self):
        self.local = threading.local()
        self.rows = []

    def on_start(self, ev):
        f = ev.data["dispatcher"].py_func
        stack = self.local.__dict__.setdefault("stack", [])
        owner = f"{f.__module__}.{f.__qualname__}"
        if not owner.startswith("uavplan.") and stack:
            owner = stack[-1][2]  # numba's own code, compiled for a uavplan kernel
        stack.append([time.perf_counter(), 0.0, owner, f"{f.__module__}.{f.__qualname__}"])

    def on_end(self, ev):
        t0, inner, owner, kernel = self.local.stack.pop()
        total = time.perf_counter() - t0
        if self.local.stack:
            self.local.stack[-1][1] += total
        self.rows.append({"kernel": kernel, "owner": owner,
                          "signature": str(tuple(ev.data["args"])),
                          "total_s": total, "self_s": total - inner,
                          "outermost": not self.local.stack})

rec = Recorder()
event.register("numba:compile", rec)
from uavplan.cli import app
try:
    app(["demo", "--out", sys.argv[2]], standalone_mode=False)
finally:
    with open(sys.argv[1], "w") as f:
        json.dump(rec.rows, f)
"""


def run_demo(cache: Path, work: Path, label: str) -> dict:
    """One ``uavplan demo`` with the numba cache in ``cache``: seconds and compile events."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    events = work / f"{label}-compiles.json"
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", _CHILD, str(events), str(work / label)],
                          env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{label} demo failed:\n{proc.stderr[-2000:]}")
    simulated = re.search(r"simulated in ([0-9.]+) s", proc.stdout)
    return {"wall_s": wall, "simulated_s": float(simulated.group(1)) if simulated else None,
            "compiles": json.loads(events.read_text()), "stderr": proc.stderr}


def by_kernel(compiles: list[dict]) -> list[dict]:
    """uavplan's kernels, most costly first: their signatures, their own compile time
    (``own_s``: their own code and the numba library code compiled for it, without the
    other uavplan kernels they call) and the time with those (``total_s``)."""
    rows = {}
    for c in compiles:
        r = rows.setdefault(c["owner"], {"kernel": c["owner"], "signatures": [],
                                         "own_s": 0.0, "total_s": 0.0})
        r["own_s"] += c["self_s"]
        if c["kernel"] == c["owner"]:
            r["signatures"].append(c["signature"])
            r["total_s"] += c["total_s"]
    return sorted(rows.values(), key=lambda r: -r["own_s"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--top", type=int, default=25, help="kernels in the table")
    ap.add_argument("--json", type=str, default=None)
    args = ap.parse_args()
    con = Console(width=150, highlight=False)
    labels = ("cold", "second", "warm")
    with tempfile.TemporaryDirectory(prefix="uavplan-coldstart-") as tmp:
        work = Path(tmp)
        cache = work / "numba-cache"
        cache.mkdir()
        runs = {label: run_demo(cache, work, label) for label in labels}
    compiles = runs["cold"]["compiles"] + runs["second"]["compiles"]
    kernels = by_kernel(compiles)
    t = Table(title="uavplan demo, empty numba cache: compile time per kernel, first two runs "
                    "(python benchmarks/bench_coldstart.py)")
    for col in ("kernel", "signatures", "own s", "with the kernels it calls s"):
        t.add_column(col, justify="left" if col == "kernel" else "right")
    for r in kernels[: args.top]:
        t.add_row(r["kernel"].removeprefix("uavplan."), str(len(r["signatures"])),
                  f"{r['own_s']:.2f}", f"{r['total_s']:.2f}")
    con.print(t)
    for label, r in runs.items():
        spent = sum(c["total_s"] for c in r["compiles"] if c["outermost"])
        shown = "shown" if NOTICE in r["stderr"] else "not shown"
        con.print(f"{label}: uavplan demo {r['wall_s']:.1f} s, mission simulated in "
                  f"{r['simulated_s']} s, {len(r['compiles'])} signature(s) compiled in "
                  f"{spent:.1f} s, compile notice {shown}")
    cold, warm = runs["cold"]["wall_s"], runs["warm"]["wall_s"]
    con.print(f"{'met' if cold <= COLD_MAX_S else 'NOT met'}: cold uavplan demo {cold:.1f} s "
              f"<= {COLD_MAX_S:.0f} s (warm {warm:.1f} s), load average "
              f"{os.getloadavg()[0]:.1f}")
    if args.json:
        res = {label: {k: v for k, v in r.items() if k != "stderr"} for label, r in runs.items()}
        res.update(kernels=kernels, load_1min=os.getloadavg()[0])
        Path(args.json).write_text(json.dumps(res, indent=2))

if __name__ == "__main__":
    main()
