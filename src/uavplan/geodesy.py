"""Local kilometres and geodetic coordinates, through the scenario's ``origin``.

The origin is the geodetic position of the region's (0, 0) corner: ``x_km`` is east and
``y_km`` north in the local ENU frame at the origin (pymap3d, WGS84). A point ``(x, y)``
maps to the point at the origin's altitude ``alt_m`` whose ENU east/north coordinates are
``(x, y)``, so that ``pymap3d.geodetic2enu(lat, lon, alt_m, *origin)`` gives back
``(x, y)`` exactly.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pymap3d

if TYPE_CHECKING:  # the scenario reads points in lat/lon through this module
    from .scenario import Origin

__all__ = ["to_geodetic", "to_local_km"]


def to_geodetic(xy_km, origin: Origin) -> tuple[np.ndarray, np.ndarray]:
    """Latitude and longitude (degrees) of local points ``(..., 2)`` in km.

    The point returned has east/north ``xy_km`` in the origin's ENU frame and ellipsoidal
    height ``origin.alt_m`` (its ENU up is found by three Newton steps; the Earth curves
    away by up to a few hundred metres over a region).
    """
    xy = np.asarray(xy_km, dtype=float) * 1000.0
    e, n = xy[..., 0], xy[..., 1]
    up = np.zeros_like(e)
    for _ in range(3):
        lat, lon, h = pymap3d.enu2geodetic(e, n, up, origin.lat_deg, origin.lon_deg,
                                           origin.alt_m)
        up = up - (np.asarray(h) - origin.alt_m)
    lat, lon, _ = pymap3d.enu2geodetic(e, n, up, origin.lat_deg, origin.lon_deg, origin.alt_m)
    return np.asarray(lat, dtype=float), np.asarray(lon, dtype=float)


def to_local_km(lat_deg, lon_deg, origin: Origin) -> np.ndarray:
    """The inverse of :func:`to_geodetic`: local ``(..., 2)`` km of points at ``alt_m``."""
    e, n, _ = pymap3d.geodetic2enu(np.asarray(lat_deg, dtype=float),
                                   np.asarray(lon_deg, dtype=float), origin.alt_m,
                                   origin.lat_deg, origin.lon_deg, origin.alt_m)
    return np.stack([np.asarray(e), np.asarray(n)], axis=-1) / 1000.0
