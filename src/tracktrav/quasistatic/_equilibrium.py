"""Is the pinned rest held by its contacts? The quasi-static solve's equilibrium stage (numba kernels).

The support solve (`_support`) pins the base at the prescribed (x, y, yaw): the pin supplies any
horizontal force and any moment about the vertical that the pose needs. This stage asks whether
the contacts alone can hold the pose: whether contact forces f_i at the contact points p_i exist,
each in the Coulomb cone of coefficient mu about the contact's unit normal n_i (the direction in
which the terrain pushes the robot), with

    sum_i f_i                    = W e_z          (force; W the robot's weight)
    sum_i (p_i - c) x f_i        = 0              (moment about the centre of mass c)
    sum_i f_i . dp_i/ds_k + l_k  = dU/ds_k        (each bogie variable s_k: the contacts against
                                                   gravity and the spring; l_k >= 0 the push of a
                                                   limit the bogie sits on, 0 off its limits)

Flippers are rigid: MuJoCo holds them with an equality constraint, and their effort limit
(`tracktrav.robot.export.flipper_effort`, the whole weight at the tip) exceeds any torque the
weight makes through them, so a flipper's contact acts on its parent body.

The cone is replaced by an inscribed pyramid of `EDGES` edges n + mu (cos phi t1 + sin phi t2),
t1 the downhill direction of the contact's tangent plane: exact for friction along t1 and t2 (a
robot on an incline needs it downhill), at worst mu cos(pi / EDGES) between edges. So a pose
called held is held with coefficient mu; a pose that needs more than mu cos(pi / EDGES) in an
off-edge direction may be called not held. The forces are found by phase 1 of the simplex method
(minimise the sum of artificial residuals over the edge weights >= 0): held when the least total
residual, in units of the weight (force rows) and of weight x `RobotArrays.scale` (moment rows),
is below `EQ_TOL`.

The configuration is the support solve's, flippers at their start angles (`equilibrium`).
Contacts: first only the support of the last QP step (the rows active there, at most 3 + ns, a
tiny LP, with the 4 edges along t1 and t2 of each pyramid); where those cannot hold it, every
sample and terrain vertex within `EQ_GAP` of the robot, merged to one per `MERGE_DISTANCE` with
nearly the same normal, with all 8 edges.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ._energy import GRAVITY, potential
from ._gaps import primitive_gap
from ._kinematics import to_base

#: a sample or terrain vertex carries force only this near (m) to the robot's surface: the solve
#: leaves its support at gap ~1e-8 m, and a wider gap (the solver's 1 mm contact gap) would let a
#: point 1 mm up a 7 cm wheel arc push along a normal tilted 10 deg, a wedge that holds a robot on
#: a slope steeper than atan(mu). At 1e-6 m that tilt is at most sqrt(2 gap / r) = 0.3 deg.
EQ_GAP = 1e-6
#: edges of the friction pyramid (a multiple of 4: exact along the downhill and the level direction).
EDGES = 8
_EDGE_COS = np.cos(2.0 * np.pi * np.arange(EDGES) / EDGES)
_EDGE_SIN = np.sin(2.0 * np.pi * np.arange(EDGES) / EDGES)
#: the contacts hold the pose when the least residual of the LP is below this (units of the weight).
EQ_TOL = 1e-6
#: contacts nearer than this (m) to a kept one, with normals within `MERGE_COS`, are merged into it.
MERGE_DISTANCE = 0.02
MERGE_COS = 0.999
#: a pose the contacts cannot hold even with this coefficient does not slide: it tips (its weight's
#: moment about the contacts cannot be balanced)
TIP_FRICTION = 100.0
#: most contacts in the LP (past it, later contacts are left out: a subset holds less, never more).
MAX_CONTACTS = 96
#: simplex tolerances: a reduced cost below -PIVOT_TOL enters; pivots smaller than it are refused.
PIVOT_TOL = 1e-10
MAX_PIVOTS = 200


@numba.njit(cache=True, nogil=True)
def new_lp(robot):
    """Buffers of the stage: contacts (points, normals, roots, friction factors: the contact's
    coefficient is mu times its factor, 1 for every contact the solver gathers) and the tableau."""
    m = 6 + robot.coupling.shape[1]
    cols = MAX_CONTACTS * EDGES + 2 * robot.coupling.shape[1]
    return (np.empty((MAX_CONTACTS, 3)), np.empty((MAX_CONTACTS, 3)), np.empty(MAX_CONTACTS, np.int64),
            np.empty((m + 1, cols + m + 1)), np.empty(m, np.int64), np.empty(m), np.ones(MAX_CONTACTS))


@numba.njit(cache=True, nogil=True)
def _push(lp, nc, p0, p1, p2, n0, n1, n2, root, merge):
    """Append a contact (point, unit normal, root body) unless it merges into a kept one; returns nc."""
    pts, nrm, roots = lp[0], lp[1], lp[2]
    lp[6][min(nc, MAX_CONTACTS - 1)] = 1.0
    if merge:
        for t in range(nc):
            if roots[t] == root and nrm[t, 0] * n0 + nrm[t, 1] * n1 + nrm[t, 2] * n2 > MERGE_COS:
                d0, d1, d2 = pts[t, 0] - p0, pts[t, 1] - p1, pts[t, 2] - p2
                if d0 * d0 + d1 * d1 + d2 * d2 < MERGE_DISTANCE * MERGE_DISTANCE:
                    return nc
    if nc >= MAX_CONTACTS:
        return nc
    pts[nc, 0], pts[nc, 1], pts[nc, 2] = p0, p1, p2
    nrm[nc, 0], nrm[nc, 1], nrm[nc, 2] = n0, n1, n2
    roots[nc] = root
    return nc + 1


@numba.njit(cache=True, nogil=True)
def _sample_contact(robot, ws, lp, nc, i, merge):
    """Contact sample i at the final pose: the terrain's normal under it (ws.slopes, from the last
    evaluation of its gap at this x, y)."""
    R, T, pb = ws.R, ws.T, ws.pb
    root = robot.pts_root[i]
    to_base(robot.pts[i], root, robot.bogie_pivot, ws.cq, ws.sq, pb)
    hx, hy = ws.slopes[i, 0], ws.slopes[i, 1]
    s = 1.0 / math.sqrt(1.0 + hx * hx + hy * hy)
    return _push(lp, nc, T[0] + R[0, 0] * pb[0] + R[0, 1] * pb[1] + R[0, 2] * pb[2],
                 T[1] + R[1, 0] * pb[0] + R[1, 1] * pb[1] + R[1, 2] * pb[2],
                 T[2] + R[2, 0] * pb[0] + R[2, 1] * pb[1] + R[2, 2] * pb[2], -hx * s, -hy * s, s, root, merge)


@numba.njit(cache=True, nogil=True)
def _vertex_contact(robot, ws, lp, nc, kv, merge):
    """Terrain vertex kv against the primitive it was gathered for: the robot is pushed along minus
    the gradient of the vertex's gap (`_support.vertex_gaps`), turned from the root frame to the world."""
    R, T, cq, sq = ws.R, ws.T, ws.cq, ws.sq
    v = ws.vbuf[kv]
    q = int(v[3])
    root = robot.prim_root[q]
    piv = robot.bogie_pivot
    dx, dy, dz = v[0] - T[0], v[1] - T[1], v[2] - T[2]
    w0 = R[0, 0] * dx + R[1, 0] * dy + R[2, 0] * dz
    w2 = R[0, 2] * dx + R[1, 2] * dy + R[2, 2] * dz
    c, s = 1.0, 0.0
    u0, u2 = w0, w2
    if root >= 0:
        c, s = cq[root], sq[root]
        a0, a2 = w0 - piv[root, 0], w2 - piv[root, 2]
        u0, u2 = c * a0 - s * a2, s * a0 + c * a2
    eidx = robot.prim_eidx
    gap, g0, g2 = primitive_gap(robot.prim_kind[q], robot.prim_center[q], robot.prim_half[q], robot.prim_edges,
                                eidx[q], eidx[q + 1], u0, u2)
    if gap != gap:  # on a track's axle: no direction
        return nc
    b0, b2 = -(c * g0 + s * g2), -(-s * g0 + c * g2)  # minus the gradient, root frame -> base frame
    return _push(lp, nc, v[0], v[1], v[2], R[0, 0] * b0 + R[0, 2] * b2, R[1, 0] * b0 + R[1, 2] * b2,
                 R[2, 0] * b0 + R[2, 2] * b2, root, merge)


