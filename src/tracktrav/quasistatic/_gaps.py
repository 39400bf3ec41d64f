"""Gaps of the quasi-static model (numba kernels): how far each contact sample is above the DEM's
surface and each terrain vertex outside the primitive it may meet, with their gradients by theta
(rows of the support solve's QP), and the terrain vertices gathered for that test.

A primitive (`tracktrav.robot.compiled`) is kind 0, the chassis box seen from below; kind 1, a
track's stadium of radius r around its axle segment; kind 2, a flipper's hull at its start angle,
a convex side profile of half-plane edges. `primitive_gap` is the one home of a point's gap to a
primitive; `vertex_gaps` (the solve) and `_equilibrium`'s contacts both read it.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..terrain.surface import grid_height_gradient
from ._kinematics import sample_in_base

#: terrain vertices within this margin (m) of a primitive's footprint are tested against it.
VERTEX_MARGIN = 0.04
#: a vertex this near (m) beyond a primitive's lateral face still meets it: a flipper hull's edge
#: crossing on its face (`_crossings`) sits on the face, and the next pose must not drop it for
#: rounding (1e-9 m moves were seen).
WIDTH_TOL = 1e-6


@numba.njit(cache=True, nogil=True, inline="always")
def bogie_columns(A, m, root, d, coupling):
    """Row m's bogie columns: d (the gap's derivative by its body's bogie angle) through the coupling."""
    for k in range(coupling.shape[1]):
        A[m, 3 + k] = d * coupling[root, k] if root >= 0 else 0.0



@numba.njit(cache=True, nogil=True, inline="always")
def primitive_gap(kind, center, half, edges, e_lo, e_hi, u0, u2):
    """Gap (m) of a point outside a primitive, and the gap's gradient, in the primitive's root frame.

    Parameters
    ----------
    kind : int, the primitive's kind (module docstring). center, half : ndarray (3,), metres, its
        centre and half sizes (a track: half length, half width, radius). edges : ndarray (E, 3),
        the flippers' profile edges (n_x, n_z, offset); rows e_lo..e_hi - 1 are this primitive's.
    u0, u2 : float, metres: the point in the root frame (x forward, z up); the width's axis is left
        out (the caller tests that the point lies within the primitive's width).

    The caller passes rows and arrays it extracted once (``robot.prim_center[q]``, ...): reading the
    compiled robot's fields here, once per vertex, cost the support solve a third of its speed.

    Returns
    -------
    (gap, d gap / d u0, d gap / d u2): kind 0, the depth under the bottom face (the caller tests
    that the point is under the face); kind 2, the largest distance outside the profile's edges;
    kind 1, the distance outside the stadium, NaN on its axle (where the gradient has no direction).
    """
    if kind == 0:
        gap = (center[2] - half[2]) - u2
        gu0, gu2 = 0.0, -1.0
    elif kind == 2:  # outside a convex profile: the largest of its half-plane distances
        gap, gu0, gu2 = -math.inf, 0.0, 0.0
        for e in range(e_lo, e_hi):
            g_e = edges[e, 0] * u0 + edges[e, 1] * u2 - edges[e, 2]
            if g_e > gap:
                gap, gu0, gu2 = g_e, edges[e, 0], edges[e, 1]
    else:
        ex = u0 - center[0]
        ex = ex - half[0] if ex > half[0] else (ex + half[0] if ex < -half[0] else 0.0)
        ez = u2 - center[2]
        rho = math.sqrt(ex * ex + ez * ez)
        if rho < 1e-9:
            gap, gu0, gu2 = math.nan, 0.0, 0.0
        else:
            gap, gu0, gu2 = rho - half[2], ex / rho, ez / rho
    return gap, gu0, gu2


