"""Compiled core of the quasi-static solver: one state (`solve_state`) and a parallel batch.

Model (see docs/quasistatic.md). For a prescribed (x, y, yaw) the unknowns are
theta = (z, roll, pitch, s_1..s_ns): the chassis height and tilt and the bogie variables
(q_bogie = coupling @ s; a differential makes ns = 1). The rest pose minimises

    E(theta) = g * sum_b m_b z_b(theta) + sum_b k_b q_b^2 / 2 + K/2 * sum_i min(0, gap_i(theta))^2

where z_b are the heights of the bodies' centres of mass, k_b the bogie springs, and
gap_i = z_i - h(x_i, y_i) the vertical gap of contact sample i above the bilinear DEM. K is a stiff
one-sided penalty (`PENALTY`); after the solve the robot is lifted by its deepest residual
penetration, so the final pose does not penetrate the sampled surfaces at all. E is minimised by
Levenberg-Marquardt (Gauss-Newton on the penalty, gravity's curvature neglected), started level
with the best-fit plane under the footprint and lowered until its lowest sample touches, with the
angles scaled by a lever arm; bogie variables are clipped to their limits. Flippers are held at
their start angles during the pose solve and then lowered by the rule of Algorithm 2.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import prange

from ..costs.surface_distance import directed_hausdorff_surface
from ..costs.orientation import orientation_cost_kernel
from .bilinear import bilinear, bilinear_height
from ..costs.stability import angle_stability_kernel

GRAVITY = 9.81
#: one-sided penalty stiffness per contact sample, N/m (0.13 mm under a 130 N point load).
PENALTY = 1.0e6
#: Levenberg-Marquardt damping: start, floor and ceiling, N/m.
LAMBDA0, LAMBDA_MIN, LAMBDA_MAX = 1.0e4, 1.0e-3, 1.0e13
#: the pose solve stops when an accepted step moves no sample more than this (scaled norm), m.
STEP_TOL = 1.0e-5
#: a sample within this gap of the terrain after articulation is a contact, m (the solve leaves
#: its support samples at gap 0, flippers within flipper_tolerance of contact: 1 mm catches them
#: without widening the support polygon with the wheel-arc samples next to the lowest point).
CONTACT_GAP = 0.001
#: samples farther than this (m) above the terrain are skipped by the pose solve until the pose has
#: moved enough (bounded by the step and the terrain's max slope) to bring them into reach.
CULL_DISTANCE = 0.04
#: terrain vertices within this distance (m) of a face's footprint at the start pose are tested.
VERTEX_MARGIN = 0.08
#: extra terrain (m) beyond the robot's reach that must be known around the state.
FOOTPRINT_MARGIN = 0.05

#: reason codes of invalid states; `REASONS` maps them to strings.
OK, OFF_MAP, UNKNOWN_CELLS, NON_FINITE, LEFT_MAP = 0, 1, 2, 3, 4
REASONS = {
    OK: "",
    OFF_MAP: "off map: the robot's footprint (reach + margin) reaches beyond the terrain",
    UNKNOWN_CELLS: "unknown terrain: NaN cells under the robot's footprint",
    NON_FINITE: "non-finite state: x, y and yaw must be finite numbers",
    LEFT_MAP: "the robot's samples left the known terrain during the solve",
}

# rows of the float output per state
Z, ROLL, PITCH, G_COST, O_COST, A_COST, COM_X, COM_Y, COM_Z, PENETRATION = range(10)
N_FLOAT = 10


@numba.njit(cache=True, nogil=True)
def _rotations(roll, pitch, yaw, R, dRr, dRp):
    """R = Rz(yaw) Ry(pitch) Rx(roll) and its derivatives by roll and pitch (each (3, 3))."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    # Rz Ry
    a00, a01, a02 = cy * cp, -sy, cy * sp
    a10, a11, a12 = sy * cp, cy, sy * sp
    a20, a21, a22 = -sp, 0.0, cp
    # R = (Rz Ry) Rx, Rx = [[1,0,0],[0,cr,-sr],[0,sr,cr]]
    R[0, 0], R[0, 1], R[0, 2] = a00, a01 * cr + a02 * sr, -a01 * sr + a02 * cr
    R[1, 0], R[1, 1], R[1, 2] = a10, a11 * cr + a12 * sr, -a11 * sr + a12 * cr
    R[2, 0], R[2, 1], R[2, 2] = a20, a21 * cr + a22 * sr, -a21 * sr + a22 * cr
    # dR/droll = Rz Ry Rx', Rx' = [[0,0,0],[0,-sr,-cr],[0,cr,-sr]]
    dRr[0, 0], dRr[0, 1], dRr[0, 2] = 0.0, -a01 * sr + a02 * cr, -a01 * cr - a02 * sr
    dRr[1, 0], dRr[1, 1], dRr[1, 2] = 0.0, -a11 * sr + a12 * cr, -a11 * cr - a12 * sr
    dRr[2, 0], dRr[2, 1], dRr[2, 2] = 0.0, -a21 * sr + a22 * cr, -a21 * cr - a22 * sr
    # dR/dpitch = Rz Ry' Rx, Rz Ry' = [[-cy sp, 0, cy cp], [-sy sp, 0, sy cp], [-cp, 0, -sp]]
    b00, b02 = -cy * sp, cy * cp
    b10, b12 = -sy * sp, sy * cp
    b20, b22 = -cp, -sp
    dRp[0, 0], dRp[0, 1], dRp[0, 2] = b00, b02 * sr, b02 * cr
    dRp[1, 0], dRp[1, 1], dRp[1, 2] = b10, b12 * sr, b12 * cr
    dRp[2, 0], dRp[2, 1], dRp[2, 2] = b20, b22 * sr, b22 * cr