@numba.njit(cache=True, nogil=True)
def support_contacts(robot, ws, nv):
    """The contacts of the rows active in the support solve's last QP (`ws.prev_ids`); their count."""
    lp = ws.lp
    n_pts = robot.pts.shape[0]
    nc = 0
    for u in range(ws.n_support[0]):
        rid = ws.prev_ids[u]
        if rid < n_pts:
            nc = _sample_contact(robot, ws, lp, nc, rid, False)
        elif rid < n_pts + nv:
            nc = _vertex_contact(robot, ws, lp, nc, rid - n_pts, False)
    return nc


@numba.njit(cache=True, nogil=True)
def all_contacts(robot, ws, nv):
    """Every contact of the support solve's configuration (samples and terrain vertices within
    `EQ_GAP` of the robot's surface, the flippers at their start angles), merged; their count."""
    nc = 0
    for t in range(ws.n_near[0]):
        i = ws.near[t]
        if ws.gaps[i] < EQ_GAP:
            nc = _sample_contact(robot, ws, ws.lp, nc, i, True)
    for t in range(nv):
        if ws.vgaps[t] < EQ_GAP:
            nc = _vertex_contact(robot, ws, ws.lp, nc, t, True)
    return nc


@numba.njit(cache=True, nogil=True)
def start_com(robot, ws):
    """Centre of mass (3,) of the robot at the support solve's pose, flippers at their start angles."""
    R, T, pb = ws.R, ws.T, ws.pb
    com = np.zeros(3)
    mtot = 0.0
    for j in range(robot.mass.shape[0]):
        to_base(robot.mass_pos[j], robot.mass_root[j], robot.bogie_pivot, ws.cq, ws.sq, pb)
        for r in range(3):
            com[r] += robot.mass[j] * (T[r] + R[r, 0] * pb[0] + R[r, 1] * pb[1] + R[r, 2] * pb[2])
        mtot += robot.mass[j]
    for r in range(3):
        com[r] /= mtot
    return com


