"""Exact distances from points to the triangulated DEM surface, searched cell by cell (numba kernels).

The surface: each square between four known cell centres (i, j), (i, j+1), (i+1, j), (i+1, j+1)
is split along its diagonal from (i, j) to (i+1, j+1) into the triangles (00, 01, 11) and
(00, 11, 10); a triangle with an unknown (NaN) corner is left out. On a plane the surface is the
plane itself, so a sample h above flat ground is exactly h away, whatever the resolution.

`directed_hausdorff_two_pass` is the search over the points both kernels of G share (this
surface, and the cell centres of `_cells`).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from . import _cells


@numba.njit(cache=True, nogil=True, inline="always")
def _dot(ax, ay, az, bx, by, bz):
    return ax * bx + ay * by + az * bz


@numba.njit(cache=True, nogil=True)
def point_triangle_dist2(p, a, b, c):
    """Squared distance from point p to the triangle (a, b, c), metres^2.

    The closest point is found by the Voronoi regions of the triangle's vertices, edges and face
    (Ericson, Real-Time Collision Detection, 2005, section 5.1.5).

    Parameters
    ----------
    p, a, b, c : tuple of 3 floats (x, y, z), metres: the point and the triangle's corners.
    """
    px, py, pz = p
    ax, ay, az = a
    bx, by, bz = b
    cx, cy, cz = c
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = _dot(abx, aby, abz, apx, apy, apz)
    d2 = _dot(acx, acy, acz, apx, apy, apz)
    if d1 <= 0.0 and d2 <= 0.0:  # vertex a
        return _dot(apx, apy, apz, apx, apy, apz)
    bpx, bpy, bpz = px - bx, py - by, pz - bz
    d3 = _dot(abx, aby, abz, bpx, bpy, bpz)
    d4 = _dot(acx, acy, acz, bpx, bpy, bpz)
    if d3 >= 0.0 and d4 <= d3:  # vertex b
        return _dot(bpx, bpy, bpz, bpx, bpy, bpz)
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:  # edge ab
        v = d1 / (d1 - d3)
        qx, qy, qz = apx - v * abx, apy - v * aby, apz - v * abz
        return _dot(qx, qy, qz, qx, qy, qz)
    cpx, cpy, cpz = px - cx, py - cy, pz - cz
    d5 = _dot(abx, aby, abz, cpx, cpy, cpz)
    d6 = _dot(acx, acy, acz, cpx, cpy, cpz)
    if d6 >= 0.0 and d5 <= d6:  # vertex c
        return _dot(cpx, cpy, cpz, cpx, cpy, cpz)
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:  # edge ac
        w = d2 / (d2 - d6)
        qx, qy, qz = apx - w * acx, apy - w * acy, apz - w * acz
        return _dot(qx, qy, qz, qx, qy, qz)
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:  # edge bc
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        qx, qy, qz = bpx - w * (cx - bx), bpy - w * (cy - by), bpz - w * (cz - bz)
        return _dot(qx, qy, qz, qx, qy, qz)
    denom = 1.0 / (va + vb + vc)  # face
    v = vb * denom
    w = vc * denom
    qx = apx - abx * v - acx * w
    qy = apy - aby * v - acy * w
    qz = apz - abz * v - acz * w
    return _dot(qx, qy, qz, qx, qy, qz)


@numba.njit(cache=True, nogil=True)
def _square_dist2(px, py, pz, grid, i, j, r_max2, best2):
    """min(best2, squared distance to the two triangles of the array's square (i, j)); skips it by
    its bounding box. Its corners are computed in the grid's frame (`TerrainGrid`)."""
    heights, resolution = grid.heights, grid.resolution
    jf, i_f = j + grid.col0, i + grid.row0
    x0 = grid.origin_x + jf * resolution
    x1 = grid.origin_x + (jf + 1) * resolution
    y0 = grid.origin_y + i_f * resolution
    y1 = grid.origin_y + (i_f + 1) * resolution
    gx = max(0.0, max(x0 - px, px - x1))
    gy = max(0.0, max(y0 - py, py - y1))
    gh2 = gx * gx + gy * gy
    if gh2 > r_max2 or gh2 >= best2:
        return best2
    h00 = heights[i, j]
    h01 = heights[i, j + 1]
    h10 = heights[i + 1, j]
    h11 = heights[i + 1, j + 1]
    lo = np.inf
    hi = -np.inf
    for h in (h00, h01, h10, h11):
        if not math.isnan(h):
            lo = min(lo, h)
            hi = max(hi, h)
    if lo == np.inf:
        return best2
    gz = max(0.0, max(lo - pz, pz - hi))
    if gh2 + gz * gz >= best2:
        return best2
    if not (math.isnan(h00) or math.isnan(h11)):
        p = (px, py, pz)
        if not math.isnan(h01):
            best2 = min(best2, point_triangle_dist2(p, (x0, y0, h00), (x1, y0, h01), (x1, y1, h11)))
        if not math.isnan(h10):
            best2 = min(best2, point_triangle_dist2(p, (x0, y0, h00), (x1, y1, h11), (x0, y1, h10)))
    return best2


@numba.njit(cache=True, nogil=True, inline="always")
def _own_square(px, py, grid):
    """(row, col) of the array's square holding (x, y) (clipped to it) and the fractional position
    in it (computed in the grid's frame, then shifted into the array)."""
    rows, cols = grid.heights.shape
    r0, c0 = grid.row0, grid.col0
    fx = (px - grid.origin_x) * grid.inv_res
    fy = (py - grid.origin_y) * grid.inv_res
    sj = int(min(max(math.floor(fx), float(c0)), c0 + cols - 2.0))
    si = int(min(max(math.floor(fy), float(r0)), r0 + rows - 2.0))
    return si - r0, sj - c0, fx - sj, fy - si


@numba.njit(cache=True, nogil=True)
def _vertical_gap2(px, py, pz, grid):
    """Squared vertical distance to the surface straight below or above: an upper bound (inf if unknown)."""
    heights = grid.heights
    si, sj, tx, ty = _own_square(px, py, grid)
    if tx < 0.0 or tx > 1.0 or ty < 0.0 or ty > 1.0:
        return np.inf  # off the grid: no surface point straight below
    h00 = heights[si, sj]
    h11 = heights[si + 1, sj + 1]
    if tx >= ty:
        h01 = heights[si, sj + 1]
        z = h00 + tx * (h01 - h00) + ty * (h11 - h01)
    else:
        h10 = heights[si + 1, sj]
        z = h00 + ty * (h10 - h00) + tx * (h11 - h10)
    if math.isnan(z):
        return np.inf
    return (pz - z) * (pz - z)


@numba.njit(cache=True, nogil=True)
def _min_surface_dist2(px, py, pz, grid, r_max2, stop2):
    """Squared distance to the nearest known triangle whose square is within the radius; inf if none.

    Visits square rings of squares around the one holding the point until a ring's smallest
    possible horizontal distance reaches the best so far (exact), or the best is <= ``stop2``.
    """
    rows, cols = grid.heights.shape
    resolution = grid.resolution
    n_r, n_c = rows - 1, cols - 1
    si, sj, tx, ty = _own_square(px, py, grid)
    # squares of ring k >= 1 lie at least (k - 1 + m) cells away horizontally
    m = max(0.0, min(min(tx, 1.0 - tx), min(ty, 1.0 - ty)))
    k_last = max(max(si, n_r - 1 - si), max(sj, n_c - 1 - sj))
    best2 = np.inf
    for k in range(k_last + 1):
        if k >= 1:
            lower = (k - 1 + m) * resolution
            lower2 = lower * lower
            if lower2 >= best2 or lower2 > r_max2:
                break
        i_lo, i_hi, j_lo, j_hi = _cells.ring_bounds(si, sj, k, n_r, n_c)
        for i in range(i_lo, i_hi + 1):
            if i == si - k or i == si + k:
                for j in range(j_lo, j_hi + 1):
                    best2 = _square_dist2(px, py, pz, grid, i, j, r_max2, best2)
            else:
                if sj - k >= 0:
                    best2 = _square_dist2(px, py, pz, grid, i, sj - k, r_max2, best2)
                if sj + k <= n_c - 1:
                    best2 = _square_dist2(px, py, pz, grid, i, sj + k, r_max2, best2)
        if best2 <= stop2:
            break
    return best2


#: What a point's distance is measured to in `directed_hausdorff_two_pass`: the triangulated
#: surface (this module) or the known cell centres (`_cells`, M_vic of `clearance`'s "cells").
SURFACE, CELLS = 0, 1


@numba.njit(cache=True, nogil=True, inline="always")
def _upper_bound2(vicinity, px, py, pz, grid, r_max2):
    if vicinity == SURFACE:
        return _vertical_gap2(px, py, pz, grid)
    return _cells.upper_bound2(px, py, pz, grid, r_max2)


@numba.njit(cache=True, nogil=True, inline="always")
def _exact_dist2(vicinity, px, py, pz, grid, r_max2, stop2):
    if vicinity == SURFACE:
        return _min_surface_dist2(px, py, pz, grid, r_max2, stop2)
    return _cells.min_dist2(px, py, pz, grid, r_max2, stop2)


@numba.njit(cache=True, nogil=True)
def directed_hausdorff_two_pass(points, grid, max_radius, vicinity):
    """sup over ``points`` (P, 3) of the distance to ``vicinity`` (`SURFACE` or `CELLS`), metres; NaN
    if a point is not finite or has nothing known within ``max_radius``. Both kernels of G search so.

    Pass 1 searches exactly the point with the largest cheap upper bound of its distance, which
    starts the supremum; pass 2 skips every point whose upper bound is no larger than the supremum
    (it cannot raise it) and searches the others with early exit at the supremum. One scratch array.
    (The distance is chosen by a flag, not passed as a function: numba will not cache a kernel
    that receives these functions as arguments.)
    """
    n_points = points.shape[0]
    r_max2 = max_radius * max_radius
    upper2 = np.empty(n_points)  # each point's upper bound, kept for pass 2
    first = 0
    for p in range(n_points):
        px, py, pz = points[p, 0], points[p, 1], points[p, 2]
        if not (math.isfinite(px) and math.isfinite(py) and math.isfinite(pz)):
            return np.nan
        upper2[p] = _upper_bound2(vicinity, px, py, pz, grid, r_max2)
        if upper2[p] > upper2[first]:
            first = p
    sup2 = _exact_dist2(vicinity, points[first, 0], points[first, 1], points[first, 2], grid, r_max2, -1.0)
    if sup2 == np.inf:
        return np.nan
    for p in range(n_points):
        if upper2[p] <= sup2:
            continue
        best2 = _exact_dist2(vicinity, points[p, 0], points[p, 1], points[p, 2], grid, r_max2, sup2)
        if best2 == np.inf:
            return np.nan
        if best2 > sup2:
            sup2 = best2
    return math.sqrt(sup2)


@numba.njit(cache=True, nogil=True)
def directed_hausdorff_surface(points, grid, max_radius=np.inf):
    """Directed Hausdorff distance from ``points`` to the triangulated DEM surface (numba kernel).

    Callable from Python and from other ``numba.njit`` code (serial; one scratch array). The two
    passes of `directed_hausdorff_two_pass`, a sample's vertical gap to the surface being the upper bound
    of its distance.

    Parameters
    ----------
    points : ndarray of shape (P, 3), float64, metres, world frame
    grid : TerrainGrid (`tracktrav.terrain.surface.grid_of`: the DEM's heights, rows, cols >= 2,
        NaN = unknown, and where its cells are)
    max_radius : float, metres, optional
        Only squares within this horizontal distance of a sample count as its vicinity.

    Returns
    -------
    float, metres. NaN if ``points`` is empty or not finite, or a sample has no known triangle
    within ``max_radius``.
    """
    rows, cols = grid.heights.shape
    if points.shape[0] == 0 or rows < 2 or cols < 2:
        return np.nan
    return directed_hausdorff_two_pass(points, grid, max_radius, SURFACE)
