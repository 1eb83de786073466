"""Seeded random scenarios, for benchmarks, sweeps and soak tests."""

from __future__ import annotations

import numpy as np

from .scenario import Scenario, parse_scenario

__all__ = ["random_scenario", "crossing_scenario"]


def _pick(rng: np.random.Generator, span) -> int:
    lo, hi = (span, span) if np.isscalar(span) else span
    return int(rng.integers(lo, hi + 1))


def random_scenario(
    seed: int,
    *,
    width_km: float = 60.0,
    height_km: float = 70.0,
    spacing_km: float = 1.0,
    uavs: int | tuple[int, int] = (2, 5),
    threats: int | tuple[int, int] = (4, 8),
    radius_km: tuple[float, float] = (4.0, 10.0),
    popups: int | tuple[int, int] = 0,
    popup_time_s: tuple[float, float] = (10.0, 60.0),
    speed_mps: tuple[float, float] = (200.0, 300.0),
    planner: dict | None = None,
    name: str | None = None,
) -> Scenario:
    """A scenario like the paper's: UAVs start in the south and fly to targets in the north.

    Starts lie in the bottom fifth of the region and targets in the top fifth, at least
    two mesh steps apart from one another; threat centres lie in the middle three fifths so
    that starts and targets stay outside the known threats.
    """
    rng = np.random.default_rng(seed)
    n_uav, n_thr, n_pop = _pick(rng, uavs), _pick(rng, threats), _pick(rng, popups)
    h = spacing_km

    def spots(n, y0, y1):
        xs = rng.choice(np.arange(1, int(width_km / h)), size=n, replace=n > width_km / h - 1)
        ys = rng.uniform(y0, y1, size=n)
        return [[float(x * h), float(round(y / h) * h)] for x, y in zip(xs, ys, strict=True)]

    starts = spots(n_uav, 0.05 * height_km, 0.15 * height_km)
    goals = spots(n_uav, 0.85 * height_km, 0.95 * height_km)

    def disc():
        return {
            "center_km": [float(rng.uniform(0.1, 0.9) * width_km),
                          float(rng.uniform(0.3, 0.7) * height_km)],
            "radius_km": float(rng.uniform(*radius_km)),
            "grade": float(np.round(rng.uniform(1.0, 2.5), 2)),
        }

    data = {
        "name": name or f"random-{seed}",
        "region": {"width_km": width_km, "height_km": height_km, "spacing_km": h},
        "threats": [disc() for _ in range(n_thr)],
        "popup_threats": [
            {**disc(), "appears_at_s": float(rng.uniform(*popup_time_s))} for _ in range(n_pop)
        ],
        "uavs": [
            {"id": f"UAV-{k + 1}", "start_km": s, "target_km": g, "speed_mps": list(speed_mps)}
            for k, (s, g) in enumerate(zip(starts, goals, strict=True))
        ],
        "planner": {"seed": int(seed), **(planner or {})},
    }
    return parse_scenario(data, data["name"])


def crossing_scenario(
    seed: int,
    *,
    uavs: int | tuple[int, int] = (8, 12),
    size_km: float = 60.0,
    spacing_km: float = 1.0,
    threats: int = 3,
    planner: dict | None = None,
) -> Scenario:
    """A crowded scenario: UAVs start on a circle and fly to the opposite side, so their
    straight lines all cross near the centre."""
    rng = np.random.default_rng(seed)
    n = _pick(rng, uavs)
    c = size_km / 2
    r = 0.42 * size_km
    phase = rng.uniform(0, 2 * np.pi)
    out = []
    for k in range(n):
        a = phase + 2 * np.pi * k / n
        s = [c + r * np.cos(a), c + r * np.sin(a)]
        g = [c - r * np.cos(a + 0.15), c - r * np.sin(a + 0.15)]
        snap = [[float(round(v / spacing_km) * spacing_km) for v in p] for p in (s, g)]
        out.append({"id": f"UAV-{k + 1}", "start_km": snap[0], "target_km": snap[1],
                    "speed_mps": [200.0, 300.0]})
    thr = [
        {"center_km": [float(c + rng.uniform(-0.2, 0.2) * size_km),
                       float(c + rng.uniform(-0.2, 0.2) * size_km)],
         "radius_km": float(rng.uniform(3, 6)), "grade": 1.5}
        for _ in range(threats)
    ]
    data = {
        "name": f"crowded-{seed}",
        "region": {"width_km": size_km, "height_km": size_km, "spacing_km": spacing_km},
        "threats": thr,
        "uavs": out,
        "planner": {"seed": int(seed), **(planner or {})},
    }
    return parse_scenario(data, data["name"])
