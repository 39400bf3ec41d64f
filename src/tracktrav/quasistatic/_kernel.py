"""One state through the quasi-static stabiliser, and many (numba kernels).

`solve_state` runs the stages in order, each a small kernel with one job:

1. footprint check (`tracktrav.terrain.surface.footprint_code`, the rule both methods share);
2. support solve of the chassis and bogies (`_support.support_solve`), then `lift_out`;
3. Algorithm 2 per flipper (`geometry.flippers.first_contact`);
4. centre of mass, contacts and support polygon (`_contacts_and_com`);
5. costs G, O, A with the costs layer's kernels;
6. equilibrium: can the contacts hold the rest without the pin, with friction (`_equilibrium`)?

`solve_rows` runs `solve_state` over a range of rows of a state array (threads run several ranges
at once); a single assessment is a batch of one, so both give the same numbers.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numba
import numpy as np

from ..costs.orientation import orientation_cost_kernel
from ..costs.stability import angle_stability_kernel
from ..costs.surface_distance import directed_hausdorff_surface
from ..geometry.flippers import CONTACT, first_contact, flipper_frame
from ..terrain.surface import FOOTPRINT_OK, FOOTPRINT_UNKNOWN, footprint_code, grid_height
from ._equilibrium import EQ_GAP, equilibrium, new_lp
from ._crossings import CROSSINGS_PER_FLIPPER, MAX_ROUNDS, hull_crossings
from ._kinematics import to_base
from ._start import start_pose
from ._support import LEFT_TERRAIN, NOT_CONVERGED, TIPPED, lift_out, support_solve

#: a sample, vertex or hull corner within this gap (m) of the terrain at the end is a contact.
CONTACT_GAP = 1e-3

#: status codes of a state (`tracktrav.quasistatic.solver.STATUS_OF_CODE` gives the public `Status`)
S_REST, S_NOT_CONVERGED, S_TIPPED, S_LEFT_TERRAIN, S_OFF_MAP, S_UNKNOWN, S_NON_FINITE, S_SLIDES = range(8)

# columns of the float output per state
# (PIN_FORCE, PIN_MOMENT: what the pin would still have to supply where the contacts cannot hold
# the rest, N and N m; 0 for a rest)
Z, ROLL, PITCH, G_COST, O_COST, A_COST, COM_X, COM_Y, COM_Z, LIFT, PIN_FORCE, PIN_MOMENT = range(12)
N_FLOAT = 12
# entries of the options array
OPT_W_ROLL, OPT_W_PITCH, OPT_W_YAW, OPT_FLIP_TOL, OPT_MAX_ITER, OPT_ROLL0, OPT_FRICTION = range(7)

#: Per-thread buffers of `solve_state` (`new_workspace`); ``n_near`` holds the near sample and vertex
#: counts and the hull crossings'; ``hits`` the flippers' entering terrain vertices (x, y, z, 1.0 if any).
Workspace = namedtuple("Workspace", [
    "theta", "hits",  # the state
    "R", "dRr", "dRp", "T", "cq", "sq", "pb",  # pose
    "theta_ref", "trial", "dx", "grad", "grad_t", "hq", "active", "lam", "row",  # solve
    "gaps", "slopes", "near", "vbuf", "vgaps", "vnear", "n_near", "A", "b", "row_id", "prev_ids", "warm",  # constraints
    "cand", "hull_index", "angles", "under", "Af", "cf", "vertex", "corner_at", "corner_reach",  # stages 3-5
    "n_support", "lp",  # stage 6: the last QP's active count (ids in prev_ids), `_equilibrium.new_lp`
    "xbuf",  # the flippers' hull crossings (`_crossings`): terrain edges and primitives (their count in n_near[2])
])


@numba.njit(cache=True, nogil=True)
def new_workspace(robot, vertex_capacity):
    """Buffers for `solve_state`, sized from the robot (no fixed caps on bogies or flippers); the
    vertex buffer holds ``vertex_capacity`` gathered vertices and the hull crossings after them."""
    n_extra = MAX_ROUNDS * CROSSINGS_PER_FLIPPER * robot.flip_start.shape[0]
    vertex_capacity += n_extra
    n = 3 + robot.coupling.shape[1]
    nb = max(robot.coupling.shape[0], 1)
    n_pts = robot.pts.shape[0]
    n_corners = robot.flip_verts.shape[0]
    n_cand = n_pts + vertex_capacity + n_corners + robot.flip_start.shape[0]
    max_corners = 1
    for k in range(robot.flip_start.shape[0]):
        max_corners = max(max_corners, robot.flip_vidx[k + 1] - robot.flip_vidx[k])
    nf = robot.flip_start.shape[0]
    return Workspace(
        np.empty(n), np.empty((nf, 4)),
        np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty(3), np.ones(nb), np.zeros(nb), np.empty(3),
        np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n, np.int64),
        np.empty(n), np.empty(n),
        np.empty(n_pts), np.empty((n_pts, 2)), np.empty(n_pts, np.int64), np.empty((vertex_capacity, 4)), np.empty(vertex_capacity),
        np.empty(vertex_capacity, np.int64), np.zeros(3, np.int64),
        np.empty((n_pts + vertex_capacity + 2 * n, n)), np.empty(n_pts + vertex_capacity + 2 * n),
        np.empty(n_pts + vertex_capacity + 2 * n, np.int64), np.empty(n, np.int64), np.empty(n, np.int64),
        np.empty((n_cand, 3)), np.empty(n_cand, np.int64), np.empty(n_cand), np.empty((robot.under_pts.shape[0], 3)),
        np.empty((3, 3)), np.empty(3), np.empty(3), np.empty(max_corners), np.empty(max_corners),
        np.zeros(1, np.int64), new_lp(robot), np.empty((n_extra, 7)))


@numba.njit(cache=True, nogil=True)
def _contacts_and_com(robot, grid, nv, ws, out_flip, vertex_hits):
    """Centre of mass (3,) of the whole robot at its final configuration, and the contacts.

    Contacts: every sample, terrain vertex and flipper hull corner within `CONTACT_GAP` of the
    surface, plus each flipper's entering terrain vertex; they go to ``ws.cand``. Returns
    (com, n_contacts).
    """
    R, T, cq, sq, pb = ws.R, ws.T, ws.cq, ws.sq, ws.pb
    nb = robot.coupling.shape[0]
    nf = robot.flip_start.shape[0]
    com = np.zeros(3)
    mtot = 0.0
    for j in range(1 + nb):
        to_base(robot.mass_pos[j], robot.mass_root[j], robot.bogie_pivot, cq, sq, pb)
        for r in range(3):
            com[r] += robot.mass[j] * (T[r] + R[r, 0] * pb[0] + R[r, 1] * pb[1] + R[r, 2] * pb[2])
        mtot += robot.mass[j]
    cand = ws.cand
    verts = robot.flip_verts
    nc = 0
    for k in range(nf):
        flipper_frame(robot, k, R, T, cq, sq, ws.Af, ws.cf)
        Af, cf = ws.Af, ws.cf
        ca, sa = math.cos(out_flip[k]), math.sin(out_flip[k])
        p = robot.flip_com[k]
        u0, u1, u2 = ca * p[0] + sa * p[2], p[1], -sa * p[0] + ca * p[2]
        mk = robot.mass[1 + nb + k]
        for r in range(3):
            com[r] += mk * (cf[r] + Af[r, 0] * u0 + Af[r, 1] * u1 + Af[r, 2] * u2)
        mtot += mk
        for i in range(robot.flip_vidx[k], robot.flip_vidx[k + 1]):
            p = verts[i]
            u0, u1, u2 = ca * p[0] + sa * p[2], p[1], -sa * p[0] + ca * p[2]
            wx = cf[0] + Af[0, 0] * u0 + Af[0, 1] * u1 + Af[0, 2] * u2
            wy = cf[1] + Af[1, 0] * u0 + Af[1, 1] * u1 + Af[1, 2] * u2
            wz = cf[2] + Af[2, 0] * u0 + Af[2, 1] * u1 + Af[2, 2] * u2
            if wz - grid_height(grid, wx, wy) < CONTACT_GAP:
                cand[nc, 0], cand[nc, 1], cand[nc, 2] = wx, wy, wz
                nc += 1
        if vertex_hits[k, 3] > 0.0:
            cand[nc, 0], cand[nc, 1], cand[nc, 2] = vertex_hits[k, 0], vertex_hits[k, 1], vertex_hits[k, 2]
            nc += 1
    for r in range(3):
        com[r] /= mtot
    # chassis and tracks: samples and vertices at the final pose (`lift_out` left their gaps in ws,
    # with every sample within CONTACT_GAP of the surface on the near list); the flippers' samples
    # and hulls at their start angles are not the final flippers
    gaps, vgaps, vbuf, kinds = ws.gaps, ws.vgaps, ws.vbuf, robot.prim_kind
    pts, roots, pivots, near = robot.pts, robot.pts_root, robot.bogie_pivot, ws.near
    for t in range(ws.n_near[0]):
        i = near[t]
        if i < robot.n_base_pts and gaps[i] < CONTACT_GAP:
            to_base(pts[i], roots[i], pivots, cq, sq, pb)
            for r in range(3):
                cand[nc, r] = T[r] + R[r, 0] * pb[0] + R[r, 1] * pb[1] + R[r, 2] * pb[2]
            nc += 1
    for t in range(nv):
        if vgaps[t] < CONTACT_GAP and kinds[int(vbuf[t, 3])] != 2:
            cand[nc, 0], cand[nc, 1], cand[nc, 2] = vbuf[t, 0], vbuf[t, 1], vbuf[t, 2]
            nc += 1
    return com, nc


@numba.njit(cache=True, nogil=True)
def _articulate(robot, grid, slope, flip_tol, ws, out_flip, out_flag):
    """Algorithm 2: each flipper alone against the terrain from the pose in ``ws``, into ``out_flip``
    (rad) and ``out_flag``; the entering terrain points into ``ws.hits``. Returns how many flippers
    are in contact at their start angle, or -1 when a hull left the known terrain."""
    nf = robot.flip_start.shape[0]
    vertex_hits = ws.hits
    touching = 0
    for k in range(nf):
        flipper_frame(robot, k, ws.R, ws.T, ws.cq, ws.sq, ws.Af, ws.cf)
        alpha, flag, by_vertex = first_contact(robot, grid, k, slope, ws.Af, ws.cf, ws.vertex, ws.corner_at,
                                               ws.corner_reach)
        if alpha != alpha:
            return -1
        a0 = robot.flip_start[k]
        if flag == CONTACT and alpha == a0:
            touching += 1
        if flip_tol < 0.0 and flag == CONTACT:
            # the paper's plain increments: the first increment at or past the contact
            alpha = min(a0 + math.ceil((alpha - a0) / robot.flip_inc[k] - 1e-9) * robot.flip_inc[k], robot.flip_hi[k])
        out_flip[k] = alpha
        out_flag[k] = flag
        vertex_hits[k, 3] = 0.0
        if by_vertex:
            vertex_hits[k, 0], vertex_hits[k, 1], vertex_hits[k, 2], vertex_hits[k, 3] = (
                ws.vertex[0], ws.vertex[1], ws.vertex[2], 1.0)
    return touching


@numba.njit(cache=True, nogil=True)
def _settle(robot, grid, state, max_iter, ws, theta):
    """The support solve from ``theta`` and `lift_out`, for `_with_crossings`'s solves again
    (`solve_state` writes the first inline). ``state`` = (x, y, yaw, slope). Returns (status,
    steps, vertices, lift m; NaN when a sample left the known terrain)."""
    x, y, yaw, slope = state
    status, steps, nv = support_solve(robot, grid, x, y, yaw, slope, max_iter, ws, theta)
    if status == LEFT_TERRAIN:
        return status, steps, nv, math.nan
    return status, steps, nv, lift_out(robot, grid, x, y, yaw, slope, nv, ws, theta, CONTACT_GAP)


@numba.njit(cache=True, nogil=True)
def _with_crossings(robot, grid, state, opts, ws, theta, flippers, solved):
    """The rounds of `_crossings`: while a flipper in contact at its start angle (``out_flip`` at
    the start, flag CONTACT) has a hull edge below the surface, the support solve and Algorithm 2
    again with those terrain edges among the vertices. ``state`` = (x, y, yaw, slope), ``flippers``
    = (out_flip, out_flag), ``solved`` = (status, steps, vertices, lift) of the first solve; returns
    the same and `_articulate`'s count of the last round."""
    x, y, yaw, slope = state
    out_flip, out_flag = flippers
    status, iters, nv, lift = solved
    touching = 1
    for _ in range(MAX_ROUNDS):
        added = 0
        for k in range(robot.flip_start.shape[0]):
            if out_flag[k] == CONTACT and out_flip[k] == robot.flip_start[k]:
                added += hull_crossings(robot, grid, ws, k, slope)
        if added == 0:
            break
        status, more, nv, lift = _settle(robot, grid, state, int(opts[OPT_MAX_ITER]), ws, theta)
        iters += more
        if lift != lift:
            return status, iters, nv, lift, -1
        if lift > EQ_GAP:
            # lifting the pose clear of a crossing took it off every other contact (a crossing
            # against a steep face of the hull needs a long lift): keep the solve without crossings
            ws.n_near[2] = 0
            start_pose(robot, grid, x, y, yaw, opts[OPT_ROLL0], theta)
            status, more, nv, lift = _settle(robot, grid, state, int(opts[OPT_MAX_ITER]), ws, theta)
            iters += more
            touching = -1 if lift != lift else _articulate(robot, grid, slope, opts[OPT_FLIP_TOL], ws, out_flip,
                                                           out_flag)
            break
        touching = _articulate(robot, grid, slope, opts[OPT_FLIP_TOL], ws, out_flip, out_flag)
        if touching <= 0:
            break
    return status, iters, nv, lift, touching


