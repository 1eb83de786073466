"""How plan time grows with the number of UAVs and the number of mesh nodes.

A script, not a test. Times ``plan_team`` (mesh built inside, best of ``--repeats``,
median over ``--maps`` seeded maps) for the default planner (space-time), the node
rule, prioritized and exact on
``uavplan.bench.large_scenario`` maps: the first k UAVs of a 40-UAV scenario on a 151 x
151 mesh, then 10 UAVs on meshes of 101 to 301 nodes a side (threats as dense as the
random suite's). Fits ``time ~ c * x**p`` by least squares on log-log axes and prints
the exponents ``p`` as Markdown for the README.

    python benchmarks/bench_scaling.py [--repeats 2] [--maps 3] [--json PATH]

"About linear" is taken as an exponent of at most 1.2; each is printed as met or NOT met.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from uavplan.bench import DEFAULT, NODES, PLANNERS, large_scenario, with_planner
from uavplan.generate import random_scenario
from uavplan.planning import plan_team
from uavplan.scenario import parse_scenario

ROWS = (DEFAULT, NODES, "prioritized", "exact")
UAV_COUNTS = (5, 10, 20, 40)
UAV_SIDE = 151
SIDES = (101, 151, 201, 251, 301)
SIDE_UAVS = 10
LINEAR_MAX = 1.2


def first_uavs(scenario, k: int):
    data = scenario.model_dump(mode="json")
    data["uavs"] = data["uavs"][:k]
    return parse_scenario(data, scenario.name)


def best_s(scenario, planner: str, repeats: int) -> float:
    variant = with_planner(scenario, **PLANNERS[planner])
    return min(plan_team(variant).plan_s for _ in range(repeats))


def exponent(xs, ts) -> float:
    """Least-squares slope of log(t) against log(x)."""
    return float(np.polyfit(np.log(xs), np.log(ts), 1)[0])


def run(repeats: int, n_maps: int) -> dict:
    for planner in ROWS:  # loads the numba cache
        plan_team(with_planner(random_scenario(1), **PLANNERS[planner]))
    seeds = range(1, n_maps + 1)
    teams = [large_scenario(s, max(UAV_COUNTS), UAV_SIDE) for s in seeds]
    by_uavs = {p: [float(np.median([best_s(first_uavs(t, k), p, repeats) for t in teams]))
                   for k in UAV_COUNTS] for p in ROWS}
    maps = [[large_scenario(s, SIDE_UAVS, side) for s in seeds] for side in SIDES]
    by_nodes = {p: [float(np.median([best_s(sc, p, repeats) for sc in m])) for m in maps]
                for p in ROWS}
    nodes = [side * side for side in SIDES]
    return {
        "maps": n_maps, "repeats": repeats,
        "uav_counts": list(UAV_COUNTS), "uav_mesh_side": UAV_SIDE, "plan_s_by_uavs": by_uavs,
        "mesh_nodes": nodes, "mesh_uavs": SIDE_UAVS, "plan_s_by_nodes": by_nodes,
        "exponent_uavs": {p: exponent(UAV_COUNTS, by_uavs[p]) for p in ROWS},
        "exponent_nodes": {p: exponent(nodes, by_nodes[p]) for p in ROWS},
    }


def markdown(res: dict) -> str:
    lines = [f"Plan time (s, median of {res['maps']} maps) against the number of UAVs, "
             f"{res['uav_mesh_side']} x {res['uav_mesh_side']} mesh:", "",
             "| planner | " + " | ".join(f"{k} UAVs" for k in res["uav_counts"])
             + " | exponent |",
             "|---|" + "---:|" * (len(res["uav_counts"]) + 1)]
    for p in ROWS:
        ts = " | ".join(f"{t:.3f}" for t in res["plan_s_by_uavs"][p])
        lines.append(f"| {p} | {ts} | {res['exponent_uavs'][p]:.2f} |")
    lines += ["", f"Plan time (s, median of {res['maps']} maps) against the number of mesh "
              f"nodes, {res['mesh_uavs']} UAVs:",
              "", "| planner | " + " | ".join(f"{n:,} nodes" for n in res["mesh_nodes"])
              + " | exponent |", "|---|" + "---:|" * (len(res["mesh_nodes"]) + 1)]
    for p in ROWS:
        ts = " | ".join(f"{t:.3f}" for t in res["plan_s_by_nodes"][p])
        lines.append(f"| {p} | {ts} | {res['exponent_nodes'][p]:.2f} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--maps", type=int, default=3)
    ap.add_argument("--json", help="write the numbers to this file")
    args = ap.parse_args()
    res = run(args.repeats, args.maps)
    print(markdown(res))
    print()
    for axis in ("uavs", "nodes"):
        for p in ROWS:
            e = res[f"exponent_{axis}"][p]
            verdict = "met" if e <= LINEAR_MAX else "NOT met"
            print(f"{verdict}: {p} plan time ~ {axis}^{e:.2f} (about linear: <= {LINEAR_MAX})")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(res, fh, indent=1)


if __name__ == "__main__":
    main()
