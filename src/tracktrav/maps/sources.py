"""Where a site map's tasks read the DEM: windows of an in-memory array or of a GeoTIFF.

A source knows the DEM's geometry (shape, resolution, origin of cell [0, 0]) without holding its
heights, and reads the window ``[i0, i1) x [j0, j1)`` of cells (row i along +y, as `Terrain`).

* `ArraySource`: a `Terrain` in memory. On Ray the driver puts its heights into the object store
  once; every task of a node maps that one shared-memory copy (zero-copy, read-only) and copies
  out its window only.
* `GeoTiffSource`: a GeoTIFF file read through rasterio windows (a task reads only its window's
  blocks); every worker must see the file at the same path (a shared file system on a cluster).
  Rows and columns are flipped, nodata becomes NaN and the origin is computed exactly as
  `terrain.io.geotiff.read_geotiff` does, so a window equals the same cells of ``Terrain.load``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError, require
from ..terrain.dem import GridExtent, Terrain
from .checkpoint import terrain_digest


@dataclass(frozen=True)
class DemGeometry(GridExtent):
    """Shape, resolution and origin of a DEM, with the `Terrain` properties `map_grid` reads."""

    shape: tuple[int, int]
    resolution: float
    origin: tuple[float, float]


def window_terrain(heights: np.ndarray, geometry: DemGeometry, window) -> Terrain:
    """The `Terrain` of a window's heights in the DEM's frame (`Terrain.in_frame`): its lookups are
    the whole DEM's, bit for bit, and its origin is computed as `Terrain.crop` does.

    A window with no known cell becomes a terrain whose first cell is 0 m: that cell lies outside
    the footprint of every state the window serves (a halo away), so each state still reads as on
    unknown ground, and `Terrain` (which refuses an all-unknown DEM) can hold it.
    """
    i0, _, j0, _ = window
    res = geometry.resolution
    h = np.array(heights, dtype=np.float64)
    if not np.isfinite(h).any():
        h[0, 0] = 0.0
    return Terrain.in_frame(h, res, geometry.origin, (i0, j0))


class ArraySource:
    """Windows of an in-memory `Terrain`."""

    kind = "array"

    def __init__(self, terrain: Terrain):
        self.heights = terrain.heights
        self.geometry = DemGeometry(tuple(terrain.shape), float(terrain.resolution),
                                    (float(terrain.origin[0]), float(terrain.origin[1])))
        self._terrain = terrain

    def digest(self) -> str:
        rows, cols = self.geometry.shape
        return f"{rows} x {cols} cells at {self.geometry.resolution:g} m ({terrain_digest(self._terrain)})"

    def read(self, window) -> np.ndarray:
        i0, i1, j0, j1 = window
        return self.heights[i0:i1, j0:j1]

    def for_tasks(self, ray):
        """A copy of this source for Ray tasks: the heights in the object store, put once."""
        return _StoredArray(ray.put(self.heights), self.geometry)


class _StoredArray:
    """An `ArraySource` whose heights are a Ray object (resolved, zero-copy, inside the task)."""

    kind = "array"

    def __init__(self, ref, geometry: DemGeometry):
        self.refs = [ref]  # in a list: Ray passes it as a reference, the task fetches it when it reads
        self.geometry = geometry

    def read(self, window) -> np.ndarray:
        import ray

        i0, i1, j0, j1 = window
        return ray.get(self.refs[0])[i0:i1, j0:j1]


class GeoTiffSource:
    """Windows of a north-up GeoTIFF DEM (band 1), read through rasterio."""

    kind = "geotiff"

    def __init__(self, path, band: int = 1):
        rasterio = require("rasterio", "io")
        self.path = Path(path).resolve()
        self.band = int(band)
        try:
            with rasterio.open(self.path) as ds:
                t, rows, cols, self.nodata, count = ds.transform, ds.height, ds.width, ds.nodata, ds.count
        except Exception as exc:  # rasterio's RasterioIOError and friends
            raise InputError(f"{path}: not a readable GeoTIFF ({str(exc).splitlines()[0][:120]})") from None
        if self.band < 1 or self.band > count:
            raise InputError(f"{path}: band {band} does not exist (the file has {count})")
        if abs(t.b) > 1e-12 or abs(t.d) > 1e-12:
            raise InputError(f"{path}: the geotransform is rotated or sheared (terms b={t.b:g}, d={t.d:g}); "
                             "only north-up rasters are supported: warp it first (gdalwarp)")
        if not np.isclose(abs(t.a), abs(t.e), rtol=1e-9):
            raise InputError(f"{path}: pixels are not square ({abs(t.a):g} x {abs(t.e):g} m); resample to "
                             "square cells")
        if rows < 2 or cols < 2:
            raise InputError(f"{path}: a DEM needs at least 2 x 2 cells, got {rows} x {cols}")
        # as read_geotiff: the centre of the first column and of the southern row
        x0 = t.c + 0.5 * t.a if t.a > 0 else t.c + (cols - 0.5) * t.a
        y0 = t.f + (rows - 0.5) * t.e if t.e < 0 else t.f + 0.5 * t.e
        self.flip_x, self.flip_y = t.a < 0, t.e < 0
        self.geometry = DemGeometry((rows, cols), float(abs(t.a)), (float(x0), float(y0)))

    def digest(self) -> str:
        rows, cols = self.geometry.shape
        st = os.stat(self.path)
        return (f"{rows} x {cols} cells at {self.geometry.resolution:g} m ({self.path.name}, {st.st_size} bytes, "
                f"modified {st.st_mtime_ns})")

    def read(self, window) -> np.ndarray:
        rasterio = require("rasterio", "io")
        from rasterio.windows import Window

        i0, i1, j0, j1 = window
        rows, cols = self.geometry.shape
        r0, r1 = (rows - i1, rows - i0) if self.flip_y else (i0, i1)
        c0, c1 = (cols - j1, cols - j0) if self.flip_x else (j0, j1)
        with rasterio.open(self.path) as ds:
            data = ds.read(self.band, window=Window(c0, r0, c1 - c0, r1 - r0)).astype(np.float64)
        if self.nodata is not None:
            data[data == self.nodata] = np.nan
        if self.flip_y:
            data = data[::-1]
        if self.flip_x:
            data = data[:, ::-1]
        return data

    def for_tasks(self, ray):
        return self


def open_source(dem) -> "ArraySource | GeoTiffSource":
    """A source for a `Terrain` (in memory) or a path: GeoTIFF by window, other formats loaded whole."""
    if isinstance(dem, Terrain):
        return ArraySource(dem)
    path = Path(dem)
    if path.suffix.lower() in (".tif", ".tiff") and path.is_file():
        return GeoTiffSource(path)
    return ArraySource(Terrain.load(path))
