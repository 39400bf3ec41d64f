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


def frame_cell_centre(grid_origin, resolution: float, row: int, col: int) -> np.ndarray:
    """(x, y) of cell (row, col) of a frame whose cell [0, 0] is centred at ``grid_origin``, metres:
    the one formula (``origin + index * resolution``) every window's origin is computed with."""
    return np.array([float(grid_origin[0]) + col * resolution, float(grid_origin[1]) + row * resolution])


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
    grid_origin : ndarray of shape (2,), float64, metres, optional
        A window of a larger DEM (`Terrain.cells`, `Terrain.in_frame`): that DEM's ``origin``, the
        frame its cells are counted in. Default: ``origin``.
    grid_offset : (int, int), optional
        (row, col) of cell [0, 0] in that frame; ``origin`` must then be
        ``grid_origin + (col, row) * resolution`` (computed so). Default (0, 0).

    Every lookup (`height_at`, the kernels through `surface.grid_of`) computes a point's fractional
    cell index and the cells' centres in the frame, so a window answers with the whole DEM's floats,
    bit for bit; ``origin`` stays the window's first cell centre (extents, plots).
    """

    heights: np.ndarray
    resolution: float
    origin: np.ndarray
    grid_origin: np.ndarray | None = None
    grid_offset: tuple[int, int] = (0, 0)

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
        grid_origin, offset = self._check_frame(origin, resolution)
        heights = np.ascontiguousarray(heights)
        heights.setflags(write=False)
        origin.setflags(write=False)
        object.__setattr__(self, "heights", heights)
        object.__setattr__(self, "resolution", resolution)
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "grid_origin", grid_origin)
        object.__setattr__(self, "grid_offset", offset)

    def _check_frame(self, origin: np.ndarray, resolution: float):
        """(grid_origin, grid_offset) validated: the window's origin must be the frame's cell centre."""
        if self.grid_origin is None:
            if tuple(self.grid_offset) != (0, 0):
                raise InputError(f"terrain grid_offset {quote(self.grid_offset)} needs a grid_origin")
            return origin, (0, 0)
        try:
            grid_origin = np.array(self.grid_origin, dtype=np.float64).reshape(-1)
            offset = tuple(int(v) for v in self.grid_offset)
            whole = [float(v) == int(v) for v in self.grid_offset]
        except (TypeError, ValueError):
            grid_origin, offset, whole = np.full(1, np.nan), (0, 0), [False]
        if (grid_origin.shape != (2,) or not np.isfinite(grid_origin).all() or len(offset) != 2 or not all(whole)
                or np.abs(grid_origin).max() > MAX_COORDINATE):
            raise InputError(f"terrain grid_origin must be two finite numbers and grid_offset two whole numbers "
                             f"(row, col), got {quote(self.grid_origin)} and {quote(self.grid_offset)}")
        expected = frame_cell_centre(grid_origin, resolution, offset[0], offset[1])
        if not np.array_equal(origin, expected):
            raise InputError(f"terrain origin {quote(origin.tolist())} is not cell {offset} of its frame "
                             f"({expected[0]!r}, {expected[1]!r}): build windows with Terrain.in_frame or "
                             "Terrain.cells")
        grid_origin.setflags(write=False)
        return grid_origin, offset

    @classmethod
    def in_frame(cls, heights: ArrayLike, resolution: float, grid_origin, offset) -> "Terrain":
        """A window of a DEM: ``heights`` are the DEM's cells from (row, col) = ``offset`` on, and
        ``grid_origin`` (x, y) metres is the DEM's origin; its lookups are the DEM's, bit for bit."""
        res = check_positive(resolution, "terrain resolution")
        ox, oy = (float(v) for v in np.asarray(grid_origin, dtype=float).reshape(2))
        r0, c0 = (int(v) for v in offset)
        return cls(heights, res, frame_cell_centre((ox, oy), res, r0, c0), grid_origin=(ox, oy), grid_offset=(r0, c0))

    def cells(self, rows: tuple[int, int], cols: tuple[int, int]) -> "Terrain":
        """The window of cells [rows[0], rows[1]) x [cols[0], cols[1]) in this terrain's frame
        (its lookups equal this terrain's, bit for bit)."""
        (i0, i1), (j0, j1) = rows, cols
        r, c = self.grid_offset
        return Terrain.in_frame(self.heights[i0:i1, j0:j1], self.resolution, self.grid_origin, (r + i0, c + j0))

    @property
    def frame(self) -> tuple[tuple[float, float], tuple[int, int]]:
        """((x, y) of the frame's cell [0, 0], metres; (row, col) of this terrain's cell [0, 0] in it)."""
        return ((float(self.grid_origin[0]), float(self.grid_origin[1])),
                (int(self.grid_offset[0]), int(self.grid_offset[1])))

    def __setstate__(self, state: dict) -> None:
        """Unpickled (in a worker process): the arrays read-only again, as `__post_init__` leaves
        them. Compiled kernels are typed on that flag: a writable copy made numba compile a second
        version of every kernel that reads the terrain (about 10 s each) in the workers."""
        state.setdefault("grid_origin", state.get("origin"))  # pickled before windows had a frame
        state.setdefault("grid_offset", (0, 0))
        for name in ("heights", "origin", "grid_origin"):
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
        r0, c0 = self.grid_offset
        xs = self.grid_origin[0] + self.resolution * np.arange(c0, c0 + cols)
        ys = self.grid_origin[1] + self.resolution * np.arange(r0, r0 + rows)
        return np.meshgrid(xs, ys)

    def contains(self, x: ArrayLike, y: ArrayLike, margin: float = 0.0) -> np.ndarray:
        """Whether (x, y) lies at least ``margin`` metres inside the cell-centre bounds."""
        x_min, x_max, y_min, y_max = self.bounds
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        return (x >= x_min + margin) & (x <= x_max - margin) & (y >= y_min + margin) & (y <= y_max - margin)

    # ------------------------------------------------------------------ queries
    def _cell_coords(self, x, y):
        """Fractional (col, row) of (x, y) in the frame (of this terrain's cells: minus its offset)."""
        with np.errstate(over="ignore", invalid="ignore"):  # far-off points become inf and are refused
            fx = (np.asarray(x, dtype=float) - self.grid_origin[0]) / self.resolution
            fy = (np.asarray(y, dtype=float) - self.grid_origin[1]) / self.resolution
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
        from .surface import grid_of, heights_and_gradients

        return heights_and_gradients(grid_of(self), x, y)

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
        return self.cells((i0, i0 + n), (j0, j0 + n))

    def window(self, x: float, y: float, half_size: float) -> "Terrain":
        """The cells within ``half_size`` metres (in x and y) of world (x, y), clipped by the map's
        edges (unlike `crop`, which refuses a patch that does not fit); at least one cell. Both are
        windows in this terrain's frame (`cells`)."""
        x = check_finite_float(x, "x")
        y = check_finite_float(y, "y")
        half = check_positive(half_size, "half_size")
        rows, cols = self.shape
        fx, fy = self._cell_coords(x, y)
        if not (np.isfinite(fx) and np.isfinite(fy)):
            raise InputError(f"point (x={x:.6g}, y={y:.6g}) is too far from the terrain to be used")
        r0, c0 = self.grid_offset
        j0 = int(np.clip(np.ceil(fx - half / self.resolution) - c0, 0, cols - 1))
        j1 = int(np.clip(np.floor(fx + half / self.resolution) - c0, j0, cols - 1))
        i0 = int(np.clip(np.ceil(fy - half / self.resolution) - r0, 0, rows - 1))
        i1 = int(np.clip(np.floor(fy + half / self.resolution) - r0, i0, rows - 1))
        return self.cells((i0, i1 + 1), (j0, j1 + 1))

    def patch_window(self, x: float, y: float, half_size: float) -> tuple[int, int, int]:
        """(row, col, n) of the n x n window of cells centred on the cell nearest (x, y).

        n = 2 * ceil(half_size / resolution) + 1, so the window's size depends only on the
        resolution and ``half_size``, never on (x, y).
        """
        half = int(np.ceil(check_positive(half_size, "half_size") / self.resolution))
        n = 2 * half + 1
        fx, fy = self._cell_coords(x, y)
        r0, c0 = self.grid_offset
        # rounded in the frame (half to even is not shift-invariant), then counted from this terrain's
        # cell [0, 0]; compared as floats: x = 1e308 must not overflow int
        jc, ic = float(np.rint(fx)) - c0, float(np.rint(fy)) - r0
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
