"""The support solve: the rest pose of the chassis and bogies, without dynamics (numba kernels).

For a prescribed (x, y, yaw) the unknowns are theta = (z, roll, pitch, s_1..s_ns): the base's
height and tilt and the bogie variables (q_bogie = coupling @ s). The rest pose is the lowest
potential energy without penetration:

    minimise  U(theta) = g sum_b m_b z_b(theta) + sum_b k_b q_b^2 / 2
    subject to gap_i(theta) >= 0 for every contact sample and terrain vertex, s_lo <= s <= s_hi

where a sample's gap is its height above the DEM's surface and a vertex's gap its distance outside
the chassis's bottom face, a track's stadium or a flipper's hull at its start angle (so a sharp
terrain corner cannot slip between samples). The solution rests on a few active constraints (the
support). It is found by a sequential QP: linearise the gaps near the robot, take the step of
`tracktrav.quasistatic._qp` with a proximal term mu |dtheta|^2 (a trust region; warm-started with
the rows active in the last step), lower the robot until it touches again,
accept the step when U went down (then mu shrinks and the steps become Newton steps onto the
active set), else grow mu. Every iterate touches the terrain and none penetrates it, so U is
compared between feasible poses only.

Constant arguments between these kernels are written np.int64(...) / np.bool_(...): numba compiles
a callee once more for each literal value it is called with, and these kernels are large.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..result import TIP_ANGLE
from ..terrain.features import add_plane_moments
from ..terrain.surface import grid_height_gradient
from ..transforms import _rpy_from_plane, rotation_rpy_kernel
from ._qp import solve_qp

GRAVITY = 9.81
#: samples and vertices farther than this from the terrain (m) are left out of the linearisation
#: until the pose has provably moved enough to bring them within reach.
CULL_DISTANCE = 0.03
#: of those, the ones nearer than this (m) are linearised as rows of the step's QP.
ROW_DISTANCE = 0.03
#: terrain vertices within this margin (m) of a primitive's footprint are tested against it.
VERTEX_MARGIN = 0.04
#: the solve stops when an accepted step moves no sample more than this, metres, or no more than
#: NEWTON_TOL on the same support as the step before (a Newton step onto that support: the next
#: one would be about NEWTON_TOL^2 / lever, under 1e-8 m).
STEP_TOL = 1e-6
NEWTON_TOL = 1e-4
#: the trust region: mu starts at (weight / MU_START_STEP), stays within weight / [MU_MAX_STEP, MU_MIN_STEP].
MU_START_STEP, MU_MAX_STEP, MU_MIN_STEP = 0.1, 10.0, 1e-9

#: status codes of `support_solve`
REST, LEFT_TERRAIN, TIPPED, NOT_CONVERGED = 0, 1, 2, 3


@numba.njit(cache=True, nogil=True)
def bogie_trig(theta, coupling, cq, sq):
    """cos and sin of each bogie angle q = coupling @ theta[3:]."""
    for b in range(coupling.shape[0]):
        q = 0.0
        for k in range(coupling.shape[1]):
            q += coupling[b, k] * theta[3 + k]
        cq[b] = math.cos(q)
        sq[b] = math.sin(q)


@numba.njit(cache=True, nogil=True)
def to_base(v, root, pivot, cq, sq, out):
    """Root-frame point v -> base frame: the chassis keeps it, bogie b maps it to pivot_b + Ry(q_b) v."""
    if root < 0:
        out[0], out[1], out[2] = v[0], v[1], v[2]
    else:
        c, s = cq[root], sq[root]
        out[0] = pivot[root, 0] + c * v[0] + s * v[2]
        out[1] = pivot[root, 1] + v[1]
        out[2] = pivot[root, 2] - s * v[0] + c * v[2]


@numba.njit(cache=True, nogil=True)
def set_frame(theta, x, y, yaw, coupling, frame):
    """Fill ``frame`` = (R, dRr, dRp, T, cq, sq) for theta = (z, roll, pitch, s...).

    R, dRr, dRp : (3, 3) base2world rotation and its derivatives by roll and pitch; T : (3,) the
    base origin in the world; cq, sq : (max(nb, 1),) cos and sin of the bogie angles.
    """
    R, dRr, dRp, T, cq, sq = frame
    rotation_rpy_kernel(theta[1], theta[2], yaw, R, dRr, dRp)
    T[0], T[1], T[2] = x, y, theta[0]
    bogie_trig(theta, coupling, cq, sq)


@numba.njit(cache=True, nogil=True)
def _sample_in_base(pts, roots, piv, cq, sq, i):
    """Sample i in the base frame: its root-frame point, turned by its bogie's angle about the pivot."""
    v0, v1, v2 = pts[i, 0], pts[i, 1], pts[i, 2]
    root = roots[i]
    if root < 0:
        return v0, v1, v2
    c, s = cq[root], sq[root]
    return piv[root, 0] + c * v0 + s * v2, piv[root, 1] + v1, piv[root, 2] - s * v0 + c * v2


