"""Mission benchmark: replanning compute time, whole-mission time, and what replanning buys.

Run: ``python benchmarks/bench_mission.py [--runs N] [--json PATH]``. Prints a table;
with ``--json`` writes the numbers. Times are in-process with a warm numba cache (one
untimed mission first).
"""

from __future__ import annotations

import argparse
import json
import statistics

from rich.console import Console
from rich.table import Table

from uavplan.mission import simulate
from uavplan.scenario import builtin_scenario

TARGETS = {"replan_ms_median": 20.0, "mission_s": 2.0}


def run(runs: int) -> dict:
    sc = builtin_scenario("paper_three_uav")
    simulate(sc)  # warm-up: loads the numba cache
    rows = {}
    modes = (("warm start", {"warm_start": True}), ("cold start", {"warm_start": False}))
    for label, kwargs in modes:
        replan_ms, mission_s, spread, sep, flown, cost = [], [], [], [], [], []
        for seed in range(runs):
            m = simulate(sc, seed=seed + 1, **kwargs)
            replan_ms += [e.compute_s * 1000 for e in m.events if e.kind == "replan"]
            mission_s.append(m.simulate_s)
            spread.append(m.arrival_spread_s)
            sep.append(m.min_separation_km)
            flown.append(sum(u.threat_flown for u in m.uavs))
            cost.append(sum(u.chosen.cost for u in m.plans[-1][2].uavs))
        rows[label] = {
            "replan_ms_median": statistics.median(replan_ms),
            "replan_ms_max": max(replan_ms),
            "replans": len(replan_ms),
            "mission_s_median": statistics.median(mission_s),
            "arrival_spread_s_max": max(spread),
            "min_separation_km_min": min(sep),
            "threat_flown_median": statistics.median(flown),
            "final_plan_cost_median": statistics.median(cost),
        }
    # the same missions without replanning: the pre-plan flown through the pop-ups
    flown = [sum(u.threat_flown for u in simulate(sc, seed=s + 1, replan=False).uavs)
             for s in range(runs)]
    rows["no replanning"] = {"threat_flown_median": statistics.median(flown)}
    return {"scenario": sc.name, "runs": runs, "rows": rows, "targets": TARGETS}


def show(res: dict) -> None:
    con = Console(width=150)
    t = Table(title=f"paper mission, {res['runs']} seeds (python benchmarks/bench_mission.py)")
    cols = ["", "replan ms median", "replan ms max", "mission s median", "arrival spread s max",
            "closest approach km", "threat flown median", "final plan cost median"]
    for c in cols:
        t.add_column(c, justify="right" if c else "left")
    keys = ["replan_ms_median", "replan_ms_max", "mission_s_median", "arrival_spread_s_max",
            "min_separation_km_min", "threat_flown_median", "final_plan_cost_median"]
    for label, row in res["rows"].items():
        t.add_row(label, *[f"{row[k]:.3f}" if k in row else "-" for k in keys])
    con.print(t)
    warm = res["rows"]["warm start"]
    for key, limit in (("replan_ms_median", TARGETS["replan_ms_median"]),
                       ("mission_s_median", TARGETS["mission_s"])):
        ok = warm[key] <= limit
        con.print(f"target {key} <= {limit}: {'met' if ok else 'NOT met'} ({warm[key]:.3f})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--json", type=str, default=None)
    args = ap.parse_args()
    res = run(args.runs)
    show(res)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=1)


if __name__ == "__main__":
    main()