@numba.njit(cache=True, nogil=True, inline="always")
def _to_base(v, root, pivot, cq, sq, out):
    """Root-frame point v -> base frame (chassis root: identity; bogie b: pivot + Ry(q_b) v)."""
    if root < 0:
        out[0], out[1], out[2] = v[0], v[1], v[2]
    else:
        c, s = cq[root], sq[root]
        out[0] = pivot[root, 0] + c * v[0] + s * v[2]
        out[1] = pivot[root, 1] + v[1]
        out[2] = pivot[root, 2] - s * v[0] + c * v[2]


@numba.njit(cache=True, nogil=True, inline="always")
def _vertex_local(v, T, R, root, pivot, cq, sq, w, u):
    """Terrain vertex v (world) in the root frame of a primitive: w = R^T (v - T) (base frame), then
    u = Ry(q_b)^T (w - pivot_b) for a bogie root (u = w for the chassis)."""
    dx, dy, dz = v[0] - T[0], v[1] - T[1], v[2] - T[2]
    for r in range(3):
        w[r] = R[0, r] * dx + R[1, r] * dy + R[2, r] * dz
    if root < 0:
        u[0], u[1], u[2] = w[0], w[1], w[2]
    else:
        c, s = cq[root], sq[root]
        a0, a1, a2 = w[0] - pivot[root, 0], w[1] - pivot[root, 1], w[2] - pivot[root, 2]
        u[0] = c * a0 - s * a2
        u[1] = a1
        u[2] = s * a0 + c * a2


@numba.njit(cache=True, nogil=True, inline="always")
def _vertex_gap(u, kind, c, hext):
    """Signed distance (m) of a root-frame point from a primitive's surface and its gradient.

    kind 0: the chassis box seen from below (distance under its bottom face, only under the face
    and below the box's top); kind 1: a track (belt box + axle cylinders = a 2D stadium of radius
    r around the axle segment, over the track's width). Returns (applies, gap, gx, gz).
    """
    if abs(u[1] - c[1]) > hext[1]:
        return False, 0.0, 0.0, 0.0
    if kind == 0:
        if abs(u[0] - c[0]) > hext[0] or u[2] > c[2] + hext[2]:
            return False, 0.0, 0.0, 0.0
        return True, (c[2] - hext[2]) - u[2], 0.0, -1.0
    dx = u[0] - c[0]
    ex = 0.0
    if dx > hext[0]:
        ex = dx - hext[0]
    elif dx < -hext[0]:
        ex = dx + hext[0]
    dz = u[2] - c[2]
    rho = math.sqrt(ex * ex + dz * dz)
    if rho < 1e-9:
        return False, 0.0, 0.0, 0.0
    return True, rho - hext[2], ex / rho, dz / rho