@numba.njit(cache=True, nogil=True)
def _bogie_columns(A, m, root, d, coupling):
    """Row m's bogie columns: d (the gap's derivative by its body's bogie angle) through the coupling."""
    for k in range(coupling.shape[1]):
        A[m, 3 + k] = d * coupling[root, k] if root >= 0 else 0.0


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
        p0, p1, p2 = _sample_in_base(pts, roots, piv, cq, sq, i)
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
def sample_rows(robot, frame, idx, count, gaps, slopes, tau, A, b, row_id):
    """Linearised gaps of the listed samples whose gap is below ``tau`` (m): rows of A x >= b.

    Each such sample writes the gradient by theta of its gap as a row of ``A``, -gap into ``b`` and
    its index into ``row_id`` (rows 0.., in list order), from the gaps and surface gradients that
    `sample_gaps` left (a gap's gradient by theta does not depend on z, so a pose lowered by a
    shift keeps its rows). ``idx``, ``count`` as in `sample_gaps`. Returns the rows written.
    """
    R, dRr, dRp, _, cq, sq = frame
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
        p0, p1, p2 = _sample_in_base(pts, roots, piv, cq, sq, i)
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
        _bogie_columns(A, m, root, d, coupling)
        b[m] = -gap
        m += 1
    return m


