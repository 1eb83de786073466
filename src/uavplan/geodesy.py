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

if TYPE_CHECKING:  # scenario.py reads points given in lat/lon through this module
    from .scenario import Origin

__all__ = ["to_geodetic", "to_local_km"]


def to_geodetic(xy_km, origin: Origin) -> tuple[np.ndarray, np.ndarray]:
    """Latitude and longitude (degrees) of local points ``(..., 2)`` in km.

    The point returned has east/north ``xy_km`` in the origin's ENU frame and ellipsoidal
    height ``origin.alt_m``. Its ENU up (the Earth curves away by up to a few hundred
    metres over a region, 78 km at 1000 km) is found by Newton steps on the height, whose
    derivative along up is the cosine between the origin's vertical and the point's: four
    steps leave under a nanometre of height over 1000 km, so that :func:`to_local_km`
    gives ``xy_km`` back to about 1e-11 km.
    """
    xy = np.asarray(xy_km, dtype=float) * 1000.0
    e, n = xy[..., 0], xy[..., 1]
    lat0, lon0 = np.radians(origin.lat_deg), np.radians(origin.lon_deg)
    up = np.zeros_like(e)
    for _ in range(4):
        lat, lon, h = pymap3d.enu2geodetic(e, n, up, origin.lat_deg, origin.lon_deg,
                                           origin.alt_m)
        phi, lam = np.radians(lat), np.radians(lon)
        slope = np.cos(lat0) * np.cos(phi) * np.cos(lam - lon0) + np.sin(lat0) * np.sin(phi)
        up = up - (np.asarray(h) - origin.alt_m) / slope
    lat, lon, _ = pymap3d.enu2geodetic(e, n, up, origin.lat_deg, origin.lon_deg, origin.alt_m)
    return np.asarray(lat, dtype=float), np.asarray(lon, dtype=float)


def to_local_km(lat_deg, lon_deg, origin: Origin) -> np.ndarray:
    """The inverse of :func:`to_geodetic`: local ``(..., 2)`` km of points at ``alt_m``."""
    e, n, _ = pymap3d.geodetic2enu(np.asarray(lat_deg, dtype=float),
                                   np.asarray(lon_deg, dtype=float), origin.alt_m,
                                   origin.lat_deg, origin.lon_deg, origin.alt_m)
    return np.stack([np.asarray(e), np.asarray(n)], axis=-1) / 1000.0
