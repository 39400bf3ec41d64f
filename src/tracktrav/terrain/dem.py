"""`Terrain`: a digital elevation map (DEM) with height and normal queries on its triangulated surface.

Conventions (docs/conventions.md): ``heights[i, j]`` has row i along +y and column j along +x; cell (i, j)
has its centre at ``(origin_x + j * resolution, origin_y + i * resolution)``; NaN marks an unknown
cell. Between cell centres the surface is MuJoCo's height-field triangulation
(`tracktrav.terrain.surface`), so every query sees the ground the physics sees.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._typing import ArrayLike, PathLike
from .._checks import check_finite_float, check_positive
from ..errors import InputError, quote

# Bounds beyond which no real terrain lies and later arithmetic (squares, sums) overflows
MAX_HEIGHT = 1e5  # m; Earth's relief is within 1.1e4 m
MAX_COORDINATE = 1e9  # m; UTM northings are < 1e7 m
MIN_RESOLUTION, MAX_RESOLUTION = 1e-4, 1e4  # m per cell


def grid_bounds(shape, origin, resolution: float) -> tuple[float, float, float, float]:
    """(x_min, x_max, y_min, y_max) of the cell centres of a (rows, cols) grid whose cell [0, 0]
    centre is ``origin`` (x, y), metres."""
    rows, cols = shape
    x0, y0 = origin
    return (x0, x0 + (cols - 1) * resolution, y0, y0 + (rows - 1) * resolution)


def grid_size(shape, origin, resolution: float) -> tuple[float, float]:
    """(size_x, size_y) spanned by the cell centres of the grid of `grid_bounds`, metres."""
    x_min, x_max, y_min, y_max = grid_bounds(shape, origin, resolution)
    return (x_max - x_min, y_max - y_min)


class GridExtent:
    """The extent of a regular grid, for a class with ``shape`` (rows, cols), ``origin`` (x, y of
    the centre of cell [0, 0], metres) and ``resolution`` (metres per cell): `Terrain`, and the
    site maps' `DemGeometry` (a DEM's grid without its heights)."""

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the cell centres, metres."""
        return grid_bounds(self.shape, self.origin, self.resolution)

    @property
    def size(self) -> tuple[float, float]:
        """(size_x, size_y) spanned by the cell centres, metres."""
        return grid_size(self.shape, self.origin, self.resolution)