@numba.njit(cache=True, nogil=True)
def _energy(theta, x, y, yaw, heights, ox, oy, inv_res, pv, proot, mv, mroot, mass, pivot, coupling, stiff,
            vc, vcp, nvc, vroot, vkind, vcen, vhalf, pidx_set, n_set, gaps, want, grad, H, R, dRr, dRp, cq, sq,
            pb):
    """E(theta) (module docstring); with ``want`` also its gradient and Gauss-Newton Hessian.

    Only the samples ``pidx_set[:n_set]`` are evaluated (the others are known to be clear of the
    terrain, see `solve_state`); their gaps go to ``gaps``. Returns (E, deepest penetration m, ok);
    ok is False when a sample is off the known terrain.
    """
    n = theta.shape[0]
    nb = pivot.shape[0]
    z = theta[0]
    _rotations(theta[1], theta[2], yaw, R, dRr, dRp)
    for b in range(nb):
        q = 0.0
        for k in range(n - 3):
            q += coupling[b, k] * theta[3 + k]
        cq[b] = math.cos(q)
        sq[b] = math.sin(q)
    if want:
        for a in range(n):
            grad[a] = 0.0
            for c in range(n):
                H[a, c] = 0.0
    E = 0.0
    # gravity
    for j in range(mv.shape[0]):
        root = mroot[j]
        _to_base(mv[j], root, pivot, cq, sq, pb)
        mg = mass[j] * GRAVITY
        E += mg * (z + R[2, 0] * pb[0] + R[2, 1] * pb[1] + R[2, 2] * pb[2])
        if want:
            grad[0] += mg
            grad[1] += mg * (dRr[2, 0] * pb[0] + dRr[2, 1] * pb[1] + dRr[2, 2] * pb[2])
            grad[2] += mg * (dRp[2, 0] * pb[0] + dRp[2, 1] * pb[1] + dRp[2, 2] * pb[2])
            if root >= 0:
                c, s = cq[root], sq[root]
                dx, dz = -s * mv[j, 0] + c * mv[j, 2], -c * mv[j, 0] - s * mv[j, 2]
                d = R[2, 0] * dx + R[2, 2] * dz
                for k in range(n - 3):
                    grad[3 + k] += mg * d * coupling[root, k]
    # bogie springs
    for b in range(nb):
        if stiff[b] > 0.0:
            q = math.atan2(sq[b], cq[b])
            E += 0.5 * stiff[b] * q * q
            if want:
                for k in range(n - 3):
                    grad[3 + k] += stiff[b] * q * coupling[b, k]
                    for k2 in range(n - 3):
                        H[3 + k, 3 + k2] += stiff[b] * coupling[b, k] * coupling[b, k2]
    # one-sided penalty on the contact samples
    pen = 0.0
    J = np.empty(8)
    for t in range(n_set):
        i = pidx_set[t]
        root = proot[i]
        _to_base(pv[i], root, pivot, cq, sq, pb)
        wx = x + R[0, 0] * pb[0] + R[0, 1] * pb[1] + R[0, 2] * pb[2]
        wy = y + R[1, 0] * pb[0] + R[1, 1] * pb[1] + R[1, 2] * pb[2]
        wz = z + R[2, 0] * pb[0] + R[2, 1] * pb[1] + R[2, 2] * pb[2]
        h, gx, gy = bilinear(heights, ox, oy, inv_res, wx, wy)
        if h != h:
            return E, pen, False
        gap = wz - h
        gaps[i] = gap
        if gap < 0.0:
            E += 0.5 * PENALTY * gap * gap
            if -gap > pen:
                pen = -gap
            if want:
                J[0] = 1.0
                J[1] = ((dRr[2, 0] * pb[0] + dRr[2, 1] * pb[1] + dRr[2, 2] * pb[2])
                        - gx * (dRr[0, 0] * pb[0] + dRr[0, 1] * pb[1] + dRr[0, 2] * pb[2])
                        - gy * (dRr[1, 0] * pb[0] + dRr[1, 1] * pb[1] + dRr[1, 2] * pb[2]))
                J[2] = ((dRp[2, 0] * pb[0] + dRp[2, 1] * pb[1] + dRp[2, 2] * pb[2])
                        - gx * (dRp[0, 0] * pb[0] + dRp[0, 1] * pb[1] + dRp[0, 2] * pb[2])
                        - gy * (dRp[1, 0] * pb[0] + dRp[1, 1] * pb[1] + dRp[1, 2] * pb[2]))
                if root >= 0:
                    c, s = cq[root], sq[root]
                    dx, dz = -s * pv[i, 0] + c * pv[i, 2], -c * pv[i, 0] - s * pv[i, 2]
                    d = ((R[2, 0] * dx + R[2, 2] * dz) - gx * (R[0, 0] * dx + R[0, 2] * dz)
                         - gy * (R[1, 0] * dx + R[1, 2] * dz))
                    for k in range(n - 3):
                        J[3 + k] = d * coupling[root, k]
                else:
                    for k in range(n - 3):
                        J[3 + k] = 0.0
                for a in range(n):
                    grad[a] += PENALTY * gap * J[a]
                    for c2 in range(a + 1):
                        H[a, c2] += PENALTY * J[a] * J[c2]
    # terrain vertices against the primitives' faces (the samples alone miss sharp terrain corners)
    T = np.empty(3)
    T[0], T[1], T[2] = x, y, z
    w = np.empty(3)
    u = np.empty(3)
    for i in range(nvc):
        pidx = vcp[i]
        root = vroot[pidx]
        _vertex_local(vc[i], T, R, root, pivot, cq, sq, w, u)
        applies, gap, gux, guz = _vertex_gap(u, vkind[pidx], vcen[pidx], vhalf[pidx])
        if not applies or gap >= 0.0:
            continue
        E += 0.5 * PENALTY * gap * gap
        if -gap > pen:
            pen = -gap
        if want:
            dx, dy, dz = vc[i, 0] - x, vc[i, 1] - y, vc[i, 2] - z
            # dw/dtheta_j (base frame): z -> -R^T e_z, roll -> dRr^T d, pitch -> dRp^T d
            for a in range(3):
                if a == 0:
                    d0, d1, d2 = -R[2, 0], -R[2, 1], -R[2, 2]
                elif a == 1:
                    d0 = dRr[0, 0] * dx + dRr[1, 0] * dy + dRr[2, 0] * dz
                    d1 = dRr[0, 1] * dx + dRr[1, 1] * dy + dRr[2, 1] * dz
                    d2 = dRr[0, 2] * dx + dRr[1, 2] * dy + dRr[2, 2] * dz
                else:
                    d0 = dRp[0, 0] * dx + dRp[1, 0] * dy + dRp[2, 0] * dz
                    d1 = dRp[0, 1] * dx + dRp[1, 1] * dy + dRp[2, 1] * dz
                    d2 = dRp[0, 2] * dx + dRp[1, 2] * dy + dRp[2, 2] * dz
                if root >= 0:
                    c, s = cq[root], sq[root]
                    d0, d2 = c * d0 - s * d2, s * d0 + c * d2
                J[a] = gux * d0 + guz * d2
            if root >= 0:
                c, s = cq[root], sq[root]
                a0, a2 = w[0] - pivot[root, 0], w[2] - pivot[root, 2]
                dq0, dq2 = -s * a0 - c * a2, c * a0 - s * a2
                dg = gux * dq0 + guz * dq2
                for k in range(n - 3):
                    J[3 + k] = dg * coupling[root, k]
            else:
                for k in range(n - 3):
                    J[3 + k] = 0.0
            for a in range(n):
                grad[a] += PENALTY * gap * J[a]
                for c2 in range(a + 1):
                    H[a, c2] += PENALTY * J[a] * J[c2]
    if want:
        for a in range(n):
            for c2 in range(a + 1, n):
                H[a, c2] = H[c2, a]
    return E, pen, True


@numba.njit(cache=True, nogil=True)
def _solve_spd(A, b, out):
    """Solve A out = b for a small symmetric positive definite A by Cholesky (A is overwritten)."""
    n = b.shape[0]
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= A[j, k] * A[j, k]
        if s <= 0.0:
            return False
        A[j, j] = math.sqrt(s)
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s / A[j, j]
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= A[i, k] * out[k]
        out[i] = s / A[i, i]
    for i in range(n - 1, -1, -1):
        s = out[i]
        for k in range(i + 1, n):
            s -= A[k, i] * out[k]
        out[i] = s / A[i, i]
    return True


