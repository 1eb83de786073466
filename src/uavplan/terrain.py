"""Ground heights from a digital elevation model (DEM) the user supplies, for exports that
keep a clearance above the ground.

The DEM is any single-band raster rasterio reads (a GeoTIFF, typically), in any
coordinate reference system, heights in metres in its first band. Its vertical datum is
the DEM's own (mean sea level for SRTM or Copernicus DEMs): uavplan only takes differences
of its heights, except for a .plan's planned home altitude, which is the DEM's height at
home. A point's height is that of the DEM cell it falls in (no interpolation).

Reading a DEM needs rasterio: ``pip install 'uavplan[terrain]'``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .scenario import ScenarioError

__all__ = ["Terrain"]

_M_PER_DEG = 111_320.0  # along a meridian, to size a geographic DEM's cells


def _rasterio():
    try:
        import rasterio
        import rasterio.warp
        import rasterio.windows
    except ImportError:
        raise ScenarioError("reading a DEM needs rasterio, which is not installed: "
                            "pip install 'uavplan[terrain]'") from None
    return rasterio


@dataclass(frozen=True)
class Terrain:
    """A DEM file, checked once by :meth:`open`; :meth:`ground_m` reads its heights."""

    path: Path
    cell_m: float  # the side of its smallest cells, in metres

    @classmethod
    def open(cls, path: str | Path) -> Terrain:
        """Check that ``path`` is a raster with a coordinate reference system.

        Raises
        ------
        ScenarioError
            When rasterio is not installed, or the file cannot be read as a DEM.
        """
        rio = _rasterio()
        path = Path(path)
        try:
            with rio.open(path) as ds:
                if ds.crs is None:
                    raise ScenarioError(f"{path}: the DEM has no coordinate reference system")
                if ds.count < 1 or ds.width < 1 or ds.height < 1:
                    raise ScenarioError(f"{path}: the DEM has no heights")
                res = np.abs(np.asarray(ds.res, dtype=float))
                if ds.crs.is_geographic:
                    lat = abs(float(ds.xy(ds.height // 2, 0)[1]))
                    cell = min(res[0] * np.cos(np.radians(lat)), res[1]) * _M_PER_DEG
                else:
                    cell = float(res.min()) * float(ds.crs.linear_units_factor[1])
        except (rio.errors.RasterioError, rio.errors.CRSError) as e:
            raise ScenarioError(f"{path}: not a DEM rasterio can read "
                                f"({str(e).splitlines()[0] if str(e) else type(e).__name__})"
                                ) from None
        if not (np.isfinite(cell) and cell > 0):
            raise ScenarioError(f"{path}: the DEM's cell size {cell!r} m is not positive")
        return cls(path, float(cell))

    def ground_m(self, lat_deg, lon_deg) -> np.ndarray:
        """The DEM's height (m) at each point.

        Raises
        ------
        ScenarioError
            For a point outside the DEM or on a cell without a height (nodata).
        """
        rio = _rasterio()
        lat = np.asarray(lat_deg, dtype=float).ravel()
        lon = np.asarray(lon_deg, dtype=float).ravel()
        try:
            with rio.open(self.path) as ds:
                xs, ys = rio.warp.transform("EPSG:4326", ds.crs, lon.tolist(), lat.tolist())
                col_f, row_f = ~ds.transform @ (np.asarray(xs), np.asarray(ys))
                rows, cols = np.floor(row_f), np.floor(col_f)
                out = ~((rows >= 0) & (rows < ds.height) & (cols >= 0) & (cols < ds.width))
                if out.any():
                    k = int(np.argmax(out))
                    raise ScenarioError(f"{self.path}: the DEM does not cover the route at "
                                        f"lat {lat[k]:.6f}, lon {lon[k]:.6f}")
                rows, cols = rows.astype(np.int64), cols.astype(np.int64)
                r0, c0 = int(rows.min()), int(cols.min())
                window = rio.windows.Window(c0, r0, int(cols.max()) - c0 + 1,
                                            int(rows.max()) - r0 + 1)
                band = ds.read(1, window=window, masked=True)
                scale, offset = ds.scales[0], ds.offsets[0]
        except (rio.errors.RasterioError, rio.errors.CRSError) as e:
            raise ScenarioError(f"{self.path}: cannot read the DEM ({e})") from None
        z = band[rows - r0, cols - c0]
        missing = np.ma.getmaskarray(z) | ~np.isfinite(np.ma.getdata(z))
        if missing.any():
            k = int(np.argmax(missing))
            raise ScenarioError(f"{self.path}: the DEM has no height at lat {lat[k]:.6f}, "
                                f"lon {lon[k]:.6f} (nodata)")
        return np.ma.getdata(z).astype(float) * scale + offset