@numba.njit(cache=True, nogil=True)
def sample_gaps(robot, grid, frame, idx, count, gaps, slopes):
    """Gaps (m) of contact samples above the surface at the pose ``frame``, one loop for many.

    Parameters
    ----------
    idx : ndarray (>= count,), int64, the samples to evaluate; ``count < 0`` evaluates all of them.
    gaps : ndarray (P,), receives each evaluated sample's gap.
    slopes : ndarray (P, 2), receives the surface's gradient (dh/dx, dh/dy) under each evaluated
        sample, so that `sample_rows` can linearise the gaps without reading the terrain again.

    Returns
    -------
    The smallest gap, or NaN when a sample is off the known terrain.
    """
    R, _, _, T, cq, sq = frame
    pts, roots, piv = robot.pts, robot.pts_root, robot.bogie_pivot
    n = pts.shape[0] if count < 0 else count
    lowest = math.inf
    for t in range(n):
        i = t if count < 0 else idx[t]
        p0, p1, p2 = sample_in_base(pts, roots, piv, cq, sq, i)
        wx = T[0] + R[0, 0] * p0 + R[0, 1] * p1 + R[0, 2] * p2
        wy = T[1] + R[1, 0] * p0 + R[1, 1] * p1 + R[1, 2] * p2
        wz = T[2] + R[2, 0] * p0 + R[2, 1] * p1 + R[2, 2] * p2
        h, hx, hy = grid_height_gradient(grid, wx, wy)
        if h != h:
            return math.nan
        gap = wz - h
        gaps[i] = gap
        slopes[i, 0], slopes[i, 1] = hx, hy
        lowest = min(lowest, gap)
    return lowest


@numba.njit(cache=True, nogil=True)
def sample_rows(robot, frame, idx, count, gaps, slopes, tau, rows):
    """Linearised gaps of the listed samples whose gap is below ``tau`` (m): rows of A x >= b.

    Each such sample writes the gradient by theta of its gap as a row of ``A``, -gap into ``b`` and
    its index into ``row_id`` (rows 0.., in list order), from the gaps and surface gradients that
    `sample_gaps` left (a gap's gradient by theta does not depend on z, so a pose lowered by a
    shift keeps its rows). ``idx``, ``count`` as in `sample_gaps`; ``rows`` is the tuple
    (A (M, 3 + ns), b (M,), row_id (M,) int64) written from its row 0. Returns the rows written.
    """
    R, dRr, dRp, _, cq, sq = frame
    A, b, row_id = rows
    pts, roots, piv, coupling = robot.pts, robot.pts_root, robot.bogie_pivot, robot.coupling
    n = pts.shape[0] if count < 0 else count
    m = np.int64(0)
    for t in range(n):
        i = t if count < 0 else idx[t]
        gap = gaps[i]
        if gap >= tau:
            continue
        hx, hy = slopes[i, 0], slopes[i, 1]
        root = roots[i]
        p0, p1, p2 = sample_in_base(pts, roots, piv, cq, sq, i)
        row_id[m] = i
        A[m, 0] = 1.0
        A[m, 1] = ((dRr[2, 0] - hx * dRr[0, 0] - hy * dRr[1, 0]) * p0
                   + (dRr[2, 1] - hx * dRr[0, 1] - hy * dRr[1, 1]) * p1
                   + (dRr[2, 2] - hx * dRr[0, 2] - hy * dRr[1, 2]) * p2)
        A[m, 2] = ((dRp[2, 0] - hx * dRp[0, 0] - hy * dRp[1, 0]) * p0
                   + (dRp[2, 1] - hx * dRp[0, 1] - hy * dRp[1, 1]) * p1
                   + (dRp[2, 2] - hx * dRp[0, 2] - hy * dRp[1, 2]) * p2)
        d = 0.0
        if root >= 0:
            c, s, v0, v2 = cq[root], sq[root], pts[i, 0], pts[i, 2]
            d0, d2 = -s * v0 + c * v2, -c * v0 - s * v2  # d(pivot + Ry(q) v)/dq
            d = (R[2, 0] - hx * R[0, 0] - hy * R[1, 0]) * d0 + (R[2, 2] - hx * R[0, 2] - hy * R[1, 2]) * d2
        bogie_columns(A, m, root, d, coupling)
        b[m] = -gap
        m += 1
    return m