@numba.njit(cache=True, nogil=True)
def _pivot(T, m, width, r, q):
    """Pivot the tableau T (m + 1 rows, ``width`` columns in use) on row r, column q."""
    inv = 1.0 / T[r, q]
    for j in range(width):
        T[r, j] *= inv
    for i in range(m + 1):
        if i != r:
            f = T[i, q]
            if f != 0.0:
                for j in range(width):
                    T[i, j] -= f * T[r, j]


@numba.njit(cache=True, nogil=True)
def _phase1(T, m, ncol, basis):
    """Phase 1 of the simplex method on the tableau T (rows: m constraints, rhs >= 0, then the
    reduced costs; columns: ncol structural, m artificial, rhs). Dantzig's entering rule, Bland's
    rule on ties of the ratio test. Returns the least sum of the artificials."""
    width = ncol + m + 1
    last = ncol + m
    for _ in range(MAX_PIVOTS):
        q, best = -1, -PIVOT_TOL
        for j in range(ncol):  # artificials never re-enter
            if T[m, j] < best:
                q, best = j, T[m, j]
        if q < 0:
            break
        r, ratio = -1, math.inf
        for i in range(m):
            a = T[i, q]
            if a > PIVOT_TOL:
                t = T[i, last] / a
                if t < ratio - 1e-15 or (t <= ratio + 1e-15 and r >= 0 and basis[i] < basis[r]):
                    r, ratio = i, t
        if r < 0:
            break
        _pivot(T, m, width, r, q)
        basis[r] = q
    return -T[m, last]