@dataclass(frozen=True, eq=False)
class Terrain(GridExtent):
    """A DEM on a regular grid.

    Parameters
    ----------
    heights : ndarray of shape (rows, cols), float64, metres
        Height of each cell centre; NaN = unknown.
    resolution : float
        Cell size, metres.
    origin : ndarray of shape (2,), float64, metres
        World (x, y) of the centre of cell [0, 0].
    """

    heights: np.ndarray
    resolution: float
    origin: np.ndarray

    def __post_init__(self):
        raw = self.heights if isinstance(self.heights, np.ndarray) else np.asarray(self.heights)
        if raw.dtype.kind not in "biuf":  # complex would lose its imaginary part, text would be parsed
            raise InputError(f"terrain heights must be real numbers (float or int), got dtype {raw.dtype}")
        heights = np.asarray(raw, dtype=np.float64)
        if heights.ndim != 2 or min(heights.shape) < 2:
            raise InputError(f"terrain heights must be a 2D array of at least 2 x 2 cells, got shape {heights.shape}")
        if not np.isfinite(heights).any():
            raise InputError("terrain heights are all NaN (unknown): a DEM needs at least some known cells")
        if np.isinf(heights).any():
            raise InputError("terrain heights contain +/-inf: use NaN for unknown cells")
        if np.nanmax(np.abs(heights)) > MAX_HEIGHT:
            raise InputError(f"terrain heights must lie within +/-{MAX_HEIGHT:g} m, got "
                             f"{np.nanmax(np.abs(heights)):.6g} m: check the units or the file")
        resolution = check_positive(self.resolution, "terrain resolution")
        if not MIN_RESOLUTION <= resolution <= MAX_RESOLUTION:
            raise InputError(f"terrain resolution must lie in [{MIN_RESOLUTION:g}, {MAX_RESOLUTION:g}] m per cell, "
                             f"got {resolution:.6g}")
        try:
            origin = np.asarray(self.origin, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            origin = np.full(1, np.nan)
        if origin.shape != (2,) or not np.isfinite(origin).all() or np.abs(origin).max() > MAX_COORDINATE:
            raise InputError(f"terrain origin must be two finite numbers (x, y) within +/-{MAX_COORDINATE:g} m, "
                             f"got {quote(self.origin)}")
        heights = np.ascontiguousarray(heights)
        heights.setflags(write=False)
        origin.setflags(write=False)
        object.__setattr__(self, "heights", heights)
        object.__setattr__(self, "resolution", resolution)
        object.__setattr__(self, "origin", origin)

    def __setstate__(self, state: dict) -> None:
        """Unpickled (in a worker process): the arrays read-only again, as `__post_init__` leaves
        them. Compiled kernels are typed on that flag: a writable copy made numba compile a second
        version of every kernel that reads the terrain (about 10 s each) in the workers."""
        for name in ("heights", "origin"):
            if isinstance(state.get(name), np.ndarray):
                state[name].setflags(write=False)
        self.__dict__.update(state)

    # ------------------------------------------------------------------ geometry
    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols) of the grid."""
        return self.heights.shape

    @property
    def unknown_fraction(self) -> float:
        """Fraction of cells that are NaN."""
        return float(np.isnan(self.heights).mean())

    def xy_grid(self) -> tuple[np.ndarray, np.ndarray]:
        """World coordinates of every cell centre, each of shape (rows, cols), metres."""
        rows, cols = self.shape
        xs = self.origin[0] + self.resolution * np.arange(cols)
        ys = self.origin[1] + self.resolution * np.arange(rows)
        return np.meshgrid(xs, ys)

    def contains(self, x: ArrayLike, y: ArrayLike, margin: float = 0.0) -> np.ndarray:
        """Whether (x, y) lies at least ``margin`` metres inside the cell-centre bounds."""
        x_min, x_max, y_min, y_max = self.bounds
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        return (x >= x_min + margin) & (x <= x_max - margin) & (y >= y_min + margin) & (y <= y_max - margin)

    # ------------------------------------------------------------------ queries
    def _cell_coords(self, x, y):
        with np.errstate(over="ignore", invalid="ignore"):  # far-off points become inf and are refused
            fx = (np.asarray(x, dtype=float) - self.origin[0]) / self.resolution
            fy = (np.asarray(y, dtype=float) - self.origin[1]) / self.resolution
        return fx, fy

    def height_at(self, x: ArrayLike, y: ArrayLike) -> np.ndarray:
        """Height of the DEM's surface (`tracktrav.terrain.surface`, MuJoCo's triangulation) at (x, y).

        Parameters
        ----------
        x, y : array_like of the same shape, metres

        Returns
        -------
        ndarray of that shape, metres; NaN outside the grid or on a triangle with an unknown corner.
        """
        return self._surface(x, y)[..., 0]

    def gradient_at(self, x: ArrayLike, y: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """(dz/dx, dz/dy) of the triangulated surface at world (x, y); NaN where unknown."""
        out = self._surface(x, y)
        return out[..., 1], out[..., 2]

    def _surface(self, x, y) -> np.ndarray:
        from .surface import heights_and_gradients

        return heights_and_gradients(self.heights, self.origin, self.resolution, x, y)

    def crop(self, x: float, y: float, half_size: float) -> "Terrain":
        """The square patch of cells within ``half_size`` metres (in x and y) of world (x, y).

        Raises
        ------
        InputError
            If the patch would reach beyond the terrain.
        """
        x = check_finite_float(x, "x")
        y = check_finite_float(y, "y")
        i0, j0, n = self.patch_window(x, y, half_size)
        return Terrain(self.heights[i0:i0 + n, j0:j0 + n], self.resolution,
                       (self.origin[0] + j0 * self.resolution, self.origin[1] + i0 * self.resolution))

    def window(self, x: float, y: float, half_size: float) -> "Terrain":
        """The cells within ``half_size`` metres (in x and y) of world (x, y), clipped by the map's
        edges (unlike `crop`, which refuses a patch that does not fit); at least one cell."""
        x = check_finite_float(x, "x")
        y = check_finite_float(y, "y")
        half = check_positive(half_size, "half_size")
        rows, cols = self.shape
        fx, fy = self._cell_coords(x, y)
        if not (np.isfinite(fx) and np.isfinite(fy)):
            raise InputError(f"point (x={x:.6g}, y={y:.6g}) is too far from the terrain to be used")
        j0 = int(np.clip(np.ceil(fx - half / self.resolution), 0, cols - 1))
        j1 = int(np.clip(np.floor(fx + half / self.resolution), j0, cols - 1))
        i0 = int(np.clip(np.ceil(fy - half / self.resolution), 0, rows - 1))
        i1 = int(np.clip(np.floor(fy + half / self.resolution), i0, rows - 1))
        return Terrain(self.heights[i0:i1 + 1, j0:j1 + 1], self.resolution,
                       (self.origin[0] + j0 * self.resolution, self.origin[1] + i0 * self.resolution))

    def patch_window(self, x: float, y: float, half_size: float) -> tuple[int, int, int]:
        """(row, col, n) of the n x n window of cells centred on the cell nearest (x, y).

        n = 2 * ceil(half_size / resolution) + 1, so the window's size depends only on the
        resolution and ``half_size``, never on (x, y).
        """
        half = int(np.ceil(check_positive(half_size, "half_size") / self.resolution))
        n = 2 * half + 1
        fx, fy = self._cell_coords(x, y)
        jc, ic = float(np.rint(fx)), float(np.rint(fy))  # compared as floats: x = 1e308 must not overflow int
        rows, cols = self.shape
        if not (half <= jc < cols - half and half <= ic < rows - half):
            x_min, x_max, y_min, y_max = self.bounds
            raise InputError(
                f"pose (x={x:.6g}, y={y:.6g}) is too near the terrain edge or outside it: the robot needs "
                f"{half * self.resolution:.2f} m of terrain around it, so x must lie in "
                f"[{x_min + half * self.resolution:.2f}, {x_max - half * self.resolution:.2f}] and y in "
                f"[{y_min + half * self.resolution:.2f}, {y_max - half * self.resolution:.2f}]")
        return int(ic) - half, int(jc) - half, n

    # ------------------------------------------------------------------ files
    @classmethod
    def load(cls, path: PathLike) -> "Terrain":
        """Load a terrain file (`.npz` as docs/conventions.md defines it, or any format `terrain.io` reads)."""
        from .io import load_terrain

        return load_terrain(path)

    def save(self, path: PathLike) -> None:
        """Write the terrain (`.npz`, or `.tif` with the io extra)."""
        from .io import save_terrain

        save_terrain(self, path)


def check_terrain(terrain, name: str = "terrain"):
    """Return ``terrain`` if it is a `tracktrav.Terrain`, else raise `InputError` naming its type."""
    if not isinstance(terrain, Terrain):
        raise InputError(f"{name} must be a tracktrav Terrain, got {type(terrain).__name__}")
    return terrain