@numba.njit(cache=True, nogil=True)
def vertex_gaps(robot, frame, vbuf, idx, count, rows, vgaps, tau, id_base):
    """Gaps (m) of terrain vertices outside the primitives they were gathered for, one loop for many.

    Primitive kind 0: the chassis box seen from below (the vertex's depth under its bottom face,
    when under the face and below the box's top); kind 1: a track, the stadium of radius r around
    its axle segment over its width; kind 2: a flipper's hull at its start angle (the largest
    distance outside its side profile's edges, over its width); +inf where the test does not
    apply. Each applicable vertex with a gap below ``tau`` (m) writes its gradient by theta as a
    row of ``A`` and -gap into ``b`` (rows 0..; the others use row m as scratch).

    Parameters
    ----------
    vbuf : ndarray (K, 4) of (x, y, z, primitive); idx, count : as in `sample_gaps`.
    rows : tuple (A (M, 3 + ns), b (M,), row_id (M,) int64), the rows written from row 0.
    vgaps : ndarray (K,), receives each evaluated vertex's gap.
    tau : float, metres. id_base : int, each row written gets the id id_base + its vertex's index.

    Returns
    -------
    (rows written, the z shift that makes the lowest applicable vertex touch: min gap / (d gap / dz)).
    """
    R, dRr, dRp, T, cq, sq = frame
    A, b, row_id = rows
    piv, coupling = robot.bogie_pivot, robot.coupling
    kinds, proots, centers, halves = robot.prim_kind, robot.prim_root, robot.prim_center, robot.prim_half
    edges, edges_idx = robot.prim_edges, robot.prim_eidx
    n = vbuf.shape[0] if count < 0 else count
    m = np.int64(0)
    shift = math.inf
    for t in range(n):
        kv = t if count < 0 else idx[t]
        q = int(vbuf[kv, 3])
        root = proots[q]
        dx, dy, dz = vbuf[kv, 0] - T[0], vbuf[kv, 1] - T[1], vbuf[kv, 2] - T[2]
        w0 = R[0, 0] * dx + R[1, 0] * dy + R[2, 0] * dz  # w = R^T (v - T), base frame
        w1 = R[0, 1] * dx + R[1, 1] * dy + R[2, 1] * dz
        w2 = R[0, 2] * dx + R[1, 2] * dy + R[2, 2] * dz
        c, s, a0, a2 = 1.0, 0.0, 0.0, 0.0
        if root < 0:
            u0, u1, u2 = w0, w1, w2
        else:
            c, s = cq[root], sq[root]
            a0, a2 = w0 - piv[root, 0], w2 - piv[root, 2]
            u0, u1, u2 = c * a0 - s * a2, w1 - piv[root, 1], s * a0 + c * a2
        vgaps[kv] = math.inf
        if abs(u1 - centers[q, 1]) > halves[q, 1] + WIDTH_TOL:
            continue
        if kinds[q] == 0 and (abs(u0 - centers[q, 0]) > halves[q, 0] or u2 > centers[q, 2] + halves[q, 2]):
            continue  # not under the chassis's bottom face
        gap, gu0, gu2 = primitive_gap(kinds[q], centers[q], halves[q], edges, edges_idx[q], edges_idx[q + 1], u0, u2)
        if gap != gap:  # on a track's axle
            continue
        vgaps[kv] = gap
        # d u / d theta: z -> -R^T e_z, roll -> dRr^T (v - T), pitch -> dRp^T (v - T), then Ry(q)^T
        for a in range(3):
            if a == 0:
                e0, e2 = -R[2, 0], -R[2, 2]
            elif a == 1:
                e0 = dRr[0, 0] * dx + dRr[1, 0] * dy + dRr[2, 0] * dz
                e2 = dRr[0, 2] * dx + dRr[1, 2] * dy + dRr[2, 2] * dz
            else:
                e0 = dRp[0, 0] * dx + dRp[1, 0] * dy + dRp[2, 0] * dz
                e2 = dRp[0, 2] * dx + dRp[1, 2] * dy + dRp[2, 2] * dz
            if root >= 0:
                e0, e2 = c * e0 - s * e2, s * e0 + c * e2
            A[m, a] = gu0 * e0 + gu2 * e2
        dg = gu0 * (-s * a0 - c * a2) + gu2 * (c * a0 - s * a2) if root >= 0 else 0.0  # d(Ry(q)^T a)/dq
        bogie_columns(A, m, root, dg, coupling)
        b[m] = -gap
        row_id[m] = id_base + kv
        if A[m, 0] > 1e-6:
            shift = min(shift, gap / A[m, 0])
        if gap < tau:
            m += 1
    return m, shift