@numba.njit(cache=True, nogil=True)
def _limit_columns(robot, theta, T, m, ncol):
    """Columns of the bogie limits the pose sits on (a limit pushes its variable back); the new
    column count."""
    for k in range(robot.coupling.shape[1]):
        for sign in (1.0, -1.0):
            if (sign > 0 and theta[3 + k] <= robot.s_lo[k] + 1e-6) or (sign < 0 and theta[3 + k] >= robot.s_hi[k] - 1e-6):
                for a in range(m):
                    T[a, ncol] = 0.0
                T[6 + k, ncol] = sign
                ncol += 1
    return ncol


@numba.njit(cache=True, nogil=True)
def held_by(robot, ws, theta, com, nc, mu, stride=1):
    """Phase-1 LP of the module docstring over the first ``nc`` contacts of ``ws.lp``, with every
    ``stride``-th edge of the pyramid (2: the 4 edges downhill, level and back, a smaller pyramid
    inside the 8-edge one: what it holds, the 8-edge one holds too). ``stride`` 0: vertical forces
    only, at the contacts whose cone holds one (normal within atan(mu) of the vertical: the vertical
    is n - tan(alpha) t1, inside the 4-edge pyramid exactly then), a smaller set still, and a quarter
    of the columns: what it holds, every pyramid holds.

    Returns (least residual, residual force N, residual moment N m): the smallest wrench (L1 in
    units of the weight and of weight x scale) that the pin would still have to supply.
    """
    pts, nrm, roots, T, basis, rhs, factor = ws.lp
    ns = robot.coupling.shape[1]
    m = 6 + ns
    R, Tb = ws.R, ws.T
    weight = 0.0
    for j in range(robot.mass.shape[0]):
        weight += robot.mass[j] * GRAVITY
    L = robot.scale
    # right-hand side: the weight, no moment about c, dU/ds for the bogies (ws.grad_t as scratch)
    for a in range(m):
        rhs[a] = 0.0
    rhs[2] = 1.0
    if ns > 0:
        potential(robot, theta, R, ws.dRr, ws.dRp, ws.cq, ws.sq, ws.grad_t, ws.pb)
        for k in range(ns):
            rhs[6 + k] = ws.grad_t[3 + k] / (weight * L)
    ay0, ay1, ay2 = R[0, 1], R[1, 1], R[2, 1]  # the bogies turn about the base's y axis
    ncol = 0
    for t in range(nc):
        n0, n1, n2 = nrm[t, 0], nrm[t, 1], nrm[t, 2]
        t0, t1, t2 = n0 * n2, n1 * n2, n2 * n2 - 1.0  # downhill: -e_z projected on the tangent plane
        tn = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
        if tn < 1e-9:  # level contact: along the base's x axis
            d = R[0, 0] * n0 + R[1, 0] * n1 + R[2, 0] * n2
            t0, t1, t2 = R[0, 0] - d * n0, R[1, 0] - d * n1, R[2, 0] - d * n2
            tn = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
        t0, t1, t2 = t0 / tn, t1 / tn, t2 / tn
        b0, b1, b2 = n1 * t2 - n2 * t1, n2 * t0 - n0 * t2, n0 * t1 - n1 * t0
        r0, r1, r2 = pts[t, 0] - com[0], pts[t, 1] - com[1], pts[t, 2] - com[2]
        root = roots[t]
        v0 = v1 = v2 = 0.0
        if root >= 0:  # lever about the bogie's pivot, and its axis x lever
            piv = robot.bogie_pivot[root]
            o0 = Tb[0] + R[0, 0] * piv[0] + R[0, 1] * piv[1] + R[0, 2] * piv[2]
            o1 = Tb[1] + R[1, 0] * piv[0] + R[1, 1] * piv[1] + R[1, 2] * piv[2]
            o2 = Tb[2] + R[2, 0] * piv[0] + R[2, 1] * piv[1] + R[2, 2] * piv[2]
            l0, l1, l2 = pts[t, 0] - o0, pts[t, 1] - o1, pts[t, 2] - o2
            v0, v1, v2 = ay1 * l2 - ay2 * l1, ay2 * l0 - ay0 * l2, ay0 * l1 - ay1 * l0
        mu_t = mu * factor[t]
        if stride == 0 and n2 * math.sqrt(1.0 + mu_t * mu_t) < 1.0:
            continue  # its cone does not hold a vertical force
        for e in range(0, EDGES, stride if stride > 0 else EDGES):  # stride 0: one column
            if stride == 0:
                g0, g1, g2 = 0.0, 0.0, 1.0
            else:
                cp, sp = mu_t * _EDGE_COS[e], mu_t * _EDGE_SIN[e]
                g0, g1, g2 = n0 + cp * t0 + sp * b0, n1 + cp * t1 + sp * b1, n2 + cp * t2 + sp * b2
            T[0, ncol], T[1, ncol], T[2, ncol] = g0, g1, g2
            T[3, ncol] = (r1 * g2 - r2 * g1) / L
            T[4, ncol] = (r2 * g0 - r0 * g2) / L
            T[5, ncol] = (r0 * g1 - r1 * g0) / L
            for k in range(ns):
                w = 0.0
                if root >= 0:
                    w = robot.coupling[root, k] * (g0 * v0 + g1 * v1 + g2 * v2) / L
                T[6 + k, ncol] = w
            ncol += 1
    ncol = _limit_columns(robot, theta, T, m, ncol)
    # rows with rhs >= 0, artificials as the first basis, phase-1 reduced costs
    last = ncol + m
    for a in range(m):
        sgn = 1.0 if rhs[a] >= 0.0 else -1.0
        for j in range(ncol):
            T[a, j] *= sgn
        for j in range(m):
            T[a, ncol + j] = 1.0 if j == a else 0.0
        T[a, last] = sgn * rhs[a]
        basis[a] = ncol + a
    for j in range(last + 1):
        s = 0.0
        if j < ncol or j == last:
            for a in range(m):
                s -= T[a, j]
        T[m, j] = s
    res = _phase1(T, m, ncol, basis)
    if res <= EQ_TOL:
        return res, 0.0, 0.0
    f2 = m2 = 0.0
    for a in range(m):
        j = basis[a]
        if j >= ncol:
            v = T[a, last]
            if j - ncol < 3:
                f2 += v * v
            else:
                m2 += v * v
    return res, weight * math.sqrt(f2), weight * L * math.sqrt(m2)


