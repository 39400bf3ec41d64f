"""Ground clearance G (paper eq. 1): directed Hausdorff distance from the robot's underside to the DEM.

    G = d_h(R, M_vic) = sup_{r in R} inf_{m in M_vic} |r - m|

R are uniform samples of the robot base's surfaces that face the terrain (world frame), M_vic the
3D cell centres ``(x_j, y_i, heights[i, j])`` of the known (finite) cells of the DEM around the
robot. The search uses the grid: for each sample it starts at the cell nearest in (x, y) and
visits square rings of cells around it, stopping as soon as a ring's smallest possible horizontal
distance exceeds the best distance found so far, which makes the result exact. A sample whose best
distance already falls at or below the running supremum is left early (it cannot raise it).

Because M_vic holds cell centres, a sample at height h above flat ground gives sqrt(h^2 + d^2),
with d its horizontal distance to the nearest cell centre (d <= resolution / sqrt(2)).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .._checks import check_positive
from ..errors import InputError
from ._checks import check_points3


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


@numba.njit(cache=True, nogil=True)
def directed_hausdorff_grid(points, heights, origin_x, origin_y, resolution, max_radius=np.inf):
    """Directed Hausdorff distance from ``points`` to the finite cell centres of a grid (numba kernel).

    Callable from Python and from other ``numba.njit`` code (serial; no allocation).

    Parameters
    ----------
    points : ndarray of shape (P, 3), float64, metres
        Samples of the robot's underside, world frame.
    heights : ndarray of shape (rows, cols), float64, metres
        ``heights[i, j]`` is the height of the cell centre ``(origin_x + j * resolution,
        origin_y + i * resolution)``; NaN cells are skipped.
    origin_x, origin_y : float, metres
        World (x, y) of the centre of cell [0, 0].
    resolution : float, metres (> 0)
    max_radius : float, metres, optional
        Only cells within this horizontal distance of a sample count as its vicinity.

    Returns
    -------
    float, metres: ``sup_r min_m |r - m|``. NaN if ``points`` is empty, holds a non-finite
    coordinate, or some sample has no finite cell within ``max_radius``.
    """
    rows, cols = heights.shape
    n_points = points.shape[0]
    if n_points == 0 or rows == 0 or cols == 0:
        return np.nan
    inv = 1.0 / resolution
    r_max2 = max_radius * max_radius
    sup2 = -1.0
    for p in range(n_points):
        px = points[p, 0]
        py = points[p, 1]
        pz = points[p, 2]
        if not (math.isfinite(px) and math.isfinite(py) and math.isfinite(pz)):
            return np.nan
        fx = (px - origin_x) * inv
        fy = (py - origin_y) * inv
        jc = int(min(max(math.floor(fx + 0.5), 0.0), cols - 1.0))
        ic = int(min(max(math.floor(fy + 0.5), 0.0), rows - 1.0))
        # every cell of ring k is at least (k - e) cells away horizontally
        e = max(abs(fx - jc), abs(fy - ic))
        k_last = max(max(ic, rows - 1 - ic), max(jc, cols - 1 - jc))
        best2 = np.inf
        for k in range(k_last + 1):
            lower = (k - e) * resolution
            if lower > 0.0:
                lower2 = lower * lower
                if lower2 >= best2 or lower2 > r_max2:
                    break
            i_lo = max(ic - k, 0)
            i_hi = min(ic + k, rows - 1)
            j_lo = max(jc - k, 0)
            j_hi = min(jc + k, cols - 1)
            for i in range(i_lo, i_hi + 1):
                dy = origin_y + i * resolution - py
                dy2 = dy * dy
                if dy2 >= best2 or dy2 > r_max2:
                    continue
                if i == ic - k or i == ic + k:  # a full row of the ring
                    for j in range(j_lo, j_hi + 1):
                        best2 = _closer(heights[i, j], origin_x + j * resolution - px, dy2, pz, r_max2, best2)
                else:  # only the ring's two side cells
                    if jc - k >= 0:
                        j = jc - k
                        best2 = _closer(heights[i, j], origin_x + j * resolution - px, dy2, pz, r_max2, best2)
                    if jc + k <= cols - 1:
                        j = jc + k
                        best2 = _closer(heights[i, j], origin_x + j * resolution - px, dy2, pz, r_max2, best2)
            if best2 <= sup2:
                break  # this sample cannot raise the supremum
        if best2 == np.inf:
            return np.nan
        if best2 > sup2:
            sup2 = best2
    return math.sqrt(sup2)


def ground_clearance(points, terrain, *, max_radius=None) -> float:
    """Ground clearance G of the paper's eq. 1.

    Parameters
    ----------
    points : array_like of shape (P, 3), metres
        Uniform samples of the robot base's terrain-facing surfaces in the world frame (for
        instance `tracktrav.robot.geometry.underside_samples` moved to the robot's pose).
    terrain : Terrain
        The DEM; its finite cell centres are M_vic. Pass a crop around the robot to restrict the
        vicinity, or use ``max_radius``.
    max_radius : float, optional
        Metres; a sample's vicinity is the cells within this horizontal distance. Default:
        the whole terrain.

    Returns
    -------
    float, metres; NaN if some sample has no known cell within ``max_radius``.

    Raises
    ------
    InputError
        If ``points`` is not a non-empty (P, 3) array of finite numbers, ``terrain`` is not a
        `Terrain` or ``max_radius`` is not a positive number.
    """
    from ..terrain.dem import Terrain

    if not isinstance(terrain, Terrain):
        raise InputError(f"terrain must be a tracktrav Terrain, got {type(terrain).__name__}")
    pts = check_points3(points, "points", allow_empty=False)
    radius = np.inf if max_radius is None else check_positive(max_radius, "max_radius")
    return float(directed_hausdorff_grid(pts, terrain.heights, float(terrain.origin[0]),
                                         float(terrain.origin[1]), float(terrain.resolution), radius))