@numba.njit(cache=True, nogil=True)
def gather_vertices(robot, grid, R, T, radius, vbuf):
    """Terrain vertices that may meet the chassis bottom, a track or a flipper at its start angle:
    rows (vx, vy, vz, primitive).

    A vertex within ``radius`` (m) of the base origin is kept for primitive q when, seen in the
    base frame of the pose (R, T) with the bogies at zero, it lies within q's footprint grown by
    `VERTEX_MARGIN` (room for the turns of the solve and of the bogies). Returns the count written
    to ``vbuf`` (capacity (K, 4); vertices past it are dropped, and the caller sizes it so none are).
    """
    heights = grid.heights
    rows, cols = heights.shape
    res = grid.resolution
    fx = (T[0] - grid.origin_x) * grid.inv_res
    fy = (T[1] - grid.origin_y) * grid.inv_res
    rc = radius * grid.inv_res
    n = 0
    cap = vbuf.shape[0]
    # each primitive's footprint in the base frame (bogies at zero), grown by the margin, and their union
    n_prim = robot.prim_kind.shape[0]
    box = np.empty((n_prim, 4))
    x_lo = y_lo = math.inf
    x_hi = y_hi = -math.inf
    for q in range(n_prim):
        root = robot.prim_root[q]
        c0, c1 = robot.prim_center[q, 0], robot.prim_center[q, 1]
        if root >= 0:
            c0 += robot.bogie_pivot[root, 0]
            c1 += robot.bogie_pivot[root, 1]
        hx = robot.prim_half[q, 0] + (robot.prim_half[q, 2] if robot.prim_kind[q] == 1 else 0.0) + VERTEX_MARGIN
        hy = robot.prim_half[q, 1] + VERTEX_MARGIN
        box[q, 0], box[q, 1], box[q, 2], box[q, 3] = c0, c1, hx, hy
        x_lo, x_hi = min(x_lo, c0 - hx), max(x_hi, c0 + hx)
        y_lo, y_hi = min(y_lo, c1 - hy), max(y_hi, c1 + hy)
    r00, r10, r20, r01, r11, r21 = R[0, 0], R[1, 0], R[2, 0], R[0, 1], R[1, 1], R[2, 1]
    # rows and columns in the grid's frame (`TerrainGrid`), the array shifted by (row0, col0)
    g_r0, g_c0 = grid.row0, grid.col0
    i_lo, i_hi = max(g_r0, int(math.ceil(fy - rc))), min(g_r0 + rows - 1, int(math.floor(fy + rc)))
    j_lo, j_hi = max(g_c0, int(math.ceil(fx - rc))), min(g_c0 + cols - 1, int(math.floor(fx + rc)))
    for i in range(i_lo, i_hi + 1):
        dy = grid.origin_y + i * res - T[1]
        for j in range(j_lo, j_hi + 1):
            h = heights[i - g_r0, j - g_c0]
            if h != h:
                continue
            dx = grid.origin_x + j * res - T[0]
            dz = h - T[2]
            w0 = r00 * dx + r10 * dy + r20 * dz
            w1 = r01 * dx + r11 * dy + r21 * dz
            if w0 < x_lo or w0 > x_hi or w1 < y_lo or w1 > y_hi:
                continue
            for q in range(n_prim):
                if abs(w0 - box[q, 0]) <= box[q, 2] and abs(w1 - box[q, 1]) <= box[q, 3] and n < cap:
                    vbuf[n, 0], vbuf[n, 1], vbuf[n, 2], vbuf[n, 3] = dx + T[0], dy + T[1], h, q
                    n += 1
    return n
