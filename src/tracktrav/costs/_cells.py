"""Distances from a point to the nearest known cell centre of a DEM, searched ring by ring (numba).

The per-point half of `clearance.directed_hausdorff_grid` (M_vic = the cell centres); the two-pass
search over the points is `surface_distance.directed_hausdorff_two_pass`.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True, inline="always")
def _closer(h, dx, dy2, pz, r_max2, best2):
    """The smaller of ``best2`` and the squared distance to a cell (skipped if unknown or too far)."""
    if math.isnan(h):
        return best2
    dh2 = dx * dx + dy2
    if dh2 > r_max2:
        return best2
    dz = h - pz
    d2 = dh2 + dz * dz
    return d2 if d2 < best2 else best2


@numba.njit(cache=True, nogil=True, inline="always")
def _nearest_cell(px, py, grid):
    """(row, col) of the array's cell whose centre is nearest (x, y) horizontally, and the offset in
    cells (rounded in the grid's frame, `TerrainGrid`, then shifted into the array)."""
    rows, cols = grid.heights.shape
    r0, c0 = grid.row0, grid.col0
    fx = (px - grid.origin_x) * grid.inv_res
    fy = (py - grid.origin_y) * grid.inv_res
    jc = int(min(max(math.floor(fx + 0.5), float(c0)), c0 + cols - 1.0))
    ic = int(min(max(math.floor(fy + 0.5), float(r0)), r0 + rows - 1.0))
    return ic - r0, jc - c0, max(abs(fx - jc), abs(fy - ic))


@numba.njit(cache=True, nogil=True, inline="always")
def ring_bounds(ci, cj, k, n_rows, n_cols):
    """(i_lo, i_hi, j_lo, j_hi): the rows and columns of the square ring k around element (ci, cj)
    of an n_rows x n_cols grid, clipped to the grid (the ring is its border rows and columns)."""
    return max(ci - k, 0), min(ci + k, n_rows - 1), max(cj - k, 0), min(cj + k, n_cols - 1)


@numba.njit(cache=True, nogil=True)
def min_dist2(px, py, pz, grid, r_max2, stop2):
    """Squared distance from (px, py, pz) to the nearest finite cell centre within the radius.

    Visits square rings of cells around the nearest cell and stops when a ring's smallest possible
    horizontal distance reaches the best so far (exact), or as soon as the best is <= ``stop2``
    (the caller only needs to know it cannot raise the supremum). inf if no finite cell qualifies.
    ``grid`` : `TerrainGrid`; a cell's centre is computed in its frame.
    """
    heights, resolution, origin_x, origin_y = grid.heights, grid.resolution, grid.origin_x, grid.origin_y
    r0, c0 = grid.row0, grid.col0
    rows, cols = heights.shape
    ic, jc, e = _nearest_cell(px, py, grid)
    # every cell of ring k is at least (k - e) cells away horizontally
    k_last = max(max(ic, rows - 1 - ic), max(jc, cols - 1 - jc))
    best2 = np.inf
    for k in range(k_last + 1):
        lower = (k - e) * resolution
        if lower > 0.0:
            lower2 = lower * lower
            if lower2 >= best2 or lower2 > r_max2:
                break
        i_lo, i_hi, j_lo, j_hi = ring_bounds(ic, jc, k, rows, cols)
        for i in range(i_lo, i_hi + 1):
            dy = origin_y + (i + r0) * resolution - py
            dy2 = dy * dy
            if dy2 >= best2 or dy2 > r_max2:
                continue
            if i == ic - k or i == ic + k:  # a full row of the ring
                for j in range(j_lo, j_hi + 1):
                    best2 = _closer(heights[i, j], origin_x + (j + c0) * resolution - px, dy2, pz, r_max2, best2)
            else:  # only the ring's two side cells
                if jc - k >= 0:
                    j = jc - k
                    best2 = _closer(heights[i, j], origin_x + (j + c0) * resolution - px, dy2, pz, r_max2, best2)
                if jc + k <= cols - 1:
                    j = jc + k
                    best2 = _closer(heights[i, j], origin_x + (j + c0) * resolution - px, dy2, pz, r_max2, best2)
        if best2 <= stop2:
            break
    return best2


@numba.njit(cache=True, nogil=True, inline="always")
def upper_bound2(px, py, pz, grid, r_max2):
    """Squared distance to the horizontally nearest cell: an upper bound of the point's minimum (inf if unusable)."""
    ic, jc, _ = _nearest_cell(px, py, grid)
    h = grid.heights[ic, jc]
    if math.isnan(h):
        return np.inf
    dx = grid.origin_x + (jc + grid.col0) * grid.resolution - px
    dy = grid.origin_y + (ic + grid.row0) * grid.resolution - py
    dh2 = dx * dx + dy * dy
    if dh2 > r_max2:
        return np.inf
    dz = h - pz
    return dh2 + dz * dz
