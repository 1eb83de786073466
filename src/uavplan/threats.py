"""Threat cost of straight segments (model §2, Eq. 2), vectorised in numpy."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ThreatDisc", "SAMPLE_T", "threat_density", "density_at", "segment_threat_cost",
           "segment_near"]

#: Eq. 2 samples each segment at these fractions of its length.
SAMPLE_T = np.array([0.1, 0.3, 0.5, 0.7, 0.9])


@dataclass(frozen=True, slots=True)
class ThreatDisc:
    """A circular threat: centre (km), radius (km) and grade (Eq. 2's ``w_k``)."""

    x_km: float
    y_km: float
    radius_km: float
    grade: float


def threat_density(x: np.ndarray, y: np.ndarray, threat: ThreatDisc) -> np.ndarray:
    """``g_k`` at points: ``1 / max(d / R, 1e-3)^4`` inside the threat, else 0."""
    return density_at(np.hypot(x - threat.x_km, y - threat.y_km), threat.radius_km)


def density_at(dist_km: np.ndarray, radius_km: float) -> np.ndarray:
    """``g_k`` at points ``dist_km`` from the centre of a threat of radius ``radius_km``
    (the power taken only inside it).

    The fourth power is a square squared, as numba computes ``x ** 4`` in the kernels
    (the smoother's, the mesh's): numpy's ``** 4`` calls ``pow``, whose last bit differs
    between CPUs (a vector library's on AVX-512, the C library's elsewhere), so every cost
    gets the same bits on every machine and in every kernel.
    """
    d = dist_km / radius_km
    inside = d < 1.0
    g = np.zeros_like(d)
    m = np.maximum(d[inside], 1e-3)
    m *= m
    g[inside] = 1.0 / (m * m)
    return g


def _samples(p: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    p = np.asarray(p, dtype=float).reshape(-1, 2)
    q = np.asarray(q, dtype=float).reshape(-1, 2)
    xs = p[:, :1] + SAMPLE_T * (q[:, :1] - p[:, :1])
    ys = p[:, 1:] + SAMPLE_T * (q[:, 1:] - p[:, 1:])
    return np.hypot(*(q - p).T), xs, ys


def segment_near(p, q, threats, margin_km: float = 0.0) -> np.ndarray:
    """Whether each segment samples a point inside a threat, or within ``margin_km`` of one."""
    _, xs, ys = _samples(p, q)
    out = np.zeros(len(xs), dtype=bool)
    for t in threats:
        out |= (np.hypot(xs - t.x_km, ys - t.y_km) < t.radius_km + margin_km).any(axis=1)
    return out


def segment_threat_cost(
    p: np.ndarray, q: np.ndarray, threats: list[ThreatDisc] | tuple[ThreatDisc, ...]
) -> np.ndarray:
    """Eq. 2 for segments ``p[i] -> q[i]`` (arrays of shape (n, 2), km).

    ``J_threat = L * sum_k w_k * sum_t g_k(p + t (q - p))``; threats are summed in order,
    so the same segment gets the same bits however it was reached.
    """
    length, xs, ys = _samples(p, q)
    total = np.zeros(len(length))
    if not len(length):
        return total
    x0, x1, y0, y1 = xs.min(), xs.max(), ys.min(), ys.max()
    for t in threats:
        r = t.radius_km
        if t.x_km + r < x0 or t.x_km - r > x1 or t.y_km + r < y0 or t.y_km - r > y1:
            continue  # no sample inside it: it adds nothing
        total += t.grade * threat_density(xs, ys, t).sum(axis=1)
    return length * total