@numba.njit(cache=True, nogil=True)
def solve_state(robot, grid, state, opts, ws, out):
    """The stable state of one prescribed (x, y, yaw) and its costs, written into row views.

    Parameters
    ----------
    robot : RobotArrays; grid : TerrainGrid
    state : tuple of floats (x, y, yaw), metres, radians.
    opts : ndarray (7,): O's weights (roll, pitch, yaw), flipper tolerance (< 0: the paper's plain
        increments, else exact contact), cap on the support solve's steps, roll (rad) added to the
        start (`AssessOptions.overlay_roll`), Coulomb coefficient of the contacts.
    ws : Workspace.
    out : tuple of row views (out_f (N_FLOAT,), out_bogie (nb,), out_flip (nf,), out_flag (nf,)
        int8 (1 contact, 2 at limit), contacts (K, 3) buffer (K = 0: keep none)).

    Returns
    -------
    (status, support-solve steps, contacts written, contacts found)
    """
    x, y, yaw = state
    out_f, out_bogie, out_flip, out_flag, contacts = out
    for a in range(out_f.shape[0]):
        out_f[a] = math.nan
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(yaw)):
        return S_NON_FINITE, 0, 0, 0
    code, slope = footprint_code(grid, x, y, robot.reach)
    if code != FOOTPRINT_OK:
        return (S_UNKNOWN if code == FOOTPRINT_UNKNOWN else S_OFF_MAP), 0, 0, 0
    theta = ws.theta
    ws.n_near[2] = 0
    start_pose(robot, grid, x, y, yaw, opts[OPT_ROLL0], theta)
    max_iter = int(opts[OPT_MAX_ITER])
    status, iters, nv = support_solve(robot, grid, x, y, yaw, slope, max_iter, ws, theta)
    if status == LEFT_TERRAIN:
        return S_LEFT_TERRAIN, iters, 0, 0
    lift = lift_out(robot, grid, x, y, yaw, slope, nv, ws, theta, CONTACT_GAP)
    if lift != lift:
        return S_LEFT_TERRAIN, iters, 0, 0
    touching = _articulate(robot, grid, slope, opts[OPT_FLIP_TOL], ws, out_flip, out_flag)
    if touching > 0:  # a flipper in contact at its start may dip below the surface between samples
        status, iters, nv, lift, touching = _with_crossings(robot, grid, (x, y, yaw, slope), opts, ws, theta,
                                                            (out_flip, out_flag), (status, iters, nv, lift))
    if touching < 0:
        return S_LEFT_TERRAIN, iters, 0, 0
    nb = robot.coupling.shape[0]
    for b in range(nb):
        out_bogie[b] = math.atan2(ws.sq[b], ws.cq[b])
    com, nc = _contacts_and_com(robot, grid, nv, ws, out_flip, ws.hits)
    # costs
    R, T, pb = ws.R, ws.T, ws.pb
    under, under_pts, under_root, pivots, cq, sq = ws.under, robot.under_pts, robot.under_root, robot.bogie_pivot, \
        ws.cq, ws.sq
    for i in range(under_pts.shape[0]):
        to_base(under_pts[i], under_root[i], pivots, cq, sq, pb)
        for r in range(3):
            under[i, r] = T[r] + R[r, 0] * pb[0] + R[r, 1] * pb[1] + R[r, 2] * pb[2]
    out_f[Z], out_f[ROLL], out_f[PITCH] = theta[0], theta[1], theta[2]
    out_f[G_COST] = directed_hausdorff_surface(under, grid, math.inf)
    out_f[O_COST] = orientation_cost_kernel(theta[1], theta[2], 0.0, opts[OPT_W_ROLL], opts[OPT_W_PITCH],
                                            opts[OPT_W_YAW])
    a_cost, _ = angle_stability_kernel(ws.cand, nc, com, ws.angles, ws.hull_index)
    out_f[A_COST] = a_cost
    out_f[COM_X], out_f[COM_Y], out_f[COM_Z] = com[0], com[1], com[2]
    out_f[LIFT] = lift
    kept = min(nc, contacts.shape[0])
    for t in range(kept):
        for r in range(3):
            contacts[t, r] = ws.cand[t, r]
    if status == TIPPED or a_cost > 1.0:
        return S_TIPPED, iters, kept, nc
    if status == NOT_CONVERGED:
        return S_NOT_CONVERGED, iters, kept, nc
    held, tips, force, moment = equilibrium(robot, ws, theta, nv, opts[OPT_FRICTION])
    out_f[PIN_FORCE], out_f[PIN_MOMENT] = force, moment
    if tips:
        return S_TIPPED, iters, kept, nc
    if not held:
        return S_SLIDES, iters, kept, nc
    return S_REST, iters, kept, nc


@numba.njit(cache=True, nogil=True)
def solve_rows(robot, grid, states, opts, vertex_capacity, lo, hi, out):
    """`solve_state` over the rows lo..hi-1 of ``states`` (N, 3) with one workspace; releases the
    GIL, so threads run disjoint row ranges of one batch in parallel.

    ``out`` is a tuple (out_f (N, N_FLOAT), out_bogie (N, nb), out_flip (N, nf), out_flag (N, nf)
    int8, contacts (N, K, 3), n_contacts (N, 2) int64 kept/found, status (N,) int64, steps (N,)
    int64); every row writes only its own entries.
    """
    out_f, out_bogie, out_flip, out_flag, contacts, n_contacts, status, steps = out
    ws = new_workspace(robot, vertex_capacity)
    for i in range(lo, hi):
        s, it, kept, found = solve_state(robot, grid, (states[i, 0], states[i, 1], states[i, 2]), opts, ws,
                                         (out_f[i], out_bogie[i], out_flip[i], out_flag[i], contacts[i]))
        status[i] = s
        steps[i] = it
        n_contacts[i, 0] = kept
        n_contacts[i, 1] = found