@numba.njit(cache=True, nogil=True)
def vertex_gaps(robot, frame, vbuf, idx, count, A, b, vgaps, tau, row_id, id_base):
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
    vgaps : ndarray (K,), receives each evaluated vertex's gap.
    row_id, id_base : each row written gets the id id_base + its vertex's index.

    Returns
    -------
    (rows written, the z shift that makes the lowest applicable vertex touch: min gap / (d gap / dz)).
    """
    R, dRr, dRp, T, cq, sq = frame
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
        if abs(u1 - centers[q, 1]) > halves[q, 1]:
            continue
        if kinds[q] == 0:
            if abs(u0 - centers[q, 0]) > halves[q, 0] or u2 > centers[q, 2] + halves[q, 2]:
                continue
            gap = (centers[q, 2] - halves[q, 2]) - u2
            gu0, gu2 = 0.0, -1.0
        elif kinds[q] == 2:  # outside a convex profile: the largest of its half-plane distances
            gap, gu0, gu2 = -math.inf, 0.0, 0.0
            for e in range(edges_idx[q], edges_idx[q + 1]):
                g_e = edges[e, 0] * u0 + edges[e, 1] * u2 - edges[e, 2]
                if g_e > gap:
                    gap, gu0, gu2 = g_e, edges[e, 0], edges[e, 1]
        else:
            ex = u0 - centers[q, 0]
            ex = ex - halves[q, 0] if ex > halves[q, 0] else (ex + halves[q, 0] if ex < -halves[q, 0] else 0.0)
            ez = u2 - centers[q, 2]
            rho = math.sqrt(ex * ex + ez * ez)
            if rho < 1e-9:
                continue
            gap = rho - halves[q, 2]
            gu0, gu2 = ex / rho, ez / rho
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
        _bogie_columns(A, m, root, dg, coupling)
        b[m] = -gap
        row_id[m] = id_base + kv
        if A[m, 0] > 1e-6:
            shift = min(shift, gap / A[m, 0])
        if gap < tau:
            m += 1
    return m, shift


@numba.njit(cache=True, nogil=True)
def potential(robot, theta, R, dRr, dRp, cq, sq, grad, pb):
    """U(theta) of the module docstring, J; its gradient goes to ``grad``."""
    n = theta.shape[0]
    ns = n - 3
    for a in range(n):
        grad[a] = 0.0
    U = 0.0
    for j in range(robot.mass.shape[0]):
        root = robot.mass_root[j]
        v = robot.mass_pos[j]
        to_base(v, root, robot.bogie_pivot, cq, sq, pb)
        mg = robot.mass[j] * GRAVITY
        U += mg * (theta[0] + R[2, 0] * pb[0] + R[2, 1] * pb[1] + R[2, 2] * pb[2])
        grad[0] += mg
        grad[1] += mg * (dRr[2, 0] * pb[0] + dRr[2, 1] * pb[1] + dRr[2, 2] * pb[2])
        grad[2] += mg * (dRp[2, 0] * pb[0] + dRp[2, 1] * pb[1] + dRp[2, 2] * pb[2])
        if root >= 0:
            c, s = cq[root], sq[root]
            d = R[2, 0] * (-s * v[0] + c * v[2]) + R[2, 2] * (-c * v[0] - s * v[2])
            for k in range(ns):
                grad[3 + k] += mg * d * robot.coupling[root, k]
    for b in range(robot.coupling.shape[0]):
        kb = robot.bogie_stiffness[b]
        if kb > 0.0:
            q = math.atan2(sq[b], cq[b])
            U += 0.5 * kb * q * q
            for k in range(ns):
                grad[3 + k] += kb * q * robot.coupling[b, k]
    return U


@numba.njit(cache=True, nogil=True)
def initial_orientation(robot, grid, x, y, yaw, reach):
    """(roll, pitch) of the least-squares plane of the known cells within ``reach`` of (x, y)."""
    heights = grid.heights
    rows, cols = heights.shape
    r0, c0 = grid.row0, grid.col0  # i, j count in the grid's frame (`TerrainGrid`)
    fx = (x - grid.origin_x) * grid.inv_res
    fy = (y - grid.origin_y) * grid.inv_res
    rc = reach * grid.inv_res
    s = np.zeros(9)  # n, sx, sy, sxx, sxy, syy, sh, sxh, syh (cell units, relative to the state)
    for i in range(max(r0, int(math.ceil(fy - rc))), min(r0 + rows - 1, int(math.floor(fy + rc))) + 1):
        dy = i - fy
        for j in range(max(c0, int(math.ceil(fx - rc))), min(c0 + cols - 1, int(math.floor(fx + rc))) + 1):
            dx = j - fx
            h = heights[i - r0, j - c0]
            if dx * dx + dy * dy > rc * rc or h != h:
                continue
            add_plane_moments(s, dx, dy, h)
    # normal equations of h = c + a dx + b dy, solved by Cramer's rule (3 x 3)
    m00, m01, m02, m11, m12, m22 = s[0], s[1], s[2], s[3], s[4], s[5]
    det = m00 * (m11 * m22 - m12 * m12) - m01 * (m01 * m22 - m12 * m02) + m02 * (m01 * m12 - m11 * m02)
    if s[0] < 3.0 or abs(det) < 1e-12:
        return 0.0, 0.0
    r0, r1, r2 = s[6], s[7], s[8]
    a = (m00 * (r1 * m22 - m12 * r2) - r0 * (m01 * m22 - m12 * m02) + m02 * (m01 * r2 - r1 * m02)) / det
    b = (m00 * (m11 * r2 - r1 * m12) - m01 * (m01 * r2 - r1 * m02) + r0 * (m01 * m12 - m11 * m02)) / det
    return _rpy_from_plane(a * grid.inv_res, b * grid.inv_res, yaw)


@numba.njit(cache=True, nogil=True)
def start_pose(robot, grid, x, y, yaw, roll0, theta):
    """The usual start of `support_solve` into theta: level with the best-fit plane under the
    robot (plus ``roll0`` rad of roll), bogies at zero."""
    for a in range(theta.shape[0]):
        theta[a] = 0.0
    theta[1], theta[2] = initial_orientation(robot, grid, x, y, yaw, robot.base_radius)
    theta[1] += roll0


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


@numba.njit(cache=True, nogil=True)
def _evaluate(robot, grid, ws, frame, nv, near_samples, near_vertices):
    """Gaps at the pose ``frame`` of the samples and vertices, into ws.gaps / ws.vgaps (and the
    surface gradients under the samples into ws.slopes): of all of them, or of those on the near
    lists (``near_samples``, ``near_vertices``).

    Returns the z shift that makes the lowest of them touch, or NaN when a sample is off the
    known terrain.
    """
    count = ws.n_near[0] if near_samples else np.int64(-1)
    low = sample_gaps(robot, grid, frame, ws.near, count, ws.gaps, ws.slopes)
    count = ws.n_near[1] if near_vertices else np.int64(-1)
    _, vshift = vertex_gaps(robot, frame, ws.vbuf[:nv], ws.vnear, count, ws.A, ws.b, ws.vgaps, 0.0, ws.row_id,
                            np.int64(0))
    return min(low, vshift)


@numba.njit(cache=True, nogil=True)
def _lower_near(ws, shift):
    """The near samples' gaps after the pose is lowered by ``shift`` (m)."""
    gaps, near = ws.gaps, ws.near
    for t in range(ws.n_near[0]):
        gaps[near[t]] -= shift


