"""Ground clearance G (paper eq. 1): directed Hausdorff distance from the robot's underside to the DEM.

    G = d_h(R, M_vic) = sup_{r in R} inf_{m in M_vic} |r - m|

R are uniform samples of the robot base's surfaces that face the terrain (world frame). M_vic, the
DEM "in the vicinity of the robot", is either its triangulated surface (default; see
`surface_distance`) or the 3D cell centres ``(x_j, y_i, heights[i, j])`` of its known cells (the
paper's literal "points of the DEM"; `directed_hausdorff_grid`). On flat ground the first gives
exactly the height of the underside; the second sqrt(h^2 + d^2), d <= resolution / sqrt(2) being a
sample's horizontal offset from the nearest cell centre.

Both searches use the grid: for each sample they start at the cell nearest in (x, y) and visit
square rings of cells around it, stopping as soon as a ring's smallest possible horizontal distance
exceeds the best distance found so far, which makes the result exact. A sample whose best distance
already falls at or below the running supremum is left early (it cannot raise it), and the sample
with the largest cheap upper bound is searched first so that most samples are skipped outright.
"""

from __future__ import annotations


from typing import TYPE_CHECKING
import numba
import numpy as np

from .._typing import ArrayLike
from .._checks import check_positive
from ..terrain.dem import check_terrain
from ..errors import InputError
from ._checks import check_finite_points3, check_points3
from .surface_distance import CELLS, directed_hausdorff_surface, directed_hausdorff_two_pass

if TYPE_CHECKING:  # (names of the hints only; importing them here would be circular)
    from ..terrain.dem import Terrain


@numba.njit(cache=True, nogil=True)
def directed_hausdorff_grid(points, grid, max_radius=np.inf):
    """Directed Hausdorff distance from ``points`` to the finite cell centres of a grid (numba kernel).

    Callable from Python and from other ``numba.njit`` code (serial; one scratch array). The two
    passes of `surface_distance.directed_hausdorff_two_pass`, a sample's distance to its horizontally
    nearest cell being the upper bound of its distance.

    Parameters
    ----------
    points, grid
        As for `directed_hausdorff_surface` (``grid.heights[i, j]`` is the height of the cell centre
        ``(origin_x + (j + col0) * resolution, origin_y + (i + row0) * resolution)``, `TerrainGrid`;
        NaN cells are skipped).
    max_radius : float, metres, optional
        Only cells within this horizontal distance of a sample count as its vicinity.

    Returns
    -------
    float, metres: ``sup_r min_m |r - m|``. NaN if ``points`` is empty, holds a non-finite
    coordinate, or some sample has no finite cell within ``max_radius``.
    """
    rows, cols = grid.heights.shape
    if points.shape[0] == 0 or rows == 0 or cols == 0:
        return np.nan
    return directed_hausdorff_two_pass(points, grid, max_radius, CELLS)


def ground_clearance(points: ArrayLike, terrain: Terrain, *, m_vic: str = "surface",
                     max_radius: float | None = None) -> float:
    """Ground clearance G of the paper's eq. 1.

    Parameters
    ----------
    points : array_like of shape (P, 3), metres
        Uniform samples of the robot base's terrain-facing surfaces in the world frame (for
        instance `tracktrav.robot.geometry.underside_samples` moved to the robot's pose).
    terrain : Terrain
        The DEM. Pass a crop around the robot to restrict the vicinity, or use ``max_radius``.
    m_vic : {"surface", "cells"}, optional
        What M_vic is. ``"surface"`` (default): the DEM's triangulated surface
        (`directed_hausdorff_surface`), so a sample h above flat ground is h away at any resolution.
        ``"cells"``: the finite cell centres (`directed_hausdorff_grid`), the paper's literal "points
        of the DEM"; a sample h above flat ground then counts sqrt(h^2 + d^2), d <= resolution / sqrt(2)
        its horizontal offset from the nearest centre.
    max_radius : float, optional
        Metres; a sample's vicinity is the cells (squares) within this horizontal distance.
        Default: the whole terrain.

    Returns
    -------
    float, metres; NaN if some sample has no known terrain within ``max_radius``.

    Raises
    ------
    InputError
        If ``points`` is not a non-empty (P, 3) array of finite numbers, ``terrain`` is not a
        `Terrain`, ``m_vic`` is not one of the two choices or ``max_radius`` is not a positive number.
    """
    check_terrain(terrain)
    if m_vic not in _KERNELS:
        raise InputError(f"m_vic must be 'surface' or 'cells', got {m_vic!r}")
    pts = check_points3(points, "points", allow_empty=False, finite=False)
    radius = np.inf if max_radius is None else check_positive(max_radius, "max_radius")
    from ..terrain.surface import grid_of

    g = _KERNELS[m_vic](pts, grid_of(terrain), radius)
    if g != g:  # NaN: bad points (the kernels give NaN for them too) or no known terrain near a sample
        check_finite_points3(pts, "points")
    return float(g)


_KERNELS = {"surface": directed_hausdorff_surface, "cells": directed_hausdorff_grid}
