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

The model's pieces live by job: `_kinematics` (frames, bogies), `_gaps` (gaps and their rows,
`primitive_gap`, the gathered vertices), `_energy` (U and its gradient), `_start` (the start pose);
this module is the SQP loop.

Constant arguments between these kernels are written np.int64(...) / np.bool_(...): numba compiles
a callee once more for each literal value it is called with, and these kernels are large.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..result import TIP_ANGLE
from ._crossings import append_crossings, refresh_crossings
from ._energy import GRAVITY, potential
from ._gaps import gather_vertices, sample_gaps, sample_rows, vertex_gaps
from ._kinematics import set_frame
from ._qp import solve_qp

#: samples and vertices farther than this from the terrain (m) are left out of the linearisation
#: until the pose has provably moved enough to bring them within reach.
CULL_DISTANCE = 0.03
#: of those, the ones nearer than this (m) are linearised as rows of the step's QP.
ROW_DISTANCE = 0.03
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
def _evaluate(robot, grid, ws, frame, nv, near_samples, near_vertices):
    """Gaps at the pose ``frame`` of the samples and vertices, into ws.gaps / ws.vgaps (and the
    surface gradients under the samples into ws.slopes): of all of them, or of those on the near
    lists (``near_samples``, ``near_vertices``).

    Returns the z shift that makes the lowest of them touch, or NaN when a sample is off the
    known terrain.
    """
    count = ws.n_near[0] if near_samples else np.int64(-1)
    low = sample_gaps(robot, grid, frame, ws.near, count, ws.gaps, ws.slopes)
    if nv > 0 and ws.n_near[2] > 0:
        refresh_crossings(robot, ws, nv - ws.n_near[2])  # their points at this pose
    count = ws.n_near[1] if near_vertices else np.int64(-1)
    _, vshift = vertex_gaps(robot, frame, ws.vbuf[:nv], ws.vnear, count, (ws.A, ws.b, ws.row_id), ws.vgaps, 0.0,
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
def _lower_start(robot, grid, x, y, yaw, ws, theta):
    """Once per state, the start of `support_solve`: theta lowered until its lowest sample or vertex
    touches, the terrain vertices gathered (into ws.vbuf) and the first near lists, whose
    reference pose ws.theta_ref is that start.

    Returns
    -------
    (nv, U, weight): the vertices gathered (-1 when a sample is off the known terrain), the
    potential at the start (J, its gradient in ws.grad) and the robot's weight (N).
    """
    n_pts = robot.pts.shape[0]
    frame = (ws.R, ws.dRr, ws.dRp, ws.T, ws.cq, ws.sq)
    weight = 0.0
    for j in range(robot.mass.shape[0]):
        weight += robot.mass[j] * GRAVITY
    theta[0] = 0.0
    set_frame(theta, x, y, yaw, robot.coupling, frame)
    shift = _evaluate(robot, grid, ws, frame, np.int64(0), np.bool_(False), np.bool_(False))
    if shift != shift:
        return np.int64(-1), 0.0, weight
    theta[0] -= shift
    ws.T[2] = theta[0]
    for i in range(n_pts):
        ws.gaps[i] -= shift
    nv = gather_vertices(robot, grid, ws.R, ws.T, robot.pose_radius, ws.vbuf[:ws.vbuf.shape[0] - ws.xbuf.shape[0]])
    nv = append_crossings(robot, ws, nv)  # the flippers' hull crossings that an earlier solve of this state left
    _, vshift = vertex_gaps(robot, frame, ws.vbuf[:nv], ws.vnear, np.int64(-1), (ws.A, ws.b, ws.row_id), ws.vgaps,
                            0.0, np.int64(0))
    shift = min(0.0, vshift)  # a vertex under the chassis or a track may still be inside it
    theta[0] -= shift
    _collect_near(n_pts, ws, nv, shift)
    _lower_near(ws, shift)
    for a in range(theta.shape[0]):
        ws.theta_ref[a] = theta[a]
    set_frame(theta, x, y, yaw, robot.coupling, frame)
    U = potential(robot, theta, ws.R, ws.dRr, ws.dRp, ws.cq, ws.sq, ws.grad, ws.pb)
    return np.int64(nv), U, weight


# The per-step stages below take plain arrays and scalars, not the workspace or the robot: a call
# reference-counts every array it is passed (a named tuple's: all of them, ~0.5 us), and these run
# at every QP step. (inline="always" on them and on `_lower_start` gave no gain beyond noise:
# docs/quasistatic.md, the speed levers.)

@numba.njit(cache=True, nogil=True)
def _bogie_limit_rows(theta, s_lo, s_hi, A, b, row_id, m, id_base):
    """Rows m.. of A x >= b for the bogie limits s_lo <= s <= s_hi at theta, two per bogie variable
    k (ids id_base + 2 k, id_base + 2 k + 1); ``s_lo``, ``s_hi`` (ns,) radians. Returns the row
    count after them."""
    n = theta.shape[0]
    for k in range(n - 3):
        for sign in (1.0, -1.0):
            for a in range(n):
                A[m, a] = 0.0
            A[m, 3 + k] = sign
            b[m] = s_lo[k] - theta[3 + k] if sign > 0 else theta[3 + k] - s_hi[k]
            row_id[m] = id_base + 2 * k + (0 if sign > 0 else 1)
            m += 1
    return m


@numba.njit(cache=True, nogil=True)
def _warm_rows(row_id, m, prev_ids, n_prev, warm):
    """The warm start: the rows among 0..m-1 (ids ``row_id``) of the constraints active in the last
    QP (ids ``prev_ids[:n_prev]``), into ``warm`` in row order; returns their count."""
    n_warm = np.int64(0)
    for t in range(m):
        rid = row_id[t]
        for u in range(n_prev):
            if prev_ids[u] == rid:
                warm[n_warm] = t
                n_warm += 1
                break
    return n_warm


@numba.njit(cache=True, nogil=True)
def _proximal_weights(hq, mu, scale, rho_b):
    """The QP's Hessian diagonal ``hq`` (3 + ns,): the proximal term mu |dtheta|^2 with the angles
    scaled by their lever arms (``scale`` for roll and pitch, ``rho_b`` for the bogies, metres)."""
    hq[0] = mu
    hq[1] = hq[2] = mu * scale ** 2
    for k in range(hq.shape[0] - 3):
        hq[3 + k] = mu * rho_b ** 2


@numba.njit(cache=True, nogil=True)
def _same_support(row_id, active, k_act, prev_ids, n_prev, n_warm):
    """Whether the QP's ``k_act`` active rows (``active``, ids ``row_id``) are the last step's
    support (ids ``prev_ids[:n_prev]``, every one warm-started); then records their ids in
    ``prev_ids``."""
    same = k_act == n_prev and n_warm == k_act
    for u in range(k_act):
        same = same and row_id[active[u]] == prev_ids[u]
    for u in range(k_act):
        prev_ids[u] = row_id[active[u]]
    return same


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
    n, ns, n_pts = theta.shape[0], theta.shape[0] - 3, robot.pts.shape[0]
    coupling = robot.coupling
    frame = (ws.R, ws.dRr, ws.dRp, ws.T, ws.cq, ws.sq)
    ws.n_support[0] = 0
    nv, U, weight = _lower_start(robot, grid, x, y, yaw, ws, theta)
    if nv < 0:
        return LEFT_TERRAIN, 0, 0
    ref = ws.theta_ref
    mu = weight / MU_START_STEP
    n_prev = np.int64(0)
    trial, dx = ws.trial, ws.dx
    A, b = ws.A, ws.b
    fresh = True  # the near samples' gaps and slopes in ws are those of theta
    for it in range(max_iter):
        set_frame(theta, x, y, yaw, coupling, frame)
        # linearised gaps of the near samples and vertices, and the bogie limits
        row_id = ws.row_id
        if not fresh:  # the samples' gaps, and the hull crossings' points, at theta
            sample_gaps(robot, grid, frame, ws.near, ws.n_near[0], ws.gaps, ws.slopes)
            if ws.n_near[2] > 0:
                refresh_crossings(robot, ws, nv - ws.n_near[2])
        n_s = sample_rows(robot, frame, ws.near, ws.n_near[0], ws.gaps, ws.slopes, ROW_DISTANCE, (A, b, row_id))
        n_v, _ = vertex_gaps(robot, frame, ws.vbuf, ws.vnear, ws.n_near[1], (A[n_s:], b[n_s:], row_id[n_s:]),
                             ws.vgaps, ROW_DISTANCE, n_pts)
        m = _bogie_limit_rows(theta, robot.s_lo, robot.s_hi, A, b, row_id, n_s + n_v, n_pts + nv)
        n_warm = _warm_rows(row_id, m, ws.prev_ids, n_prev, ws.warm)  # the rows active in the last QP
        _proximal_weights(ws.hq, mu, robot.scale, robot.rho_b)
        status, k_act, _ = solve_qp(ws.hq, ws.grad, A, b, m, dx, ws.active, ws.lam, ws.warm, n_warm)
        same_support = _same_support(row_id, ws.active, k_act, ws.prev_ids, n_prev, n_warm)
        n_prev = k_act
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
