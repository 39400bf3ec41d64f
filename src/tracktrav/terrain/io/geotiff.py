"""GeoTIFF DEMs through rasterio: resolution and origin from the geotransform, nodata as NaN.

Raster row 0 is the northern edge (a north-up geotransform has a negative y pixel size); the
`Terrain` has row 0 at the lowest y, so rows are flipped on the way in and out. Rotated or sheared
geotransforms and non-square pixels are rejected.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import InputError, require
from ..dem import Terrain


def read_geotiff(path, band: int = 1) -> tuple[Terrain, dict]:
    """Read a GeoTIFF DEM; returns (terrain, extra layers stored as further bands by `write_geotiff`)."""
    rasterio = require("rasterio", "io")
    path = Path(path)
    if path.stat().st_size == 0:
        raise InputError(f"{path}: empty file; expected a GeoTIFF DEM")
    try:
        with rasterio.open(path) as ds:
            t = ds.transform
            if band < 1 or band > ds.count:
                raise InputError(f"{path}: band {band} does not exist (the file has {ds.count})")
            data = ds.read(band).astype(np.float64)
            nodata = ds.nodata
            descriptions = list(ds.descriptions)
            extra = {}
            for k in range(1, ds.count + 1):
                name = descriptions[k - 1]
                if k != band and name in ("counts", "filled"):
                    extra[name] = ds.read(k)
    except InputError:
        raise
    except Exception as exc:  # rasterio's RasterioIOError and friends
        raise InputError(f"{path}: not a readable GeoTIFF ({str(exc).splitlines()[0][:120]})") from None
    if abs(t.b) > 1e-12 or abs(t.d) > 1e-12:
        raise InputError(f"{path}: the geotransform is rotated or sheared (terms b={t.b:g}, d={t.d:g}); "
                         "only north-up rasters are supported: warp it first (gdalwarp)")
    if not np.isclose(abs(t.a), abs(t.e), rtol=1e-9):
        raise InputError(f"{path}: pixels are not square ({abs(t.a):g} x {abs(t.e):g} m); resample to square cells")
    res = abs(t.a)
    if nodata is not None:
        data[data == nodata] = np.nan
    rows = data.shape[0]
    # pixel (r, c) centre: x = c0 + (c + 0.5) a, y = f + (r + 0.5) e
    x0 = t.c + 0.5 * t.a if t.a > 0 else t.c + (data.shape[1] - 0.5) * t.a
    if t.a < 0:
        data = data[:, ::-1]
        extra = {k: v[:, ::-1] for k, v in extra.items()}
    if t.e < 0:
        data = data[::-1]
        extra = {k: v[::-1] for k, v in extra.items()}
        y0 = t.f + (rows - 0.5) * t.e
    else:
        y0 = t.f + 0.5 * t.e
    try:
        terrain = Terrain(data, res, (x0, y0))
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    return terrain, extra


def write_geotiff(path, terrain: Terrain, *, crs: str | None = None, layers: dict | None = None,
                  dtype: str = "float64") -> None:
    """Write a terrain as a north-up GeoTIFF (NaN nodata); ``layers`` become named extra bands."""
    rasterio = require("rasterio", "io")
    from affine import Affine  # rasterio's own dependency

    rows, cols = terrain.shape
    res = terrain.resolution
    west = terrain.origin[0] - res / 2
    north = terrain.origin[1] + (rows - 1) * res + res / 2
    bands = [("heights", terrain.heights)] + [(k, np.asarray(v, dtype=float)) for k, v in (layers or {}).items()]
    profile = dict(driver="GTiff", height=rows, width=cols, count=len(bands), dtype=dtype, nodata=np.nan,
                   transform=Affine(res, 0.0, west, 0.0, -res, north), compress="deflate")
    if crs:
        profile["crs"] = crs
    with rasterio.open(path, "w", **profile) as ds:
        for k, (name, arr) in enumerate(bands, start=1):
            ds.write(np.asarray(arr, dtype=dtype)[::-1], k)
            ds.set_band_description(k, name)