@numba.njit(cache=True, nogil=True)
def _footprint(heights, nan_sat, slope_blocks, block, ox, oy, res, x, y, radius):
    """Check the terrain around (x, y): (code, max slope) with code OK / OFF_MAP / UNKNOWN_CELLS.

    Every cell centre within ``radius`` + one cell of (x, y) must be on the grid and known. The
    count of unknown cells in the enclosing square comes from the summed-area table ``nan_sat``
    (rows + 1, cols + 1); only when it is not zero are the cells scanned against the circle. The
    max slope bounds |grad h| of the bilinear surface there (from ``slope_blocks``, the max edge
    slope of each block x block tile), used to bound how far a pose change moves a gap.
    """
    rows, cols = heights.shape
    fx = (x - ox) / res
    fy = (y - oy) / res
    rc = radius / res + 1.0
    j_lo, j_hi = int(math.floor(fx - rc)), int(math.ceil(fx + rc))
    i_lo, i_hi = int(math.floor(fy - rc)), int(math.ceil(fy + rc))
    if j_lo < 0 or i_lo < 0 or j_hi > cols - 1 or i_hi > rows - 1:
        return OFF_MAP, 0.0
    unknown = (nan_sat[i_hi + 1, j_hi + 1] - nan_sat[i_lo, j_hi + 1] - nan_sat[i_hi + 1, j_lo]
               + nan_sat[i_lo, j_lo])
    if unknown > 0:
        rc2 = (rc + 1.0) * (rc + 1.0)
        for i in range(i_lo, i_hi + 1):
            dy2 = (i - fy) * (i - fy)
            for j in range(j_lo, j_hi + 1):
                if (j - fx) * (j - fx) + dy2 <= rc2 and heights[i, j] != heights[i, j]:
                    return UNKNOWN_CELLS, 0.0
    smax = 0.0
    for bi in range(i_lo // block, i_hi // block + 1):
        for bj in range(j_lo // block, j_hi // block + 1):
            if slope_blocks[bi, bj] > smax:
                smax = slope_blocks[bi, bj]
    return OK, smax


@numba.njit(cache=True, nogil=True)
def _flipper_gap(k, alpha, fpts, f0, f1, fdir, A, c, heights, ox, oy, inv_res, r_pivot):
    """Gaps of flipper k's samples at angle alpha: (smallest gap m, smallest gap / hinge radius).

    world = c + A @ (M @ Ry(alpha) @ p) with A = R_world @ R_parent and c the pivot in the world.
    A sample at hinge radius rho moves at most rho * dalpha when the flipper turns by dalpha, so
    the second value bounds the turn before any sample can reach the terrain. Samples on the pivot
    wheel (hinge radius ``r_pivot``) are left out of that bound: turning maps that circle onto
    itself. NaN when off the terrain.
    """
    ca, sa = math.cos(alpha), math.sin(alpha)
    d = fdir[k]
    gmin = math.inf
    rmin = math.inf
    for i in range(f0, f1):
        px, py, pz = fpts[i, 0], fpts[i, 1], fpts[i, 2]
        ux = d * (ca * px + sa * pz)
        uy = d * py
        uz = -sa * px + ca * pz
        wx = c[0] + A[0, 0] * ux + A[0, 1] * uy + A[0, 2] * uz
        wy = c[1] + A[1, 0] * ux + A[1, 1] * uy + A[1, 2] * uz
        wz = c[2] + A[2, 0] * ux + A[2, 1] * uy + A[2, 2] * uz
        h = bilinear_height(heights, ox, oy, inv_res, wx, wy)
        if h != h:
            return math.nan, math.nan
        g = wz - h
        if g < gmin:
            gmin = g
        rho = math.sqrt(px * px + pz * pz)
        if rho > r_pivot * (1.0 + 1e-6) and g / rho < rmin:
            rmin = g / rho
    return gmin, rmin


@numba.njit(cache=True, nogil=True)
def _flipper_frame(k, R, T, fparent, foffset, pivot, cq, sq, A, c):
    """A = R_world @ R_parent (3, 3) and c = pivot of flipper k in the world (3,)."""
    b = fparent[k]
    if b < 0:
        for r in range(3):
            for s in range(3):
                A[r, s] = R[r, s]
        px, py, pz = foffset[k, 0], foffset[k, 1], foffset[k, 2]
    else:
        cb, sb = cq[b], sq[b]
        for r in range(3):  # R @ Ry(q_b)
            A[r, 0] = R[r, 0] * cb - R[r, 2] * sb
            A[r, 1] = R[r, 1]
            A[r, 2] = R[r, 0] * sb + R[r, 2] * cb
        px = pivot[b, 0] + cb * foffset[k, 0] + sb * foffset[k, 2]
        py = pivot[b, 1] + foffset[k, 1]
        pz = pivot[b, 2] - sb * foffset[k, 0] + cb * foffset[k, 2]
    for r in range(3):
        c[r] = T[r] + R[r, 0] * px + R[r, 1] * py + R[r, 2] * pz


@numba.njit(cache=True, nogil=True)
def _hull_xy(P, n, idx):
    """Indices of the 2D convex hull (x, y) of P[:n], counter-clockwise (monotone chain).

    ``idx`` (>= 2 n + 1) receives them; returns their count (collinear points dropped).
    """
    if n < 3:
        for i in range(n):
            idx[i] = i
        return n
    o1 = np.argsort(P[:n, 1].copy(), kind="mergesort")
    xs = np.empty(n)
    for t in range(n):
        xs[t] = P[o1[t], 0]
    o2 = np.argsort(xs, kind="mergesort")
    srt = np.empty(n, np.int64)
    for t in range(n):
        srt[t] = o1[o2[t]]
    k = 0
    for t in range(n):
        p = srt[t]
        while k >= 2:
            a, b = idx[k - 2], idx[k - 1]
            cross = (P[b, 0] - P[a, 0]) * (P[p, 1] - P[a, 1]) - (P[b, 1] - P[a, 1]) * (P[p, 0] - P[a, 0])
            if cross <= 0.0:
                k -= 1
            else:
                break
        idx[k] = p
        k += 1
    lower = k + 1
    for t in range(n - 2, -1, -1):
        p = srt[t]
        while k >= lower:
            a, b = idx[k - 2], idx[k - 1]
            cross = (P[b, 0] - P[a, 0]) * (P[p, 1] - P[a, 1]) - (P[b, 1] - P[a, 1]) * (P[p, 0] - P[a, 0])
            if cross <= 0.0:
                k -= 1
            else:
                break
        idx[k] = p
        k += 1
    return k - 1


@numba.njit(cache=True, nogil=True)
def solve_state(x, y, yaw, heights, nan_sat, slope_blocks, block, ox, oy, res, reach,
                pv, proot, n_base, mv, mroot, mass, pivot, coupling, s_lo, s_hi, stiff,
                fpts, fstart_idx, fparent, foffset, fdir, fstart, finc, fhi, frho, fcom,
                uv, uroot, scale, vroot, vkind, vcen, vhalf, rho, rho_b, weights, flip_tol, max_iter, hull_only,
                out_f, out_bogie, out_flip, out_flag, contacts):
    """Solve one state; write its results into the given row views. Returns (code, iters, converged, n_contacts).

    Parameters (robot arrays: see `tracktrav.quasistatic.samples.SolverArrays`)
    ----------
    x, y, yaw : the prescribed state, metres and radians.
    heights, ox, oy, res : the DEM (`Terrain` fields).
    flip_tol : bisection tolerance of the flipper contact angle, radians (<= 0: plain steps).
    hull_only : keep only the contacts on the support polygon (2D hull, counter-clockwise).
    out_f : (N_FLOAT,), out_bogie : (nb,), out_flip : (nf,), out_flag : (nf,) int8 (1 contact,
    2 at limit), contacts : (KMAX, 3) buffer.
    """
    nb = pivot.shape[0]
    nf = fstart.shape[0]
    ns = coupling.shape[1]
    n = 3 + ns
    for a in range(out_f.shape[0]):
        out_f[a] = math.nan
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(yaw)):
        return NON_FINITE, 0, False, 0
    inv_res = 1.0 / res
    code, slope = _footprint(heights, nan_sat, slope_blocks, block, ox, oy, res, x, y, reach + FOOTPRINT_MARGIN)
    if code != OK:
        return code, 0, False, 0

    R = np.empty((3, 3))
    dRr = np.empty((3, 3))
    dRp = np.empty((3, 3))
    cq = np.ones(max(nb, 1))
    sq = np.zeros(max(nb, 1))
    pb = np.empty(3)
    theta = np.zeros(n)
    trial = np.zeros(n)
    grad = np.zeros(n)
    gtr = np.zeros(n)
    H = np.zeros((n, n))
    Htr = np.zeros((n, n))
    A = np.zeros((n, n))
    rhs = np.zeros(n)
    step = np.zeros(n)

    # --- start: level with the best-fit plane of the DEM under the footprint
    cyaw, syaw = math.cos(yaw), math.sin(yaw)
    s00 = s01 = s02 = s11 = s12 = s22 = t0 = t1 = t2 = 0.0
    rr = 0.5 * reach
    for a in range(-4, 5):
        for b in range(-3, 4):
            lx, ly = a * rr / 4.0, b * rr / 3.0
            wx, wy = x + cyaw * lx - syaw * ly, y + syaw * lx + cyaw * ly
            h = bilinear_height(heights, ox, oy, inv_res, wx, wy)
            dx, dy = wx - x, wy - y
            s00 += 1.0
            s01 += dx
            s02 += dy
            s11 += dx * dx
            s12 += dx * dy
            s22 += dy * dy
            t0 += h
            t1 += dx * h
            t2 += dy * h
    M3 = np.array([[s00, s01, s02], [s01, s11, s12], [s02, s12, s22]])
    coef = np.zeros(3)
    _solve_spd(M3, np.array([t0, t1, t2]), coef)
    gxp, gyp = coef[1], coef[2]  # plane z = c0 + gx dx + gy dy
    nrm = math.sqrt(gxp * gxp + gyp * gyp + 1.0)
    nfw = (cyaw * -gxp + syaw * -gyp) / nrm
    nlf = (-syaw * -gxp + cyaw * -gyp) / nrm
    nup = 1.0 / nrm
    theta[1] = math.asin(min(1.0, max(-1.0, -nlf)))
    theta[2] = math.atan2(nfw, nup)
    theta[0] = 0.0
    # lower until the lowest sample touches: z = -min(gap at z = 0)
    _rotations(theta[1], theta[2], yaw, R, dRr, dRp)
    gmin = math.inf
    for i in range(pv.shape[0]):
        _to_base(pv[i], proot[i], pivot, cq, sq, pb)
        wx = x + R[0, 0] * pb[0] + R[0, 1] * pb[1] + R[0, 2] * pb[2]
        wy = y + R[1, 0] * pb[0] + R[1, 1] * pb[1] + R[1, 2] * pb[2]
        wz = R[2, 0] * pb[0] + R[2, 1] * pb[1] + R[2, 2] * pb[2]
        h = bilinear_height(heights, ox, oy, inv_res, wx, wy)
        if h != h:
            return LEFT_MAP, 0, False, 0
        if wz - h < gmin:
            gmin = wz - h
    theta[0] = -gmin

    # --- terrain vertices that may meet a chassis or track face during the solve
    T = np.array([x, y, theta[0]])
    rows, cols = heights.shape
    fx0, fy0 = (x - ox) * inv_res, (y - oy) * inv_res
    rc = reach * inv_res + 1.0
    j_lo, j_hi = max(0, int(math.floor(fx0 - rc))), min(cols - 1, int(math.ceil(fx0 + rc)))
    i_lo, i_hi = max(0, int(math.floor(fy0 - rc))), min(rows - 1, int(math.ceil(fy0 + rc)))
    n_prim = vkind.shape[0]
    cap = (j_hi - j_lo + 1) * (i_hi - i_lo + 1) * n_prim
    vc = np.empty((cap, 3))
    vcp = np.empty(cap, np.int64)
    nvc = 0
    wv = np.empty(3)
    uvv = np.empty(3)
    vtx = np.empty(3)
    for i in range(i_lo, i_hi + 1):
        for j in range(j_lo, j_hi + 1):
            vtx[0], vtx[1], vtx[2] = ox + j * res, oy + i * res, heights[i, j]
            for pidx in range(n_prim):
                _vertex_local(vtx, T, R, vroot[pidx], pivot, cq, sq, wv, uvv)
                ext = vhalf[pidx, 2] if vkind[pidx] == 1 else 0.0
                if (abs(uvv[0] - vcen[pidx, 0]) <= vhalf[pidx, 0] + ext + VERTEX_MARGIN
                        and abs(uvv[1] - vcen[pidx, 1]) <= vhalf[pidx, 1] + VERTEX_MARGIN
                        and uvv[2] >= vcen[pidx, 2] - vhalf[pidx, 2] - 3.0 * VERTEX_MARGIN):
                    vc[nvc, 0], vc[nvc, 1], vc[nvc, 2] = vtx[0], vtx[1], vtx[2]
                    vcp[nvc] = pidx
                    nvc += 1

    # --- Levenberg-Marquardt on E; samples farther than CULL_DISTANCE from the terrain at the last
    # full evaluation are skipped while the pose has provably not moved them that far
    n_pts = pv.shape[0]
    all_idx = np.arange(n_pts)
    near = np.empty(n_pts, np.int64)
    gaps = np.empty(n_pts)
    ref = theta.copy()
    E, pen, ok = _energy(theta, x, y, yaw, heights, ox, oy, inv_res, pv, proot, mv, mroot, mass, pivot,
                         coupling, stiff, vc, vcp, nvc, vroot, vkind, vcen, vhalf, all_idx, n_pts, gaps, True, grad, H,
                         R, dRr, dRp, cq, sq, pb)
    if not ok:
        return LEFT_MAP, 0, False, 0
    n_near = 0
    for i in range(n_pts):
        if gaps[i] < CULL_DISTANCE:
            near[n_near] = i
            n_near += 1
    lam = LAMBDA0
    s2 = scale * scale
    converged = False
    iters = 0
    for it in range(max_iter):
        iters = it + 1
        for a in range(n):
            rhs[a] = -grad[a]
            for c in range(n):
                A[a, c] = H[a, c]
            A[a, a] += lam * (1.0 if a == 0 else s2)
        if not _solve_spd(A, rhs, step):
            lam *= 10.0
            continue
        for a in range(n):
            trial[a] = theta[a] + step[a]
        for k in range(ns):
            trial[3 + k] = min(s_hi[k], max(s_lo[k], trial[3 + k]))
        moved2 = (trial[0] - theta[0]) ** 2
        for a in range(1, n):
            moved2 += s2 * (trial[a] - theta[a]) ** 2
        # bound on how far any sample's gap can have changed since the last full evaluation
        bound = abs(trial[0] - ref[0]) + rho * (1.0 + slope) * (abs(trial[1] - ref[1]) + abs(trial[2] - ref[2]))
        for k in range(ns):
            bound += rho_b * (1.0 + slope) * abs(trial[3 + k] - ref[3 + k])
        full = bound >= CULL_DISTANCE
        if full:
            Et, pent, ok = _energy(trial, x, y, yaw, heights, ox, oy, inv_res, pv, proot, mv, mroot, mass, pivot,
                                   coupling, stiff, vc, vcp, nvc, vroot, vkind, vcen, vhalf, all_idx, n_pts, gaps,
                                   True, gtr, Htr, R, dRr, dRp, cq, sq, pb)
        else:
            Et, pent, ok = _energy(trial, x, y, yaw, heights, ox, oy, inv_res, pv, proot, mv, mroot, mass, pivot,
                                   coupling, stiff, vc, vcp, nvc, vroot, vkind, vcen, vhalf, near, n_near, gaps,
                                   True, gtr, Htr, R, dRr, dRp, cq, sq, pb)
        if not ok:
            return LEFT_MAP, iters, False, 0
        if full and Et <= E:
            n_near = 0
            for i in range(n_pts):
                if gaps[i] < CULL_DISTANCE:
                    near[n_near] = i
                    n_near += 1
            for a in range(n):
                ref[a] = trial[a]
        if Et <= E:
            for a in range(n):
                theta[a] = trial[a]
                grad[a] = gtr[a]
                for c in range(n):
                    H[a, c] = Htr[a, c]
            E, pen = Et, pent
            lam = max(lam * 0.1, LAMBDA_MIN)
            if moved2 < STEP_TOL * STEP_TOL:
                converged = True
                break
        else:
            if moved2 < STEP_TOL * STEP_TOL:
                converged = True  # no step of any size lowers E: a minimum
                break
            lam *= 5.0
            if lam > LAMBDA_MAX:
                break

    # --- final pose: lift by the deepest residual penetration of any sample
    _rotations(theta[1], theta[2], yaw, R, dRr, dRp)
    for b in range(nb):
        q = 0.0
        for k in range(ns):
            q += coupling[b, k] * theta[3 + k]
        cq[b] = math.cos(q)
        sq[b] = math.sin(q)
        out_bogie[b] = q
    gmin = math.inf
    for i in range(pv.shape[0]):
        _to_base(pv[i], proot[i], pivot, cq, sq, pb)
        wx = x + R[0, 0] * pb[0] + R[0, 1] * pb[1] + R[0, 2] * pb[2]
        wy = y + R[1, 0] * pb[0] + R[1, 1] * pb[1] + R[1, 2] * pb[2]
        wz = theta[0] + R[2, 0] * pb[0] + R[2, 1] * pb[1] + R[2, 2] * pb[2]
        h = bilinear_height(heights, ox, oy, inv_res, wx, wy)
        if h != h:
            return LEFT_MAP, iters, False, 0
        if wz - h < gmin:
            gmin = wz - h
    lift = -gmin if gmin < 0.0 else 0.0
    T[0], T[1], T[2] = x, y, theta[0]
    vmin = 0.0
    for i in range(nvc):
        pidx = vcp[i]
        _vertex_local(vc[i], T, R, vroot[pidx], pivot, cq, sq, wv, uvv)
        applies, gap, _, _ = _vertex_gap(uvv, vkind[pidx], vcen[pidx], vhalf[pidx])
        if applies and gap < vmin:
            vmin = gap
    lift = max(lift, -vmin / max(R[2, 2], 0.3))
    theta[0] += lift
    T[2] = theta[0]

    # --- Algorithm 2, solved geometrically per flipper (each moves alone against the terrain)
    Af = np.empty((3, 3))
    cf = np.empty(3)
    for k in range(nf):
        _flipper_frame(k, R, T, fparent, foffset, pivot, cq, sq, Af, cf)
        f0, f1 = fstart_idx[k], fstart_idx[k + 1]
        alpha = fstart[k]
        free_below = math.nan
        flag = 0
        while True:
            g, g_rho = _flipper_gap(k, alpha, fpts, f0, f1, fdir, Af, cf, heights, ox, oy, inv_res, frho[k])
            if g != g:
                return LEFT_MAP, iters, converged, 0
            if g < 0.0:
                flag = 1
                break
            if alpha + finc[k] <= fhi[k]:
                # every step closer than the safe angle is proven free: jump over them
                safe = g_rho / (1.0 + slope)
                m = int(math.floor(safe / finc[k] * (1.0 - 1e-9)))
                m_max = int(math.floor((fhi[k] - alpha) / finc[k] + 1e-9))
                m = max(1, min(m, m_max))
                free_below = alpha + (m - 1) * finc[k]
                alpha = alpha + m * finc[k]
            elif alpha < fhi[k]:
                free_below = alpha
                alpha = fhi[k]
            else:
                flag = 2
                break
        if flag == 1 and flip_tol > 0.0 and free_below == free_below:
            lo, hi = free_below, alpha
            while hi - lo > flip_tol:
                mid = 0.5 * (lo + hi)
                g, _ = _flipper_gap(k, mid, fpts, f0, f1, fdir, Af, cf, heights, ox, oy, inv_res, frho[k])
                if g < 0.0:
                    hi = mid
                else:
                    lo = mid
            alpha = hi
        out_flip[k] = alpha
        out_flag[k] = flag

    # --- centre of mass of the whole robot at the final configuration
    mtot = 0.0
    com = np.zeros(3)
    for j in range(mv.shape[0]):
        if j >= 1 + nb:
            continue  # flippers: below, at their final angles
        _to_base(mv[j], mroot[j], pivot, cq, sq, pb)
        for r in range(3):
            com[r] += mass[j] * (T[r] + R[r, 0] * pb[0] + R[r, 1] * pb[1] + R[r, 2] * pb[2])
        mtot += mass[j]
    for k in range(nf):
        _flipper_frame(k, R, T, fparent, foffset, pivot, cq, sq, Af, cf)
        ca, sa = math.cos(out_flip[k]), math.sin(out_flip[k])
        d = fdir[k]
        ux, uy, uz = d * (ca * fcom[k, 0] + sa * fcom[k, 2]), d * fcom[k, 1], -sa * fcom[k, 0] + ca * fcom[k, 2]
        mk = mass[1 + nb + k]
        for r in range(3):
            com[r] += mk * (cf[r] + Af[r, 0] * ux + Af[r, 1] * uy + Af[r, 2] * uz)
        mtot += mk
    for r in range(3):
        com[r] /= mtot

    # --- contacts: base samples and flipper samples within CONTACT_GAP of the terrain
    kmax = contacts.shape[0]
    nc = 0
    cand = np.empty((n_base + fpts.shape[0] + nvc, 3))
    for i in range(n_base):
        _to_base(pv[i], proot[i], pivot, cq, sq, pb)
        wx = x + R[0, 0] * pb[0] + R[0, 1] * pb[1] + R[0, 2] * pb[2]
        wy = y + R[1, 0] * pb[0] + R[1, 1] * pb[1] + R[1, 2] * pb[2]
        wz = theta[0] + R[2, 0] * pb[0] + R[2, 1] * pb[1] + R[2, 2] * pb[2]
        h = bilinear_height(heights, ox, oy, inv_res, wx, wy)
        if wz - h < CONTACT_GAP:
            cand[nc, 0], cand[nc, 1], cand[nc, 2] = wx, wy, wz
            nc += 1
    for k in range(nf):
        _flipper_frame(k, R, T, fparent, foffset, pivot, cq, sq, Af, cf)
        ca, sa = math.cos(out_flip[k]), math.sin(out_flip[k])
        d = fdir[k]
        for i in range(fstart_idx[k], fstart_idx[k + 1]):
            px, py, pz = fpts[i, 0], fpts[i, 1], fpts[i, 2]
            ux, uy, uz = d * (ca * px + sa * pz), d * py, -sa * px + ca * pz
            wx = cf[0] + Af[0, 0] * ux + Af[0, 1] * uy + Af[0, 2] * uz
            wy = cf[1] + Af[1, 0] * ux + Af[1, 1] * uy + Af[1, 2] * uz
            wz = cf[2] + Af[2, 0] * ux + Af[2, 1] * uy + Af[2, 2] * uz
            h = bilinear_height(heights, ox, oy, inv_res, wx, wy)
            if wz - h < CONTACT_GAP:
                cand[nc, 0], cand[nc, 1], cand[nc, 2] = wx, wy, wz
                nc += 1
    for i in range(nvc):
        pidx = vcp[i]
        _vertex_local(vc[i], T, R, vroot[pidx], pivot, cq, sq, wv, uvv)
        applies, gap, _, _ = _vertex_gap(uvv, vkind[pidx], vcen[pidx], vhalf[pidx])
        if applies and gap < CONTACT_GAP:
            cand[nc, 0], cand[nc, 1], cand[nc, 2] = vc[i, 0], vc[i, 1], vc[i, 2]
            nc += 1
    # the support polygon: 2D convex hull of the contacts (O(K log K)); the costs kernel then only
    # sees its vertices (the hull of a hull is itself, so A is unchanged)
    idx = np.empty(2 * nc + 2, np.int64)
    nh = _hull_xy(cand, nc, idx)
    hull = np.empty((max(nh, 1), 3))
    for t in range(nh):
        for r in range(3):
            hull[t, r] = cand[idx[t], r]
    if hull_only:
        n_out = min(nh, kmax)
        for t in range(n_out):
            for r in range(3):
                contacts[t, r] = hull[t, r]
    else:
        n_out = min(nc, kmax)
        for t in range(n_out):
            for r in range(3):
                contacts[t, r] = cand[t, r]

    # --- costs G, O, A (the costs layer's kernels)
    under = np.empty((uv.shape[0], 3))
    for i in range(uv.shape[0]):
        _to_base(uv[i], uroot[i], pivot, cq, sq, pb)
        for r in range(3):
            under[i, r] = T[r] + R[r, 0] * pb[0] + R[r, 1] * pb[1] + R[r, 2] * pb[2]
    out_f[Z] = theta[0]
    out_f[ROLL] = theta[1]
    out_f[PITCH] = theta[2]
    out_f[G_COST] = directed_hausdorff_surface(under, heights, ox, oy, res, math.inf)
    out_f[O_COST] = orientation_cost_kernel(theta[1], theta[2], 0.0, weights[0], weights[1], weights[2])
    ang = np.empty(max(nh, 1))
    ind = np.empty(max(nh, 1), np.int64)
    a_cost, _ = angle_stability_kernel(hull, nh, com, ang, ind)
    out_f[A_COST] = a_cost
    out_f[COM_X], out_f[COM_Y], out_f[COM_Z] = com[0], com[1], com[2]
    out_f[PENETRATION] = lift
    return OK, iters, converged, n_out


SLOPE_BLOCK = 8


def terrain_tables(heights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-terrain tables of `_footprint`.

    Returns the summed-area table of unknown cells, (rows + 1, cols + 1) int64, and for each tile
    of SLOPE_BLOCK x SLOPE_BLOCK cells sqrt(2) times the largest height difference (m) between
    neighbouring cells touching it; divided by the resolution (the caller does) it bounds the
    bilinear surface's slope |grad h| over the tile.
    """
    unknown = np.isnan(heights)
    sat = np.zeros((heights.shape[0] + 1, heights.shape[1] + 1), np.int64)
    sat[1:, 1:] = np.cumsum(np.cumsum(unknown, axis=0), axis=1)
    h = np.where(unknown, 0.0, heights)
    d = np.zeros_like(h)
    dx = np.abs(np.diff(h, axis=1))
    dy = np.abs(np.diff(h, axis=0))
    d[:, :-1] = np.maximum(d[:, :-1], dx)
    d[:, 1:] = np.maximum(d[:, 1:], dx)
    d[:-1, :] = np.maximum(d[:-1, :], dy)
    d[1:, :] = np.maximum(d[1:, :], dy)
    b = SLOPE_BLOCK
    rows, cols = h.shape
    nb_r, nb_c = -(-rows // b), -(-cols // b)
    pad = np.zeros((nb_r * b, nb_c * b))
    pad[:rows, :cols] = d
    blocks = pad.reshape(nb_r, b, nb_c, b).max(axis=(1, 3)) * np.sqrt(2.0)
    return sat, np.ascontiguousarray(blocks)


@numba.njit(cache=True, nogil=True, parallel=True)
def solve_batch(states, heights, nan_sat, slope_blocks, block, ox, oy, res, reach,
                pv, proot, n_base, mv, mroot, mass, pivot, coupling, s_lo, s_hi, stiff,
                fpts, fstart_idx, fparent, foffset, fdir, fstart, finc, fhi, frho, fcom,
                uv, uroot, scale, vroot, vkind, vcen, vhalf, rho, rho_b, weights, flip_tol, max_iter, hull_only,
                out_f, out_bogie, out_flip, out_flag, contacts, n_contacts, codes, iters, conv):
    """`solve_state` over the rows of ``states`` (N, 3) in parallel; each row writes only its own outputs."""
    n = states.shape[0]
    for i in prange(n):
        c, it, cv, nc = solve_state(states[i, 0], states[i, 1], states[i, 2], heights, nan_sat, slope_blocks, block, ox, oy,
                                    res, reach,
                                    pv, proot, n_base, mv, mroot, mass, pivot, coupling, s_lo, s_hi, stiff,
                                    fpts, fstart_idx, fparent, foffset, fdir, fstart, finc, fhi, frho, fcom,
                                    uv, uroot, scale, vroot, vkind, vcen, vhalf, rho, rho_b, weights, flip_tol,
                                    max_iter, hull_only, out_f[i], out_bogie[i], out_flip[i], out_flag[i], contacts[i])
        codes[i] = c
        iters[i] = it
        conv[i] = cv
        n_contacts[i] = nc
