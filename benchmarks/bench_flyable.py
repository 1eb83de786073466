"""Flyable trajectories: the smoother with shortcuts and a bank limit against today's.

A script, not a test. Each scenario is planned with ``plan_team``; then every candidate
path of every UAV is smoothed twice: as ``plan_team`` does it (corner fillets of
``min_turn_radius_km``), and as flown with shortcuts and the UAV's turn limit
(``FlownPath.plan``, the speed for the middle of its window, the trajectory at that
speed). It prints the time per path of each, what the second adds to the plan time, the
flown length over the mesh length and the turns before and after shortcutting; then, on
the small fixed-wing class (18-30 m/s, 30 degrees of bank), the share of chosen
trajectories that are flyable at the speed ``plan_team`` assigned them.

    python benchmarks/bench_flyable.py [--json PATH] [--seeds 5] [--repeats 3]
                                       [--suites random crowded] [--runs 5]

``--suites`` adds the flyable shares of the benchmark suites scaled to the small
fixed-wing class (positions and radii x 0.1, 18-30 m/s, 30 degrees). Times are wall
clock on whatever else the machine is doing: indicative only.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from uavplan.bench import _suite_scenarios, large_scenario
from uavplan.flight import FlownPath, Timing, TurnLimit, envelope, verdict
from uavplan.mesh import Mesh
from uavplan.planning import plan_team
from uavplan.scenario import builtin_scenario, parse_scenario
from uavplan.smoothing import merge_collinear, smooth_path

console = Console(highlight=False, width=132)

SMALL_SCALE = 0.1
SMALL_SPEED_MPS = (18.0, 30.0)
SMALL_BANK_DEG = 30.0


def small_fixed_wing(scenario):
    """A scenario scaled to the small fixed-wing class: positions, radii, the mesh spacing
    and the sensor range x 0.1; speeds 18-30 m/s; 30 degrees of bank."""
    d = scenario.model_dump(mode="json")
    k = SMALL_SCALE
    for key in ("width_km", "height_km", "spacing_km"):
        d["region"][key] *= k
    for t in d["threats"] + d["popup_threats"]:
        t["center_km"] = [c * k for c in t["center_km"]]
        t["radius_km"] *= k
    for u in d["threat_updates"]:
        if u["radius_km"] is not None:
            u["radius_km"] *= k
    for u in d["uavs"]:
        u["start_km"] = [c * k for c in u["start_km"]]
        u["target_km"] = [c * k for c in u["target_km"]]
        u["speed_mps"] = list(SMALL_SPEED_MPS)
        u["max_bank_deg"] = SMALL_BANK_DEG
        u.pop("min_turn_radius_km", None)
    d["simulation"]["sensor_range_km"] *= k
    return parse_scenario(d, f"{scenario.name}-small")


def with_seed(scenario, seed: int):
    d = scenario.model_dump(mode="json")
    d["planner"]["seed"] = seed
    return parse_scenario(d, scenario.name)


def turns(points) -> int:
    return max(len(merge_collinear(points)) - 2, 0)


def best_s(fn, repeats: int) -> float:
    """The best of ``repeats`` wall times of ``fn()`` after one warm-up call."""
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


# -- the smoother alone --------------------------------------------------------------------------


def smoother_row(name: str, scenario, repeats: int) -> dict:
    """Time per path and shape of today's smoothing and of shortcut + turn-limited smoothing,
    over every candidate of a ``plan_team`` plan."""
    mesh = Mesh.from_scenario(scenario)
    plan = plan_team(scenario, mesh)
    limits = {u.id: TurnLimit.of(u) for u in scenario.uavs}
    cands = [(c, spec.id, spec.min_turn_radius_km)
             for u, spec in zip(plan.uavs, scenario.uavs, strict=True) for c in u.candidates]

    def today():
        return [smooth_path(c.waypoints_km, r) for c, _, r in cands]

    def flown():
        out = []
        for c, uid, _ in cands:
            path = FlownPath.plan(c.waypoints_km, mesh, limits[uid], scenario.planner.shortcut)
            lo, hi = path.window_s()
            out.append((path, path.trajectory(path.speed_for(0.5 * (lo + hi)))))
        return out

    t_today = best_s(today, repeats)
    t_flown = best_s(flown, repeats)
    old, new = today(), flown()
    mesh_km = np.array([c.length_km for c, _, _ in cands])
    return {
        "scenario": name, "uavs": len(scenario.uavs), "paths": len(cands),
        "plan_s": plan.plan_s,
        "today_ms_per_path": t_today / len(cands) * 1e3,
        "flown_ms_per_path": t_flown / len(cands) * 1e3,
        "added_share_of_plan": (t_flown - t_today) / plan.plan_s,
        "today_length_ratio": float(np.mean([t.length_km for t in old] / mesh_km)),
        "flown_length_ratio": float(np.mean([t.length_km for _, t in new] / mesh_km)),
        "flown_length_ratio_min": float(np.min([t.length_km for _, t in new] / mesh_km)),
        "turns_before": float(np.mean([turns(c.waypoints_km) for c, _, _ in cands])),
        "turns_after": float(np.mean([turns(p.corners_km) for p, _ in new])),
    }


# -- flyable shares ------------------------------------------------------------------------------

VARIANTS = ("today", "bank-limited arcs", "shortcut + bank-limited arcs")


def flyable_counts(scenario) -> dict:
    """For each UAV of one ``plan_team`` plan, at the speed it was assigned: whether today's
    trajectory, the mesh path with arcs of ``r(v)``, and its shortcut with arcs of ``r(v)``
    are flyable (holding loops left out of the last two), and the bank each needs."""
    mesh = Mesh.from_scenario(scenario)
    plan = plan_team(scenario, mesh)
    out = {v: {"flyable": 0, "total": 0, "banks": []} for v in VARIANTS}
    for u, spec in zip(plan.uavs, scenario.uavs, strict=True):
        if u.chosen is None or not u.speed_mps:
            continue
        limit = TurnLimit.of(spec)
        v = u.speed_mps
        timing = Timing(v, limit.radius_km(v))
        trajs = {
            "today": u.trajectory,
            "bank-limited arcs": FlownPath.plan(u.chosen.waypoints_km, mesh, limit, False)
            .trajectory(timing),
            "shortcut + bank-limited arcs": FlownPath.plan(u.chosen.waypoints_km, mesh, limit)
            .trajectory(timing),
        }
        for name, traj in trajs.items():
            row = out[name]
            row["total"] += 1
            row["flyable"] += verdict(traj, v, limit, mesh.threats).flyable
            row["banks"].append(envelope(traj, v).max_bank_deg_flown)
    return out


def flyable_rows(label: str, scenarios) -> list[dict]:
    totals = {v: {"flyable": 0, "total": 0, "banks": []} for v in VARIANTS}
    for sc in scenarios:
        for name, row in flyable_counts(sc).items():
            for key in ("flyable", "total"):
                totals[name][key] += row[key]
            totals[name]["banks"] += row["banks"]
    return [{"suite": label, "variant": name, "flyable": t["flyable"], "total": t["total"],
             "share": t["flyable"] / t["total"] if t["total"] else None,
             "median_bank_deg": statistics.median(t["banks"]) if t["banks"] else None,
             "max_bank_deg": max(t["banks"]) if t["banks"] else None}
            for name, t in totals.items()]


# -- output --------------------------------------------------------------------------------------


def print_tables(smoother: list[dict], flyable: list[dict]) -> None:
    t = Table(title="smoother per path: today vs shortcut + turn-limited (every candidate)")
    for col in ("scenario", "paths", "plan s", "today ms", "flown ms", "added to plan",
                "length today", "length flown (min)", "turns before", "turns after"):
        t.add_column(col, justify="left" if col == "scenario" else "right")
    for r in smoother:
        t.add_row(r["scenario"], str(r["paths"]), f"{r['plan_s']:.2f}",
                  f"{r['today_ms_per_path']:.3f}", f"{r['flown_ms_per_path']:.3f}",
                  f"{100 * r['added_share_of_plan']:.1f}%", f"{r['today_length_ratio']:.4f}",
                  f"{r['flown_length_ratio']:.4f} ({r['flown_length_ratio_min']:.3f})",
                  f"{r['turns_before']:.1f}", f"{r['turns_after']:.1f}")
    console.print(t)
    console.print("lengths are over the mesh path's; turns are corners after merging "
                  "collinear steps")
    t = Table(title=f"flyable at the assigned speed ({SMALL_BANK_DEG:g} degrees of bank, "
                    f"{SMALL_SPEED_MPS[0]:g}-{SMALL_SPEED_MPS[1]:g} m/s)")
    for col in ("suite", "variant", "flyable", "share", "median bank", "max bank"):
        t.add_column(col, justify="left" if col in ("suite", "variant") else "right")
    for r in flyable:
        t.add_row(r["suite"], r["variant"], f"{r['flyable']}/{r['total']}",
                  f"{100 * r['share']:.0f}%" if r["share"] is not None else "-",
                  f"{r['median_bank_deg']:.1f}" if r["median_bank_deg"] is not None else "-",
                  f"{r['max_bank_deg']:.1f}" if r["max_bank_deg"] is not None else "-")
    console.print(t)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path, help="also write the numbers to this JSON file")
    ap.add_argument("--seeds", type=int, default=5,
                    help="planner seeds of the small fixed-wing scenario")
    ap.add_argument("--repeats", type=int, default=3, help="timed runs per measurement")
    ap.add_argument("--suites", nargs="*", default=[], choices=["random", "crowded"],
                    help="benchmark suites to scale to the small fixed-wing class")
    ap.add_argument("--runs", type=int, default=5, help="scenarios per suite")
    args = ap.parse_args(argv)

    load = os.getloadavg()
    console.print(f"cpus {os.cpu_count()}  load average {load[0]:.2f} {load[1]:.2f} "
                  f"{load[2]:.2f}")
    paper = builtin_scenario("paper_three_uav")
    small = builtin_scenario("small_fixed_wing")
    large = large_scenario(1, 50, 301)
    plan_team(paper)  # compile or load every kernel first: plan times are then warm
    smoother = [smoother_row(name, sc, args.repeats) for name, sc in (
        ("paper", paper), ("large-50uav-301", large), ("small_fixed_wing", small),
        ("large-50uav-301 small", small_fixed_wing(large)))]
    flyable = flyable_rows("small_fixed_wing",
                           [with_seed(small, s) for s in range(1, args.seeds + 1)])
    for suite in args.suites:
        flyable += flyable_rows(f"{suite} small", [small_fixed_wing(sc) for sc, _ in
                                                   _suite_scenarios(suite, args.runs)])
    print_tables(smoother, flyable)
    if args.json:
        args.json.write_text(json.dumps({"smoother": smoother, "flyable": flyable}, indent=1)
                             + "\n")
        console.print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
