"""Flipper hull edges that dip below the surface between their samples (numba kernels).

The support solve keeps every contact sample above the DEM's surface and every gathered terrain
vertex outside the robot's shapes. A flipper's hull at its start angle is sampled at its corners
and every `tracktrav.robot.compiled.FLIPPER_EDGE_SPACING` along its edges, so a terrain edge (a
cliff's rim between two DEM vertices) can cross a hull edge between two samples, inside the hull,
where neither test sees it: up to 7.4 mm deep on the NIST stepfield's one-cell cliffs.

Along a segment the surface is linear between the segment's crossings of the triangles' edges, so
the deepest point of a hull edge under the surface is at one of its samples or at such a crossing
(`tracktrav.geometry.flippers.segment_gap`, exact). A hull edge more than `PENETRATION_TOL` below
the surface names the terrain edge it crosses there (`hull_crossings`). That terrain edge joins
the solve's gathered vertices as one vertex of the flipper's hull primitive: its point deepest
inside the hull, re-chosen at every pose the solve evaluates (`refresh_crossings`; a fixed point
would let the hull's lateral face slip past it by a roll of microradians while the edge stays
inside). The solve then keeps it outside the hull like any other vertex, and the state is solved
again (`_kernel._with_crossings`, at most `MAX_ROUNDS` times).

Only a flipper that Algorithm 2 finds in contact at its start angle can dip below the surface: a
hull that is `GRAZE` or more above the surface everywhere does not, so the test costs nothing on
the other states.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..geometry.flippers import GRAZE, segment_gap
from ..terrain.surface import grid_height
from ._gaps import primitive_gap
from ._kinematics import sample_in_base

#: a flipper hull may sink this far (m) into the surface at its start angle: the grazing rule's distance.
PENETRATION_TOL = GRAZE
#: solves with the crossings added, at most (each round adds the crossings the last solve left).
MAX_ROUNDS = 3
#: crossings kept per flipper and round (`Workspace.xbuf` holds MAX_ROUNDS x this per flipper).
CROSSINGS_PER_FLIPPER = 16
#: a crossing is on a terrain edge when its grid coordinate is this near (cells) to the edge's line.
ON_EDGE = 1e-7


@numba.njit(cache=True, nogil=True)
def hull_crossings(robot, grid, ws, k, slope):
    """Append to ``ws.xbuf`` the terrain edges where flipper k's hull, at its start angle and the
    pose in ``ws``, dips more than `PENETRATION_TOL` below the surface between two of its samples.

    Parameters
    ----------
    robot : RobotArrays; grid : TerrainGrid; ws : Workspace (its frame R, T, cq, sq is the pose).
    k : the flipper. slope : bound of the surface's slope under the robot (`footprint_code`).

    Returns
    -------
    int: how many terrain edges were appended (rows (x1, y1, z1, x2, y2, z2, primitive), world, m;
    ``ws.n_near[2]`` counts them all).
    """
    R, T, cq, sq = ws.R, ws.T, ws.cq, ws.sq
    pts, roots, piv = robot.pts, robot.pts_root, robot.bogie_pivot
    nf = robot.flip_start.shape[0]
    q = robot.prim_kind.shape[0] - nf + k  # the flippers' hulls are the last primitives
    first = robot.n_base_pts + robot.flip_vidx[k]  # its samples: the profile on one face, then the other
    n = (robot.flip_vidx[k + 1] - robot.flip_vidx[k]) // 2
    v = np.empty(6)  # the terrain edge's two vertices
    added = 0
    for s in range(3 * n):  # the hull's edges: round the profile on each face, and across the width
        if ws.n_near[2] >= ws.xbuf.shape[0] or added >= CROSSINGS_PER_FLIPPER:
            break
        i = s % n
        if s < 2 * n:
            face = n if s >= n else 0
            ia, ib = first + face + i, first + face + (i + 1) % n
        else:
            ia, ib = first + i, first + n + i
        a0, a1, a2 = sample_in_base(pts, roots, piv, cq, sq, ia)
        b0, b1, b2 = sample_in_base(pts, roots, piv, cq, sq, ib)
        ax, ay, az = T[0] + R[0, 0] * a0 + R[0, 1] * a1 + R[0, 2] * a2, T[1] + R[1, 0] * a0 + R[1, 1] * a1 + \
            R[1, 2] * a2, T[2] + R[2, 0] * a0 + R[2, 1] * a1 + R[2, 2] * a2
        bx, by, bz = T[0] + R[0, 0] * b0 + R[0, 1] * b1 + R[0, 2] * b2, T[1] + R[1, 0] * b0 + R[1, 1] * b1 + \
            R[1, 2] * b2, T[2] + R[2, 0] * b0 + R[2, 1] * b1 + R[2, 2] * b2
        ga, gb = az - grid_height(grid, ax, ay), bz - grid_height(grid, bx, by)
        if ga != ga or gb != gb:
            continue  # off the known terrain
        if min(ga, gb) > slope * 0.5 * math.hypot(bx - ax, by - ay):
            continue  # the surface rises at most slope x half the length above the ends' chord
        g, u = segment_gap(grid, ax, ay, az, bx, by, bz)
        if not (g < -PENETRATION_TOL) or u <= 0.0 or u >= 1.0:
            continue
        # the terrain edge under the crossing (a grid line or a cell's diagonal) and its point
        # deepest inside the hull: the contact of the hull's edge with that edge
        x, y = ax + u * (bx - ax), ay + u * (by - ay)
        if not _terrain_edge_at(grid, x, y, v):
            continue
        depth, _ = _deepest_on_segment(robot, ws, q, v)
        if not (depth < -PENETRATION_TOL) or _known(ws, v, q):
            continue
        kept = ws.n_near[2]
        for r in range(6):
            ws.xbuf[kept, r] = v[r]
        ws.xbuf[kept, 6] = q
        ws.n_near[2] = kept + 1
        added += 1
    return added


@numba.njit(cache=True, nogil=True)
def _terrain_edge_at(grid, x, y, v):
    """The triangulation's edge through the point (x, y) (world, m) that a segment's minimum gap
    found (`segment_gap`: a crossing of a grid line or a cell's diagonal): its two DEM vertices
    into ``v`` (6,) = (x1, y1, z1, x2, y2, z2). Returns False when (x, y) is on no edge or a vertex
    is unknown."""
    fx, fy = (x - grid.origin_x) * grid.inv_res, (y - grid.origin_y) * grid.inv_res
    i, j = int(math.floor(fy)), int(math.floor(fx))
    if abs(fx - round(fx)) < ON_EDGE:  # a line of constant x: (i, j) to (i + 1, j)
        j = int(round(fx))
        i1, j1, i2, j2 = i, j, i + 1, j
    elif abs(fy - round(fy)) < ON_EDGE:  # a line of constant y
        i = int(round(fy))
        i1, j1, i2, j2 = i, j, i, j + 1
    elif abs((fx - fy) - round(fx - fy)) < ON_EDGE:  # the diagonal (i, j) to (i + 1, j + 1)
        i1, j1, i2, j2 = i, j, i + 1, j + 1
    else:
        return False
    r0, c0 = grid.row0, grid.col0
    rows, cols = grid.heights.shape
    if min(i1, i2) < r0 or max(i1, i2) >= r0 + rows or min(j1, j2) < c0 or max(j1, j2) >= c0 + cols:
        return False
    h1, h2 = grid.heights[i1 - r0, j1 - c0], grid.heights[i2 - r0, j2 - c0]
    if h1 != h1 or h2 != h2:
        return False
    res = grid.resolution
    v[0], v[1], v[2] = grid.origin_x + j1 * res, grid.origin_y + i1 * res, h1
    v[3], v[4], v[5] = grid.origin_x + j2 * res, grid.origin_y + i2 * res, h2
    return True


@numba.njit(cache=True, nogil=True)
def _primitive_coordinates(robot, ws, q, x, y, z):
    """A world point in primitive q's root frame (u0, u1, u2), m (as `_gaps.vertex_gaps` sees it)."""
    R, T = ws.R, ws.T
    dx, dy, dz = x - T[0], y - T[1], z - T[2]
    w0 = R[0, 0] * dx + R[1, 0] * dy + R[2, 0] * dz
    w1 = R[0, 1] * dx + R[1, 1] * dy + R[2, 1] * dz
    w2 = R[0, 2] * dx + R[1, 2] * dy + R[2, 2] * dz
    root = robot.prim_root[q]
    if root < 0:
        return w0, w1, w2
    piv = robot.bogie_pivot[root]
    c, s = ws.cq[root], ws.sq[root]
    a0, a2 = w0 - piv[0], w2 - piv[2]
    return c * a0 - s * a2, w1 - piv[1], s * a0 + c * a2


@numba.njit(cache=True, nogil=True)
def _deepest_on_segment(robot, ws, q, v):
    """(gap m, t): the least gap outside flipper primitive q's hull (`primitive_gap`, negative
    inside) of the points v1 + t (v2 - v1) of the segment ``v`` (6,) within the hull's width. The
    gap is the largest of the profile's half-plane distances, convex along a segment, so a
    ternary search finds its minimum."""
    e_lo, e_hi = robot.prim_eidx[q], robot.prim_eidx[q + 1]
    edges, centre, half = robot.prim_edges, robot.prim_center[q], robot.prim_half[q]
    p0, p1, p2 = _primitive_coordinates(robot, ws, q, v[0], v[1], v[2])
    r0, r1, r2 = _primitive_coordinates(robot, ws, q, v[3], v[4], v[5])
    d0, d1, d2 = r0 - p0, r1 - p1, r2 - p2
    t_lo, t_hi = 0.0, 1.0  # within the width: |p1 + t d1 - centre_y| <= half width
    inner = half[1]
    if d1 != 0.0:
        ta, tb = (centre[1] - inner - p1) / d1, (centre[1] + inner - p1) / d1
        t_lo, t_hi = max(t_lo, min(ta, tb)), min(t_hi, max(ta, tb))
    elif abs(p1 - centre[1]) > inner:
        return math.inf, 0.0
    if t_lo > t_hi:
        return math.inf, 0.0
    for _ in range(60):  # the bracket shrinks by 2/3 each time: 60 steps reach 1e-10 of it
        m1, m2 = t_lo + (t_hi - t_lo) / 3.0, t_hi - (t_hi - t_lo) / 3.0
        g1 = primitive_gap(2, centre, half, edges, e_lo, e_hi, p0 + m1 * d0, p2 + m1 * d2)[0]
        g2 = primitive_gap(2, centre, half, edges, e_lo, e_hi, p0 + m2 * d0, p2 + m2 * d2)[0]
        if g1 <= g2:
            t_hi = m2
        else:
            t_lo = m1
    t = 0.5 * (t_lo + t_hi)
    return primitive_gap(2, centre, half, edges, e_lo, e_hi, p0 + t * d0, p2 + t * d2)[0], t


@numba.njit(cache=True, nogil=True)
def _known(ws, v, q):
    """Whether the terrain edge ``v`` of primitive q is already among the crossings."""
    for t in range(ws.n_near[2]):
        if ws.xbuf[t, 6] == q and ws.xbuf[t, 0] == v[0] and ws.xbuf[t, 1] == v[1] and ws.xbuf[t, 3] == v[3] \
                and ws.xbuf[t, 4] == v[4]:
            return True
    return False


@numba.njit(cache=True, nogil=True)
def append_crossings(robot, ws, nv):
    """The crossings found so far (``ws.xbuf``) as vertices after the ``nv`` gathered ones of
    ``ws.vbuf`` (`refresh_crossings` at the pose in ``ws``); returns the new vertex count."""
    refresh_crossings(robot, ws, nv)
    return nv + ws.n_near[2]


@numba.njit(cache=True, nogil=True)
def refresh_crossings(robot, ws, first):
    """Each crossing's vertex, ``ws.vbuf[first + t]``: its terrain edge's point deepest inside the
    hull at the pose in ``ws`` (R, T, cq, sq). The deepest point slides along the edge as the
    hull moves; a fixed point would let the hull's lateral face slip past it by a roll of
    microradians while the edge stays inside. An edge that no longer meets the hull's width gives
    its first vertex (outside the width: the vertex test leaves it out)."""
    v = np.empty(6)
    for t in range(ws.n_near[2]):
        for r in range(6):
            v[r] = ws.xbuf[t, r]
        q = int(ws.xbuf[t, 6])
        depth, u = _deepest_on_segment(robot, ws, q, v)
        if depth == math.inf:
            u = 0.0
        row = ws.vbuf[first + t]
        row[0], row[1], row[2] = v[0] + u * (v[3] - v[0]), v[1] + u * (v[4] - v[1]), v[2] + u * (v[5] - v[2])
        row[3] = q
