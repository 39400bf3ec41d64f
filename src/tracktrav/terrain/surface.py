"""The DEM's surface: the triangulation MuJoCo's height field uses (docs/conventions.md).

Each square of four neighbouring cell centres (i, j), (i, j+1), (i+1, j), (i+1, j+1) is split
along its diagonal from (i, j) to (i+1, j+1) into the triangles (00, 01, 11) (below the diagonal,
tx >= ty) and (00, 11, 10) (above it). Heights are linear inside each triangle, so the surface is
continuous and its gradient is constant per triangle. These numba kernels are the one home of that
surface: `Terrain.height_at`, the quasi-static solver, Algorithm 2 and G all read it.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def _locate(rows, cols, row0, col0, origin_x, origin_y, inv_res, x, y):
    """(inside, i, j, tx, ty): the square (i, j) of the array holding world (x, y) and the position in it.

    The array is the window of a grid whose cell [0, 0] is centred at (origin_x, origin_y), its
    first cell being the grid's cell (row0, col0). The fractional index and the position in the
    square are computed in the grid's frame, so a window gives the whole grid's floats bit for bit;
    only the array's index is shifted (an integer subtraction).
    """
    fx = (x - origin_x) * inv_res
    fy = (y - origin_y) * inv_res
    if not (fx >= col0 and fx <= col0 + cols - 1.0 and fy >= row0 and fy <= row0 + rows - 1.0):
        return False, 0, 0, 0.0, 0.0
    j = min(int(fx), col0 + cols - 2)
    i = min(int(fy), row0 + rows - 2)
    return True, i - row0, j - col0, fx - j, fy - i


@numba.njit(cache=True, nogil=True, inline="always")
def _triangle_height(heights, i, j, tx, ty):
    h00 = heights[i, j]
    h11 = heights[i + 1, j + 1]
    if tx >= ty:
        return h00 + tx * (heights[i, j + 1] - h00) + ty * (h11 - heights[i, j + 1])
    return h00 + ty * (heights[i + 1, j] - h00) + tx * (h11 - heights[i + 1, j])


@numba.njit(cache=True, nogil=True, inline="always")
def _triangle_height_gradient(heights, i, j, tx, ty, inv_res):
    h00 = heights[i, j]
    h11 = heights[i + 1, j + 1]
    if tx >= ty:
        h01 = heights[i, j + 1]
        gx, gy = h01 - h00, h11 - h01
    else:
        h10 = heights[i + 1, j]
        gx, gy = h11 - h10, h10 - h00
    return h00 + tx * gx + ty * gy, gx * inv_res, gy * inv_res


@numba.njit(cache=True, nogil=True)
def surface_height(heights, origin_x, origin_y, inv_res, x, y):
    """Height of the triangulated DEM at world (x, y), on a bare array (`grid_height` on a `TerrainGrid`).

    Parameters
    ----------
    heights : ndarray of shape (rows, cols), float64, metres (row i along +y, column j along +x)
    origin_x, origin_y : float, metres, world (x, y) of the centre of cell [0, 0]
    inv_res : float, 1 / resolution, 1/metres
    x, y : float, metres

    Returns
    -------
    float, metres; NaN outside the cell-centre bounds or on a triangle with an unknown corner.
    """
    inside, i, j, tx, ty = _locate(heights.shape[0], heights.shape[1], 0, 0, origin_x, origin_y, inv_res, x, y)
    if not inside:
        return math.nan
    return _triangle_height(heights, i, j, tx, ty)


@numba.njit(cache=True, nogil=True)
def surface_height_gradient(heights, origin_x, origin_y, inv_res, x, y):
    """Height and gradient of the triangulated DEM at world (x, y), on a bare array.

    Returns
    -------
    (h, dh/dx, dh/dy) : metres and dimensionless; all NaN where `surface_height` is NaN. On a
    triangle edge the gradient is that of the triangle `surface_height` reads.
    """
    inside, i, j, tx, ty = _locate(heights.shape[0], heights.shape[1], 0, 0, origin_x, origin_y, inv_res, x, y)
    if not inside:
        return math.nan, math.nan, math.nan
    return _triangle_height_gradient(heights, i, j, tx, ty, inv_res)


@numba.njit(cache=True, nogil=True)
def grid_height(grid, x, y):
    """`surface_height` on a `TerrainGrid` (in its frame: a window reads the whole grid's floats).

    Parameters
    ----------
    grid : TerrainGrid. x, y : float, metres.

    Returns
    -------
    float, metres; NaN off the grid's cell-centre bounds or on a triangle with an unknown corner.
    """
    heights = grid.heights
    inside, i, j, tx, ty = _locate(heights.shape[0], heights.shape[1], grid.row0, grid.col0, grid.origin_x,
                                   grid.origin_y, grid.inv_res, x, y)
    if not inside:
        return math.nan
    return _triangle_height(heights, i, j, tx, ty)


@numba.njit(cache=True, nogil=True)
def grid_height_gradient(grid, x, y):
    """`surface_height_gradient` on a `TerrainGrid`: (h, dh/dx, dh/dy), NaN where unknown or off it."""
    heights = grid.heights
    inside, i, j, tx, ty = _locate(heights.shape[0], heights.shape[1], grid.row0, grid.col0, grid.origin_x,
                                   grid.origin_y, grid.inv_res, x, y)
    if not inside:
        return math.nan, math.nan, math.nan
    return _triangle_height_gradient(heights, i, j, tx, ty, grid.inv_res)


@numba.njit(cache=True, nogil=True)
def _heights_and_gradients(grid, xs, ys, out):
    for k in range(xs.shape[0]):
        out[k, 0], out[k, 1], out[k, 2] = grid_height_gradient(grid, xs[k], ys[k])


def heights_and_gradients(grid, x, y) -> np.ndarray:
    """`grid_height_gradient` at many points.

    Parameters
    ----------
    grid : TerrainGrid (`grid_of` a `Terrain`)
    x, y : array_like of one shape S, metres

    Returns
    -------
    ndarray of shape S + (3,): (h, dh/dx, dh/dy), NaN where unknown or outside.
    """
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    out = np.empty((x.size, 3))
    _heights_and_gradients(grid, np.ascontiguousarray(x.ravel()), np.ascontiguousarray(y.ravel()), out)
    return out.reshape(x.shape + (3,))


# ---------------------------------------------------------------------------------------- the grid
#: tiles of SLOPE_BLOCK x SLOPE_BLOCK cells over which `TerrainGrid.slope_blocks` bounds the slope.
SLOPE_BLOCK = 8

TerrainGrid = namedtuple("TerrainGrid", [
    "heights",       # (rows, cols) float64, metres, NaN = unknown
    "origin_x", "origin_y",  # world (x, y) of the centre of cell [0, 0], metres
    "resolution", "inv_res",  # metres per cell and its inverse
    "unknown_sat",   # (rows + 1, cols + 1) int64 summed-area table of the unknown cells
    "slope_blocks",  # (ceil(rows / B), ceil(cols / B)) bound of |grad h| over each tile of B x B cells
    "row0", "col0",  # int: the grid's cell (row0, col0) is heights[0, 0] (a window of a larger DEM; else 0)
])
TerrainGrid.__doc__ = """A DEM's heights and the tables of its footprint checks, for the compiled kernels.

``origin_x, origin_y`` is the world (x, y) of the centre of the *frame's* cell [0, 0] and
``heights[0, 0]`` is the frame's cell (row0, col0): a window of a larger DEM keeps that DEM's
origin and its own offset, so every kernel computes a point's fractional index
``(x - origin_x) * inv_res`` and a cell's centre ``origin_x + j * resolution`` (j counted in the
frame) with the very floats of the whole DEM, and only shifts the array's index
(``heights[i - row0, j - col0]``). Offsets 0: an ordinary grid.
"""

#: footprint codes of `footprint_code`
FOOTPRINT_OK, FOOTPRINT_OFF_MAP, FOOTPRINT_UNKNOWN = 0, 1, 2


def grid_from_heights(heights: np.ndarray, origin, resolution: float, offset=(0, 0)) -> TerrainGrid:
    """The `TerrainGrid` of a DEM: its arrays plus the tables that make footprint checks O(1).

    ``origin`` (x, y) metres is the centre of the frame's cell [0, 0] and ``offset`` (row0, col0)
    the frame's index of ``heights[0, 0]`` (see `TerrainGrid`; default: the array is the frame).
    The tables are the window's own; a window whose offsets are multiples of `SLOPE_BLOCK` has the
    whole DEM's slope blocks over the cells it holds (their extra neighbours aside, which the site
    maps' windows include).

    ``slope_blocks`` holds, per tile, the largest height difference between two cells that share
    a triangle of the surface (edge or diagonal neighbours) touching the tile, divided by the
    resolution: a bound of the surface's slope |grad h| there (a triangle's gradient has both
    components bounded by its edges' slopes, so |grad h| <= sqrt(2) max edge slope).
    """
    heights = np.ascontiguousarray(heights, dtype=float)
    unknown = np.isnan(heights)
    sat = np.zeros((heights.shape[0] + 1, heights.shape[1] + 1), np.int64)
    sat[1:, 1:] = np.cumsum(np.cumsum(unknown, axis=0), axis=1)
    h = np.where(unknown, 0.0, heights)
    d = np.zeros_like(h)
    for diff, lo, hi in ((np.abs(np.diff(h, axis=1)), (slice(None), slice(None, -1)), (slice(None), slice(1, None))),
                         (np.abs(np.diff(h, axis=0)), (slice(None, -1), slice(None)), (slice(1, None), slice(None))),
                         (np.abs(h[1:, 1:] - h[:-1, :-1]), (slice(None, -1), slice(None, -1)),
                          (slice(1, None), slice(1, None)))):
        d[lo] = np.maximum(d[lo], diff)
        d[hi] = np.maximum(d[hi], diff)
    b = SLOPE_BLOCK
    rows, cols = h.shape
    pad = np.zeros((-(-rows // b) * b, -(-cols // b) * b))
    pad[:rows, :cols] = d
    blocks = pad.reshape(pad.shape[0] // b, b, pad.shape[1] // b, b).max(axis=(1, 3)) * np.sqrt(2.0) / resolution
    return TerrainGrid(heights, float(origin[0]), float(origin[1]), float(resolution), 1.0 / float(resolution),
                       sat, np.ascontiguousarray(blocks), int(offset[0]), int(offset[1]))


@numba.njit(cache=True, nogil=True)
def footprint_code(grid, x, y, reach):
    """The one rule of which states a DEM can answer, shared by both stabilisers.

    Every cell centre within ``reach + sqrt(2) * resolution`` of (x, y) (so every corner of every
    triangle the robot can touch) must be on the grid and known.

    Parameters
    ----------
    grid : TerrainGrid
    x, y : float, metres; reach : float, metres (`RobotModel.reach`).

    Returns
    -------
    (code, max_slope): code FOOTPRINT_OK / FOOTPRINT_OFF_MAP / FOOTPRINT_UNKNOWN, and a bound of the
    surface's slope |grad h| over the footprint (dimensionless).
    """
    heights = grid.heights
    rows, cols = heights.shape
    r0, c0 = grid.row0, grid.col0
    fx = (x - grid.origin_x) * grid.inv_res
    fy = (y - grid.origin_y) * grid.inv_res
    rc = reach * grid.inv_res + math.sqrt(2.0)
    if not (math.isfinite(fx) and math.isfinite(fy) and abs(fx) < 1e15 and abs(fy) < 1e15):
        return FOOTPRINT_OFF_MAP, 0.0
    # cell indices in the grid's frame (floats as on the whole DEM), then shifted into the array
    j_lo, j_hi = int(math.ceil(fx - rc)), int(math.floor(fx + rc))
    i_lo, i_hi = int(math.ceil(fy - rc)), int(math.floor(fy + rc))
    if j_lo < c0 or i_lo < r0 or j_hi > c0 + cols - 1 or i_hi > r0 + rows - 1:
        return FOOTPRINT_OFF_MAP, 0.0
    sat = grid.unknown_sat
    a_lo, a_hi, b_lo, b_hi = i_lo - r0, i_hi - r0, j_lo - c0, j_hi - c0
    if sat[a_hi + 1, b_hi + 1] - sat[a_lo, b_hi + 1] - sat[a_hi + 1, b_lo] + sat[a_lo, b_lo] > 0:
        for i in range(i_lo, i_hi + 1):
            dy2 = (i - fy) * (i - fy)
            for j in range(j_lo, j_hi + 1):
                if (j - fx) * (j - fx) + dy2 <= rc * rc and heights[i - r0, j - c0] != heights[i - r0, j - c0]:
                    return FOOTPRINT_UNKNOWN, 0.0
    smax = 0.0
    blocks = grid.slope_blocks
    for bi in range(a_lo // SLOPE_BLOCK, a_hi // SLOPE_BLOCK + 1):
        for bj in range(b_lo // SLOPE_BLOCK, b_hi // SLOPE_BLOCK + 1):
            smax = max(smax, blocks[bi, bj])
    return FOOTPRINT_OK, smax


#: one-line reasons of the footprint codes: the same words for both stabilisers
FOOTPRINT_REASONS = {
    FOOTPRINT_OFF_MAP: ("off map: the pose is too near the terrain edge or outside it (the robot's reach plus a "
                        "cell and a half must lie on the terrain)"),
    FOOTPRINT_UNKNOWN: "unknown terrain: NaN cells within the robot's reach (plus a cell and a half)",
}

_GRIDS: dict = {}


def grid_of(terrain) -> TerrainGrid:
    """The `TerrainGrid` of a `Terrain` in its index frame (`Terrain.frame`), cached while the same
    heights array is in use."""
    key = id(terrain.heights)
    hit = _GRIDS.get(key)
    frame = terrain.frame
    sig = (frame, float(terrain.resolution))
    if hit is not None and hit[0] is terrain.heights and hit[2] == sig:
        return hit[1]
    (ox, oy), offset = frame
    grid = grid_from_heights(terrain.heights, (ox, oy), terrain.resolution, offset)
    if len(_GRIDS) > 8:
        _GRIDS.clear()
    _GRIDS[key] = (terrain.heights, grid, sig)
    return grid


def footprint_reason(terrain, x: float, y: float, reach: float) -> str:
    """Why the DEM cannot answer a state at (x, y) ("" when it can): `footprint_code`'s rule."""
    code, _ = footprint_code(grid_of(terrain), float(x), float(y), float(reach))
    return FOOTPRINT_REASONS.get(int(code), "")
