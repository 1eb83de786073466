"""Reliability figures for docs/reliability.md: hostile cases, soak, deadline.

Run: ``python benchmarks/reliability.py [--soak N] [--json PATH]``. The fuzz counts come
from ``pytest tests/test_fuzz_scenario.py tests/test_fuzz_outputs.py
--hypothesis-show-statistics``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from rich.console import Console
from rich.table import Table

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from test_hardening import SOAK, _rss_mib  # noqa: E402
from test_hostile import CASES  # noqa: E402

from uavplan.generate import random_scenario  # noqa: E402
from uavplan.mission import simulate  # noqa: E402
from uavplan.planning import plan_team  # noqa: E402
from uavplan.scenario import builtin_scenario, parse_scenario  # noqa: E402


def hostile() -> list[dict]:
    rows = []
    for name in sorted(CASES):
        sc = parse_scenario(CASES[name], name)
        plan = plan_team(sc)
        mission = simulate(sc)
        rows.append({
            "case": name,
            "plan_status": plan.status,
            "uav_statuses": sorted({u.status for u in plan.uavs}),
            "shared_nodes": plan.shared_nodes,
            "notes": len(plan.notes),
            "mission": mission.status,
            "replans": mission.replans,
            "detections": sum(e.kind == "detect" for e in mission.events),
            "arrived": sum(u.status == "arrived" for u in mission.uavs),
            "uavs": len(mission.uavs),
        })
    return rows


def soak(n: int) -> dict:
    for seed in range(10):
        simulate(random_scenario(10_000 + seed, **SOAK))
    before = _rss_mib()
    tic = time.perf_counter()
    arrived = aborted = replans = 0
    for seed in range(n):
        m = simulate(random_scenario(seed, **SOAK))
        arrived += sum(u.status == "arrived" for u in m.uavs)
        aborted += sum(u.status == "aborted" for u in m.uavs)
        replans += m.replans
    return {"missions": n, "seconds": time.perf_counter() - tic, "rss_before_mib": before,
            "rss_after_mib": _rss_mib(), "arrived": arrived, "aborted": aborted,
            "replans": replans}


def deadline(limit_s: float = 0.5) -> dict:
    data = builtin_scenario("paper_three_uav").model_dump(mode="json")
    data["planner"].update(ants=20_000, iterations=50, time_limit_s=limit_s)
    sc = parse_scenario(data, "huge")
    plan_team(sc)  # warm-up
    tic = time.perf_counter()
    plan = plan_team(sc)
    took = time.perf_counter() - tic
    return {"limit_s": limit_s, "took_s": took, "ratio": took / limit_s, "status": plan.status}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--soak", type=int, default=200)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    con = Console(width=120)
    rows = hostile()
    t = Table(title="hostile geometry (python benchmarks/reliability.py)")
    for c in rows[0]:
        t.add_column(c)
    for r in rows:
        t.add_row(*[", ".join(v) if isinstance(v, list) else str(v) for v in r.values()])
    con.print(t)
    s = soak(args.soak)
    con.print(f"soak: {s['missions']} missions in {s['seconds']:.1f} s, resident memory "
              f"{s['rss_before_mib']:.1f} -> {s['rss_after_mib']:.1f} MiB "
              f"(+{s['rss_after_mib'] - s['rss_before_mib']:.1f}), UAVs arrived "
              f"{s['arrived']}, aborted {s['aborted']}, replans {s['replans']}")
    d = deadline()
    con.print(f"deadline: time_limit_s {d['limit_s']} with 20,000 ants took {d['took_s']:.3f} s "
              f"({d['ratio']:.2f}x the limit), status {d['status']}")
    con.print(f"machine: {os.cpu_count()} cores")
    if args.json:
        Path(args.json).write_text(json.dumps({"hostile": rows, "soak": s, "deadline": d},
                                              indent=1))


if __name__ == "__main__":
    main()