@numba.njit(cache=True, nogil=True)
def _collect_near(n_pts, ws, nv, shift):
    """Near lists: samples and vertices within `CULL_DISTANCE` of the terrain once lowered by shift."""
    ws.n_near[0] = _within(ws.gaps[:n_pts], CULL_DISTANCE + shift, ws.near)
    ws.n_near[1] = _within(ws.vgaps[:nv], CULL_DISTANCE + shift, ws.vnear)


@numba.njit(cache=True, nogil=True)
def _within(gaps, limit, out):
    """Indices of the gaps below ``limit`` into ``out``; returns their count."""
    n = 0
    for i in range(gaps.shape[0]):
        if gaps[i] < limit:
            out[n] = i
            n += 1
    return n


@numba.njit(cache=True, nogil=True)
def _motion_bound(rho, rho_b, a, b, slope):
    """Bound (m) on how far any sample's gap moves between poses a and b (rho, rho_b: `RobotArrays`)."""
    bound = abs(a[0] - b[0]) + rho * (1.0 + slope) * (abs(a[1] - b[1]) + abs(a[2] - b[2]))
    for k in range(a.shape[0] - 3):
        bound += 2.0 * rho_b * (1.0 + slope) * abs(a[3 + k] - b[3 + k])
    return bound


@numba.njit(cache=True, nogil=True)
def _step_size(scale, rho_b, a, b):
    """Scaled length (m) of the step from pose a to pose b: angles times their lever arms."""
    s = (a[0] - b[0]) ** 2 + scale ** 2 * ((a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2)
    for k in range(a.shape[0] - 3):
        s += rho_b ** 2 * (a[3 + k] - b[3 + k]) ** 2
    return math.sqrt(s)


@numba.njit(cache=True, nogil=True)
def support_solve(robot, grid, x, y, yaw, slope, max_iter, ws, theta):
    """Rest pose theta = (z, roll, pitch, s...) of the module docstring, solved in place.

    Parameters
    ----------
    robot : RobotArrays; grid : TerrainGrid
    x, y, yaw : the prescribed state, metres and radians.
    slope : bound of the terrain's slope under the robot (`footprint_code`).
    max_iter : cap on QP steps.
    ws : Workspace (`tracktrav.quasistatic._kernel.new_workspace`).
    theta : ndarray (3 + ns,): in, the start (its z is ignored: the start is lowered until it
        touches; `start_pose` gives the usual one); out, the rest pose.

    Returns
    -------
    (status, iterations, n_vertices): status REST, LEFT_TERRAIN (a sample left the known terrain),
    TIPPED (roll or pitch past `TIP_ANGLE`) or NOT_CONVERGED (``max_iter`` reached); the vertices
    gathered stay in ``ws.vbuf[:n_vertices]`` for the contacts.
    """
    n = theta.shape[0]
    ns = n - 3
    n_pts = robot.pts.shape[0]
    coupling = robot.coupling
    frame = (ws.R, ws.dRr, ws.dRp, ws.T, ws.cq, ws.sq)
    ws.n_support[0] = 0
    weight = 0.0
    for j in range(robot.mass.shape[0]):
        weight += robot.mass[j] * GRAVITY
    theta[0] = 0.0
    set_frame(theta, x, y, yaw, coupling, frame)
    shift = _evaluate(robot, grid, ws, frame, np.int64(0), np.bool_(False), np.bool_(False))
    if shift != shift:
        return LEFT_TERRAIN, 0, 0
    theta[0] -= shift
    ws.T[2] = theta[0]
    for i in range(n_pts):
        ws.gaps[i] -= shift
    nv = gather_vertices(robot, grid, ws.R, ws.T, robot.pose_radius, ws.vbuf)
    _, vshift = vertex_gaps(robot, frame, ws.vbuf[:nv], ws.vnear, np.int64(-1), ws.A, ws.b, ws.vgaps, 0.0, ws.row_id,
                            np.int64(0))
    shift = min(0.0, vshift)  # a vertex under the chassis or a track may still be inside it
    theta[0] -= shift
    _collect_near(n_pts, ws, nv, shift)
    _lower_near(ws, shift)
    ref = ws.theta_ref
    for a in range(n):
        ref[a] = theta[a]
    set_frame(theta, x, y, yaw, coupling, frame)
    U = potential(robot, theta, ws.R, ws.dRr, ws.dRp, ws.cq, ws.sq, ws.grad, ws.pb)
    mu = weight / MU_START_STEP
    n_prev = np.int64(0)
    hq, trial, dx = ws.hq, ws.trial, ws.dx
    A, b = ws.A, ws.b
    fresh = True  # the near samples' gaps and slopes in ws are those of theta
    for it in range(max_iter):
        set_frame(theta, x, y, yaw, coupling, frame)
        # linearised gaps of the near samples and vertices, and the bogie limits
        row_id = ws.row_id
        if not fresh:
            sample_gaps(robot, grid, frame, ws.near, ws.n_near[0], ws.gaps, ws.slopes)
        n_s = sample_rows(robot, frame, ws.near, ws.n_near[0], ws.gaps, ws.slopes, ROW_DISTANCE, A, b, row_id)
        n_v, _ = vertex_gaps(robot, frame, ws.vbuf, ws.vnear, ws.n_near[1], A[n_s:], b[n_s:], ws.vgaps, ROW_DISTANCE,
                             row_id[n_s:], n_pts)
        m = n_s + n_v
        for k in range(ns):
            for sign in (1.0, -1.0):
                for a in range(n):
                    A[m, a] = 0.0
                A[m, 3 + k] = sign
                b[m] = robot.s_lo[k] - theta[3 + k] if sign > 0 else theta[3 + k] - robot.s_hi[k]
                row_id[m] = n_pts + nv + 2 * k + (0 if sign > 0 else 1)
                m += 1
        # warm start: the rows of the constraints active in the last QP
        n_warm = np.int64(0)
        for t in range(m):
            rid = row_id[t]
            for u in range(n_prev):
                if ws.prev_ids[u] == rid:
                    ws.warm[n_warm] = t
                    n_warm += 1
                    break
        hq[0] = mu
        hq[1] = hq[2] = mu * robot.scale ** 2
        for k in range(ns):
            hq[3 + k] = mu * robot.rho_b ** 2
        status, k_act, _ = solve_qp(hq, ws.grad, A, b, m, dx, ws.active, ws.lam, ws.warm, n_warm)
        same_support = k_act == n_prev and n_warm == k_act
        for u in range(k_act):
            same_support = same_support and row_id[ws.active[u]] == ws.prev_ids[u]
        n_prev = k_act
        for u in range(k_act):
            ws.prev_ids[u] = row_id[ws.active[u]]
        ws.n_support[0] = k_act  # the support of the last step, for the equilibrium stage
        if status != 0:
            mu *= 4.0
            if mu > weight / MU_MIN_STEP:
                return NOT_CONVERGED, it + 1, nv
            continue
        for a in range(n):
            trial[a] = theta[a] + dx[a]
        if _step_size(robot.scale, robot.rho_b, trial, theta) < STEP_TOL:
            return REST, it + 1, nv  # the model step vanishes: a rest (KKT point of the linearisation)
        for k in range(ns):
            trial[3 + k] = min(robot.s_hi[k], max(robot.s_lo[k], trial[3 + k]))
        set_frame(trial, x, y, yaw, coupling, frame)
        full = _motion_bound(robot.rho, robot.rho_b, trial, ref, slope) >= CULL_DISTANCE
        shift = _evaluate(robot, grid, ws, frame, nv, not full, not full)
        if shift == shift and not full:  # lowering the trial to touch must not take it out of reach
            trial[0] -= shift
            full = _motion_bound(robot.rho, robot.rho_b, trial, ref, slope) >= CULL_DISTANCE
            trial[0] += shift
            if full:
                shift = _evaluate(robot, grid, ws, frame, nv, np.bool_(False), np.bool_(False))
        if shift != shift:
            return LEFT_TERRAIN, it + 1, nv
        trial[0] -= shift
        ws.T[2] = trial[0]
        U_t = potential(robot, trial, ws.R, ws.dRr, ws.dRp, ws.cq, ws.sq, ws.grad_t, ws.pb)
        step = _step_size(robot.scale, robot.rho_b, trial, theta)
        fresh = U_t < U
        if fresh:
            if full:  # the trial's gaps are all fresh: the near lists move to it
                _collect_near(n_pts, ws, nv, shift)
                for a in range(n):
                    ref[a] = trial[a]
            _lower_near(ws, shift)
            for a in range(n):
                theta[a] = trial[a]
                ws.grad[a] = ws.grad_t[a]
            U = U_t
            mu = max(mu * 0.25, weight / MU_MAX_STEP)
            if abs(theta[1]) > TIP_ANGLE or abs(theta[2]) > TIP_ANGLE:
                return TIPPED, it + 1, nv
            if step < STEP_TOL or (same_support and step < NEWTON_TOL):
                return REST, it + 1, nv
        else:
            if step < STEP_TOL:
                return REST, it + 1, nv  # no step of any size lowers U: a minimum
            mu *= 4.0
            if mu > weight / MU_MIN_STEP:
                return REST, it + 1, nv
    return NOT_CONVERGED, max_iter, nv


@numba.njit(cache=True, nogil=True)
def lift_out(robot, grid, x, y, yaw, slope, nv, ws, theta, margin):
    """Raise theta[0] by the deepest residual penetration of any sample or vertex; returns it (m).

    The solve leaves its active constraints at gap ~0 within round-off and the linearisation of
    the last step; after this no sample and no vertex is below the surface. Leaves ws.vgaps at the
    final pose for every vertex, and ws.gaps for the samples on the near list, which then holds
    every sample within ``margin`` (m, below `CULL_DISTANCE`) of the surface. NaN when a sample is
    off the known terrain.
    """
    frame = (ws.R, ws.dRr, ws.dRp, ws.T, ws.cq, ws.sq)
    set_frame(theta, x, y, yaw, robot.coupling, frame)
    # a sample off the near list was CULL_DISTANCE away at ws.theta_ref: while the pose has
    # provably moved less than that minus the margin, it stays farther than the margin. (A vertex
    # has no such bound: its test starts to apply where it enters a primitive's footprint.)
    near = _motion_bound(robot.rho, robot.rho_b, theta, ws.theta_ref, slope) < CULL_DISTANCE - margin
    lift = 0.0
    for _ in range(2):  # a second pass when the lift itself takes the pose out of the near list's reach
        shift = _evaluate(robot, grid, ws, frame, nv, near, np.bool_(False))
        if shift != shift:
            return math.nan
        if shift >= 0.0:
            break
        theta[0] -= shift
        ws.T[2] = theta[0]
        lift -= shift
        if near:
            near = _motion_bound(robot.rho, robot.rho_b, theta, ws.theta_ref, slope) < CULL_DISTANCE - margin
    else:
        _evaluate(robot, grid, ws, frame, nv, near, np.bool_(False))  # raising makes no new contact
    if not near:
        _collect_near(robot.pts.shape[0], ws, nv, 0.0)
    return lift
