"""Does the colonies' coupling (Eq. 10's point pheromone) help the space-time planner?

A script, not a test. Plans each case with the default planner twice, the colonies
coupled (as the paper has them) and uncoupled (``AntColonies(coupling=False)``), and
prints per case and in total: the team cost flown over the exact planner's (the lower
bound), the pairs closer than the separation, the closest approach, the km flown inside
threats, the ETA and the plan time.

    python benchmarks/bench_coupling.py [--cases small|large|all] [--json PATH]

``small`` is the crowded suite (10 scenarios) and 10 random ones; ``large`` the 20- and
50-UAV maps of ``uavplan bench``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

from rich.console import Console
from rich.table import Table

from uavplan.aco import AntColonies
from uavplan.bench import large_scenario, with_planner
from uavplan.generate import crossing_scenario, random_scenario
from uavplan.planning import plan_team


def _cost(plan) -> float:
    if not all(u.flown_cost for u in plan.uavs):
        return float("inf")
    return sum(u.flown_cost.total for u in plan.uavs)


def cases(which: str) -> list:
    out = []
    if which in ("small", "all"):
        out += [(f"crowded {s}", crossing_scenario(s)) for s in range(1, 11)]
        out += [(f"random {s}", random_scenario(s, uavs=(2, 6), threats=(4, 10)))
                for s in range(1, 11)]
    if which in ("large", "all"):
        out += [("20 UAVs 201x201", large_scenario(1, 20, 201)),
                ("50 UAVs 301x301", large_scenario(1, 50, 301))]
    return out


def run(name: str, scenario) -> dict:
    bound = _cost(plan_team(with_planner(scenario, algorithm="exact")))
    row = {"case": name}
    for coupled in (True, False):
        planner = AntColonies.from_planner(scenario.planner, coupling=coupled)
        t0 = time.perf_counter()
        plan = plan_team(scenario, planner=planner)
        row["on" if coupled else "off"] = {
            "ratio": _cost(plan) / bound,
            "pairs": len({tuple(v.uavs) for v in plan.violations}),
            "min_separation_km": plan.min_separation_km,
            "threat_km": sum(u.flown_cost.inside_km for u in plan.uavs if u.flown_cost),
            "eta_s": plan.eta_s,
            "plan_s": time.perf_counter() - t0,
        }
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", choices=("small", "large", "all"), default="all")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    plan_team(crossing_scenario(1))  # compile (or load) the kernels first
    rows = [run(name, sc) for name, sc in cases(args.cases)]
    console = Console()
    table = Table(title="coupling on / off (space-time deconfliction, 1 km)")
    for col in ("case", "cost / bound", "pairs < sep", "closest km", "threat km", "ETA s",
                "plan s"):
        table.add_column(col, justify="left" if col == "case" else "right")
    for r in rows:
        on, off = r["on"], r["off"]
        table.add_row(r["case"], *(f"{on[k]:{f}} / {off[k]:{f}}" for k, f in (
            ("ratio", ".4f"), ("pairs", "d"), ("min_separation_km", ".3f"),
            ("threat_km", ".2f"), ("eta_s", ".1f"), ("plan_s", ".2f"))))
    console.print(table)
    for key in ("on", "off"):
        ratios = [r[key]["ratio"] for r in rows]
        console.print(f"coupling {key}: median cost / bound {statistics.median(ratios):.4f}, "
                      f"worst {max(ratios):.4f}, pairs < separation "
                      f"{sum(r[key]['pairs'] for r in rows)}, threat km "
                      f"{sum(r[key]['threat_km'] for r in rows):.2f}, plan time "
                      f"{sum(r[key]['plan_s'] for r in rows):.2f} s")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
