"""Where a robot can be at all, and the cost-to-go heuristic of the search.

The DEM answers a state at (x, y) only when every cell centre within ``reach + sqrt(2) * resolution``
of (x, y) is on the grid and known (`tracktrav.terrain.surface.footprint_code`); the rule does not
depend on the yaw, so a lattice node that fails it is blocked at every heading (`free_nodes`).
The planner also blocks the nodes the geometric pass finds too tall (`tracktrav.plan.geometry`).

The heuristic (`cost_to_go`) is the least cost to the goal through passable nodes on the
16-connected grid of lattice nodes (moves (1, 0), (1, 1), (2, 1) and their mirrors), each edge its
length times the lesser least rate of its ends (`tracktrav.plan.geometry.rate_bounds`), divided by
1/cos(13.28 deg) = 1.0275, the most by which that grid's paths exceed a straight line; never less
than the straight-line distance times the least rate. Where the least rates are lower bounds of the
states' rates (on planes) every path costs at least it, so it does not overestimate, up to one
lattice spacing at the corners of blocked regions (where the grid cannot cut a corner that the
robot's sampled moves can).
"""

from __future__ import annotations

import math

import numpy as np

from .lattice import Lattice

#: the worst ratio of a 16-connected grid path to the straight line (half the 26.57 deg between moves)
GRID_EXCESS = 1.0 / math.cos(math.atan(0.5) / 2)
_MOVES = [(1, 0), (0, 1), (-1, 0), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1),
          (1, 2), (2, 1), (-1, 2), (-2, 1), (1, -2), (2, -1), (-1, -2), (-2, -1)]


def free_nodes(terrain, lattice: Lattice, reach: float) -> np.ndarray:
    """(rows, cols) bool: the DEM can answer a state at the node (at any yaw).

    Exactly `footprint_code`'s rule: the disk of radius ``reach + sqrt(2) * resolution`` around the node
    lies on the grid, and no unknown cell centre lies within it.
    """
    from scipy import ndimage
    from scipy.spatial import cKDTree

    rows, cols = lattice.shape
    ii, jj = np.mgrid[0:rows, 0:cols]
    x, y = lattice.xy(ii, jj)
    res = terrain.resolution
    fx = (x - terrain.origin[0]) / res
    fy = (y - terrain.origin[1]) / res
    rc = reach / res + math.sqrt(2.0)
    t_rows, t_cols = terrain.shape
    free = ((np.ceil(fx - rc) >= 0) & (np.floor(fx + rc) <= t_cols - 1)
            & (np.ceil(fy - rc) >= 0) & (np.floor(fy + rc) <= t_rows - 1))
    unknown = np.isnan(terrain.heights)
    if unknown.any():
        # the nearest unknown cell is on the edge of an unknown region, unless the node is inside one
        edge = unknown & ndimage.binary_dilation(~unknown)
        ui, uj = np.nonzero(edge)
        if len(ui):
            dist, _ = cKDTree(np.column_stack([uj, ui]).astype(float)).query(np.column_stack([fx.ravel(), fy.ravel()]))
            free &= dist.reshape(free.shape) > rc
        ci = np.clip(np.rint(fy), 0, t_rows - 1).astype(int)
        cj = np.clip(np.rint(fx), 0, t_cols - 1).astype(int)
        free &= ~unknown[ci, cj]
    return free


def node_values(terrain, lattice: Lattice, values: np.ndarray) -> np.ndarray:
    """(rows, cols): the DEM-shaped ``values`` at the cell under each lattice node."""
    rows, cols = lattice.shape
    ii, jj = np.mgrid[0:rows, 0:cols]
    x, y = lattice.xy(ii, jj)
    ci = np.clip(np.rint((y - terrain.origin[1]) / terrain.resolution), 0, terrain.shape[0] - 1).astype(int)
    cj = np.clip(np.rint((x - terrain.origin[0]) / terrain.resolution), 0, terrain.shape[1] - 1).astype(int)
    return values[ci, cj]


def node_rates(terrain, lattice: Lattice, rate_map: np.ndarray) -> np.ndarray:
    """(rows, cols): the least of a DEM-shaped map of rates over the square of one spacing around each node
    (so an edge between two nodes sees the least rate of the ground it crosses)."""
    from scipy import ndimage

    return node_values(terrain, lattice, ndimage.minimum_filter(rate_map, size=lattice.cells + 1, mode="nearest"))


def cost_to_go(lattice: Lattice, passable: np.ndarray, rate: np.ndarray, goal_ij: tuple[int, int]) -> np.ndarray:
    """(rows, cols): the least cost from each node to the goal node (inf where it cannot be reached).

    The cost of the 16-connected grid over the ``passable`` nodes (moves (1, 0), (1, 1), (2, 1) and
    mirrors; a (2, 1) move also needs the two nodes it passes between), each edge its length times the
    lesser ``rate`` of its ends, divided by `GRID_EXCESS`; never less than the straight-line distance
    times the least rate. With ``rate`` = 1 it is the distance of the module docstring.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    rows, cols = lattice.shape
    index = np.arange(rows * cols).reshape(rows, cols)
    src, dst, w = [], [], []
    for di, dj in _MOVES:
        here = (slice(max(0, -di), rows - max(0, di)), slice(max(0, -dj), cols - max(0, dj)))
        there = (slice(max(0, di), rows + min(0, di)), slice(max(0, dj), cols + min(0, dj)))
        both = passable[here] & passable[there]
        # a knight's move passes between two nodes: both must be passable too
        mids = (((di // 2, 0), (di // 2, dj)) if abs(di) == 2 else ((0, dj // 2), (di, dj // 2)) if abs(dj) == 2
                else ())
        for ei, ej in mids:
            both &= passable[slice(here[0].start + ei, here[0].stop + ei), slice(here[1].start + ej, here[1].stop + ej)]
        ia, ib = index[here][both], index[there][both]
        src.append(ia)
        dst.append(ib)
        w.append(math.hypot(di, dj) * lattice.spacing * np.minimum(rate[here][both], rate[there][both]))
    graph = coo_matrix((np.concatenate(w), (np.concatenate(src), np.concatenate(dst))),
                       shape=(rows * cols, rows * cols)).tocsr()
    d = dijkstra(graph, directed=True, indices=int(index[goal_ij]))
    d = d.reshape(rows, cols) / GRID_EXCESS
    ii, jj = np.mgrid[0:rows, 0:cols]
    straight = lattice.spacing * np.hypot(ii - goal_ij[0], jj - goal_ij[1]) * float(rate[passable].min(initial=1.0))
    return np.where(np.isfinite(d), np.maximum(d, straight), np.inf)