@numba.njit(cache=True, nogil=True)
def equilibrium(robot, ws, theta, nv, mu):
    """(held, tips, force N, moment N m): held by the contacts with friction mu; else whether it
    tips (not held even at `TIP_FRICTION`), and the force and moment the pin would still have to
    supply (0 when held).

    The configuration tested is the support solve's, flippers at their start angles: the physics
    settles the robot so (Algorithm 1) before it turns the flippers down to their first contact
    (Algorithm 2, which adds contacts but no load). The support's contacts first; every contact
    (`all_contacts`) where they cannot hold the pose.
    """
    com = start_com(robot, ws)
    nc = support_contacts(robot, ws, nv)
    if nc > 0:  # the support with vertical forces, then with 4-edge pyramids: enough for most rests
        for stride in (0, 2):
            res, force, moment = held_by(robot, ws, theta, com, nc, mu, stride)
            if res <= EQ_TOL:
                return True, False, 0.0, 0.0
    nc = all_contacts(robot, ws, nv)
    res, force, moment = held_by(robot, ws, theta, com, nc, mu)
    if res <= EQ_TOL:
        return True, False, 0.0, 0.0
    res_tip, _, _ = held_by(robot, ws, theta, com, nc, TIP_FRICTION)
    return False, res_tip > EQ_TOL, force, moment
