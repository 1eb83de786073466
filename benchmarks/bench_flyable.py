"""Flyable trajectories: plans with shortcuts and a bank limit against today's plans.

A script, not a test. Every scenario of a suite is planned twice with ``plan_team``:

- *today*: without ``max_bank_deg`` and with ``shortcut: false``, which plans bit for bit
  as uavplan did before it flew trajectories a real aircraft can (corner arcs of
  ``min_turn_radius_km`` whatever the speed, the mesh path flown node by node);
- *now*: as the suite's scenario says (shortcuts on; on the small fixed-wing suites a bank
  limit of 30 degrees, so turn radii follow the speed).

Suites: ``paper`` (the paper's scenario, seeds 1..N; no bank limit), ``small`` (the
built-in ``small_fixed_wing`` scenario, seeds 1..N), and ``random`` and ``crowded`` (the
benchmark suites of ``uavplan bench``) scaled to the small fixed-wing class: positions,
radii, the mesh spacing and the sensor range x 0.1, speeds 18-30 m/s, 30 degrees of bank.

Per suite and variant: the share of UAVs whose trajectory is flyable at its assigned speed
(judged against the suite's own turn limit, today's trajectories included), the flown
length over the mesh path's, the turns (corners after merging collinear steps) of the mesh
path and of the polyline flown, the team cost over the exact planner's (today: the mesh
paths' Eq. 3; now: Eq. 3 flown, as ``uavplan bench`` counts it), and the plan time (each
plan the fastest of ``--repeats``): what the shortcuts, the flyable verdicts and the
speed / radius / length fixed point add is now's over today's. It prints the targets met
or not.

    python benchmarks/bench_flyable.py [--json PATH] [--runs 10] [--repeats 3]
                                       [--suites paper small random crowded]

Times are wall clock on whatever else the machine is doing: indicative only (the load
average is printed).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
from pathlib import Path

import numba
from rich.console import Console
from rich.table import Table

from uavplan.bench import _suite_scenarios
from uavplan.flight import TurnLimit, verdict
from uavplan.planning import plan_team
from uavplan.scenario import builtin_scenario, parse_scenario
from uavplan.smoothing import merge_collinear
from uavplan.threats import ThreatDisc

console = Console(highlight=False, width=140)

SMALL_SCALE = 0.1
SMALL_SPEED_MPS = (18.0, 30.0)
SMALL_BANK_DEG = 30.0
SUITES = ("paper", "small", "random", "crowded")

#: Targets of the issue.
FLYABLE_SMALL = 1.0
FLYABLE_SUITES = 0.98
TIME_GROWTH_MAX = 0.20


def small_fixed_wing(scenario):
    """A scenario scaled to the small fixed-wing class: positions, radii, the mesh spacing,
    the sensor range and the separation x 0.1; speeds 18-30 m/s; 30 degrees of bank."""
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
    d["planner"]["separation_km"] *= k
    return parse_scenario(d, f"{scenario.name}-small")


def changed(scenario, bank: bool = True, **planner):
    """The scenario with planner fields changed and, with ``bank=False``, no bank limit."""
    d = scenario.model_dump(mode="json")
    d["planner"].update(planner)
    if not bank:
        for u in d["uavs"]:
            u["max_bank_deg"] = None
    return parse_scenario(d, scenario.name)


def turns(points) -> int:
    return max(len(merge_collinear(points)) - 2, 0)


def _median(xs):
    return statistics.median(xs) if xs else None


def suite_items(suite: str, runs: int):
    """``(scenario, seed)`` pairs of a suite."""
    if suite == "paper":
        return _suite_scenarios("paper", runs)
    if suite == "small":
        sc = builtin_scenario("small_fixed_wing")
        return [(sc, s) for s in range(1, runs + 1)]
    return [(small_fixed_wing(sc), s) for sc, s in _suite_scenarios(suite, runs)]


def timed_plan(scenario, seed: int, repeats: int):
    """The plan, and the fastest ``plan_s`` of ``repeats`` runs (the plans are the same)."""
    plans = [plan_team(scenario, seed=seed) for _ in range(repeats)]
    return plans[0], min(p.plan_s for p in plans)


def measure(scenario, seed: int, repeats: int, now: bool) -> dict:
    """One variant of one run: plan time, team costs (the exact planner's too) and, per UAV
    with a trajectory, whether it is flyable against the scenario's own turn limit."""
    sc = scenario if now else changed(scenario, bank=False, shortcut=False)
    plan, plan_s = timed_plan(sc, seed, repeats)
    exact = plan_team(changed(sc, algorithm="exact"), seed=seed)
    threats = [ThreatDisc(*t.center_km, t.radius_km, t.grade) for t in scenario.threats]
    uavs = []
    for u, spec in zip(plan.uavs, scenario.uavs, strict=True):
        if u.chosen is None or not u.speed_mps:
            continue
        limit = TurnLimit.of(spec)  # the aircraft's own limit, for today's plans too
        uavs.append({
            "flyable": verdict(u.trajectory, u.speed_mps, limit, threats).flyable,
            "flown_over_mesh": u.trajectory.length_km / u.chosen.length_km,
            "turns_mesh": turns(u.chosen.waypoints_km),
            "turns_flown": turns(u.chosen.flight.corners_km),
            "bank_deg": u.envelope.max_bank_deg_flown,
        })

    def team(p):
        if any(u.chosen is None for u in p.uavs):
            return float("inf")
        return sum(u.flown_cost.total if now else u.chosen.cost for u in p.uavs)

    return {"plan_s": plan_s, "cost": team(plan), "bound": team(exact), "eta_s": plan.eta_s,
            "status": str(plan.status), "uavs": uavs}


def row(suite: str, variant: str, runs: list[dict]) -> dict:
    uavs = [u for r in runs for u in r["uavs"]]
    ratios = [r["cost"] / r["bound"] for r in runs if r["bound"] and r["bound"] < float("inf")]
    return {
        "suite": suite, "variant": variant, "runs": len(runs), "uavs": len(uavs),
        "flyable": sum(u["flyable"] for u in uavs),
        "flyable_share": sum(u["flyable"] for u in uavs) / len(uavs) if uavs else None,
        "flown_over_mesh": _median([u["flown_over_mesh"] for u in uavs]),
        "turns_mesh": statistics.fmean(u["turns_mesh"] for u in uavs) if uavs else None,
        "turns_flown": statistics.fmean(u["turns_flown"] for u in uavs) if uavs else None,
        "bank_deg_median": _median([u["bank_deg"] for u in uavs]),
        "bank_deg_max": max((u["bank_deg"] for u in uavs), default=None),
        "cost_ratio_median": _median(ratios),
        "cost_ratio_worst": max(ratios, default=None),
        "plan_s_total": sum(r["plan_s"] for r in runs),
        "eta_s_median": _median([r["eta_s"] for r in runs if r["eta_s"] is not None]),
        "statuses": sorted({r["status"] for r in runs}),
    }


def targets(rows: list[dict]) -> list[tuple[bool, str]]:
    by = {(r["suite"], r["variant"]): r for r in rows}
    out = []
    for suite in {r["suite"] for r in rows}:
        today, now = by[(suite, "today")], by[(suite, "now")]
        if suite != "paper":
            need = FLYABLE_SMALL if suite == "small" else FLYABLE_SUITES
            out.append((now["flyable_share"] >= need,
                        f"{suite}: {now['flyable']}/{now['uavs']} UAVs flyable "
                        f"({100 * now['flyable_share']:.1f}%; target {100 * need:.0f}%)"))
        growth = now["plan_s_total"] / today["plan_s_total"] - 1.0
        out.append((growth <= TIME_GROWTH_MAX,
                    f"{suite}: plan time {today['plan_s_total']:.2f} s -> "
                    f"{now['plan_s_total']:.2f} s ({100 * growth:+.1f}%; target at most "
                    f"+{100 * TIME_GROWTH_MAX:.0f}%)"))
        a, b = today["cost_ratio_median"], now["cost_ratio_median"]
        out.append((b <= a, f"{suite}: median team cost over the exact planner's {a:.4f} "
                            f"today -> {b:.4f} now (target: no worse)"))
    return sorted(out, key=lambda t: t[1])


def print_table(rows: list[dict]) -> None:
    t = Table(title="today (no bank limit, no shortcuts) against now, per suite")
    for col in ("suite", "variant", "runs", "flyable", "flown/mesh", "turns mesh",
                "turns flown", "bank med", "bank max", "cost ratio med (worst)", "plan s",
                "ETA med s"):
        t.add_column(col, justify="left" if col in ("suite", "variant") else "right")
    for r in rows:
        t.add_row(r["suite"], r["variant"], str(r["runs"]),
                  f"{r['flyable']}/{r['uavs']} ({100 * r['flyable_share']:.1f}%)",
                  f"{r['flown_over_mesh']:.4f}", f"{r['turns_mesh']:.1f}",
                  f"{r['turns_flown']:.1f}", f"{r['bank_deg_median']:.1f}",
                  f"{r['bank_deg_max']:.1f}",
                  f"{r['cost_ratio_median']:.4f} ({r['cost_ratio_worst']:.4f})",
                  f"{r['plan_s_total']:.2f}",
                  f"{r['eta_s_median']:.1f}" if r["eta_s_median"] is not None else "-")
    console.print(t)
    console.print("flyable: at the assigned speed, against the suite's own limit (today's plans "
                  "too); flown/mesh: median flown length over the mesh path's; turns: mean "
                  "corners per UAV; bank: degrees the trajectories need; cost ratio: team "
                  "cost over the exact planner's (today: mesh Eq. 3, now: flown Eq. 3); "
                  "plan s: total over the runs, each the fastest of --repeats")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path, help="also write the rows and targets to this file")
    ap.add_argument("--runs", type=int, default=10, help="seeds or scenarios per suite")
    ap.add_argument("--repeats", type=int, default=3, help="timed plans per measurement")
    ap.add_argument("--suites", nargs="*", default=list(SUITES), choices=SUITES)
    args = ap.parse_args(argv)

    load = os.getloadavg()
    console.print(f"cpus {os.cpu_count()}  numba threads {numba.get_num_threads()}  load "
                  f"average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    plan_team(builtin_scenario("paper_three_uav"))  # compile or load every kernel first
    plan_team(builtin_scenario("small_fixed_wing"))
    rows = []
    for suite in args.suites:
        items = suite_items(suite, args.runs)
        for variant in ("today", "now"):
            runs = [measure(sc, seed, args.repeats, variant == "now") for sc, seed in items]
            rows.append(row(suite, variant, runs))
    print_table(rows)
    met = targets(rows)
    for ok, text in met:
        console.print(f"{'met' if ok else 'NOT met'}: {text}")
    load = os.getloadavg()
    console.print(f"load average at the end {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "targets": [
            {"met": ok, "text": text} for ok, text in met]}, indent=1) + "\n")
        console.print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
