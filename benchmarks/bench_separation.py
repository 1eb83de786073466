"""How long the space-time separation check of a team takes, by team size.

A script, not a test. For 10, 20, 50 and 100 UAVs it builds a team on the starts and
targets of a ``uavplan.bench.large_scenario`` map (151 x 151 km): each UAV flies a
wiggly mesh walk from its start to its target (8 directions, turns of at most 45
degrees, a turn at about every other node), smoothed with ``smooth_path`` (0.5 km
radius), so that each flies a few hundred lines and arcs; one UAV in five flies a holding
loop first; all arrive together. With ``--planned`` the paths are planned by
``plan_team`` instead (default planner; fewer pieces, much longer to prepare).

Times (best of ``--repeats``): building the motions, ``check_team`` (every conflict and
the least distance) and ``min_separation_km`` alone, against sampling every pair's
positions every 0.5 s (what a sampled check costs, and how far off it is).

    python benchmarks/bench_separation.py [--repeats 3] [--seed 1] [--planned] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from uavplan import separation as S
from uavplan.bench import large_scenario
from uavplan.planning import plan_team
from uavplan.smoothing import smooth_path

TEAMS = (10, 20, 50, 100)
SIDE = 151
SEPARATION_KM = 1.0
STEPS = [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)]


def walk(rng, start, target) -> np.ndarray:
    """A mesh walk towards ``target`` that turns by 45 degrees at about every other node."""
    p = np.array(start, dtype=float)
    target = np.asarray(target, dtype=float)
    to = target - p
    heading = int(round(math.atan2(to[1], to[0]) / (math.pi / 4))) % 8
    pts = [p.copy()]
    while np.abs(target - p).max() > 1.0:
        to = target - p
        best = int(round(math.atan2(to[1], to[0]) / (math.pi / 4))) % 8
        turn = (best - heading + 4) % 8 - 4  # towards the target, at most one step
        if turn == 0 and rng.random() < 0.5:
            turn = int(rng.choice([-1, 1]))
        heading = (heading + int(np.clip(turn, -1, 1))) % 8
        p = p + STEPS[heading]
        pts.append(p.copy())
    pts.append(target)
    return np.array(pts)


def synthetic_team(seed: int, n: int) -> list[np.ndarray]:
    sc = large_scenario(seed, n, SIDE)
    rng = np.random.default_rng(seed)
    trajs = []
    for k, u in enumerate(sc.uavs):
        loops = 1 if k % 5 == 0 else 0
        trajs.append(smooth_path(walk(rng, u.start_km, u.target_km), 0.5, hold_loops=loops,
                                 hold_radius_km=2.0))
    eta_s = max(t.length_km for t in trajs) / 0.3
    return [(t, 0.0, t.length_km / eta_s * 1000.0) for t in trajs]


def planned_team(seed: int, n: int) -> list:
    plan = plan_team(large_scenario(seed, n, SIDE))
    return [(u.trajectory, u.departure_s, u.speed_mps) for u in plan.uavs
            if u.trajectory is not None and u.speed_mps]


def sampled_min_km(motions, step_s: float = 0.5) -> float:
    """Least distance of any two UAVs at the same instant, every ``step_s`` (no exemption)."""
    t0 = min(m[0, 7] for m in motions)
    t1 = max(m[-1, 8] for m in motions)
    t = np.arange(t0, t1 + step_s, step_s)
    pos = np.stack([S.positions(m, t) for m in motions])
    best = np.inf
    for i in range(len(motions) - 1):
        d = np.hypot(*(pos[i + 1:] - pos[i]).transpose(2, 0, 1))
        best = min(best, float(np.nanmin(d)))
    return best


def best_of(repeats: int, fn):
    out, best = None, math.inf
    for _ in range(repeats):
        tic = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - tic)
    return out, best


def run(repeats: int, seed: int, planned: bool) -> list[dict]:
    warm = [S.motion(*x) for x in synthetic_team(seed, 3)]  # loads the numba cache
    S.check_team(warm, SEPARATION_KM)
    rows = []
    for n in TEAMS:
        team = planned_team(seed, n) if planned else synthetic_team(seed, n)
        motions, build_s = best_of(repeats, lambda team=team: [S.motion(*x) for x in team])
        check, check_s = best_of(repeats, lambda m=motions: S.check_team(m, SEPARATION_KM))
        _, min_s = best_of(repeats, lambda m=motions: S.min_separation_km(m, SEPARATION_KM))
        sampled, sampled_s = best_of(repeats, lambda m=motions: sampled_min_km(m))
        rows.append({
            "uavs": len(motions), "pieces": int(sum(len(m) for m in motions)),
            "flight_s": float(max(m[-1, 8] for m in motions)),
            "violations": len(check.violations), "min_separation_km": check.min_separation_km,
            "sampled_min_km": sampled, "build_ms": 1000 * build_s,
            "check_team_ms": 1000 * check_s, "min_separation_ms": 1000 * min_s,
            "sampled_ms": 1000 * sampled_s,
        })
    return rows


def table(rows: list[dict]) -> str:
    head = ("| UAVs | pieces | flight (s) | violations | least (km) | sampled 0.5 s (km) "
            "| build (ms) | check_team (ms) | min_separation (ms) | sampled (ms) |")
    lines = [head, "|" + "---|" * 10]
    for r in rows:
        lines.append(
            f"| {r['uavs']} | {r['pieces']} | {r['flight_s']:.0f} | {r['violations']} | "
            f"{r['min_separation_km']:.6f} | {r['sampled_min_km']:.6f} | {r['build_ms']:.1f} | "
            f"{r['check_team_ms']:.1f} | {r['min_separation_ms']:.1f} | {r['sampled_ms']:.1f} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--planned", action="store_true", help="paths from plan_team")
    ap.add_argument("--json", help="also write the rows as JSON here")
    args = ap.parse_args()
    rows = run(args.repeats, args.seed, args.planned)
    print(table(rows))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
