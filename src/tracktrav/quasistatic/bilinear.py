"""numba twin of `Terrain.height_at` / `Terrain.gradient_at`: bilinear height between cell centres."""

from __future__ import annotations

import math

import numba


@numba.njit(cache=True, nogil=True, inline="always")
def bilinear(heights, origin_x, origin_y, inv_res, x, y):
    """Bilinear height and gradient of a DEM at world (x, y).

    Parameters
    ----------
    heights : ndarray of shape (rows, cols), float64, metres (row i along +y, column j along +x)
    origin_x, origin_y : float, metres, world (x, y) of the centre of cell [0, 0]
    inv_res : float, 1 / resolution, 1/metres
    x, y : float, metres

    Returns
    -------
    (h, dh/dx, dh/dy) : floats, metres and dimensionless; all NaN outside the cell-centre bounds
    or next to an unknown cell, like `Terrain.height_at`.
    """
    rows, cols = heights.shape
    fx = (x - origin_x) * inv_res
    fy = (y - origin_y) * inv_res
    if not (fx >= 0.0 and fx <= cols - 1.0 and fy >= 0.0 and fy <= rows - 1.0):
        return math.nan, math.nan, math.nan
    j0 = min(int(fx), cols - 2)
    i0 = min(int(fy), rows - 2)
    tx = fx - j0
    ty = fy - i0
    h00 = heights[i0, j0]
    h01 = heights[i0, j0 + 1]
    h10 = heights[i0 + 1, j0]
    h11 = heights[i0 + 1, j0 + 1]
    a = h00 * (1.0 - tx) + h01 * tx
    b = h10 * (1.0 - tx) + h11 * tx
    h = a * (1.0 - ty) + b * ty
    gx = ((h01 - h00) * (1.0 - ty) + (h11 - h10) * ty) * inv_res
    gy = (b - a) * inv_res
    return h, gx, gy


@numba.njit(cache=True, nogil=True, inline="always")
def bilinear_height(heights, origin_x, origin_y, inv_res, x, y):
    """Bilinear height only (see `bilinear`); NaN outside or next to an unknown cell."""
    rows, cols = heights.shape
    fx = (x - origin_x) * inv_res
    fy = (y - origin_y) * inv_res
    if not (fx >= 0.0 and fx <= cols - 1.0 and fy >= 0.0 and fy <= rows - 1.0):
        return math.nan
    j0 = min(int(fx), cols - 2)
    i0 = min(int(fy), rows - 2)
    tx = fx - j0
    ty = fy - i0
    a = heights[i0, j0] * (1.0 - tx) + heights[i0, j0 + 1] * tx
    b = heights[i0 + 1, j0] * (1.0 - tx) + heights[i0 + 1, j0 + 1] * tx
    return a * (1.0 - ty) + b * ty
