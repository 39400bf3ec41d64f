"""Algorithm 2 solved geometrically: each flipper's first-contact angle (numba kernels).

With the chassis at rest, flipper k turns from its start angle towards the ground (alpha grows,
tip down) until its hull first touches the DEM's surface, or reaches its limit. The hull is the
one MuJoCo collides (`tracktrav.robot.geometry.flipper_hull_vertices`): a convex side profile
(the hull of two polygonal wheels) extruded over the flipper's width. Against the triangulated
surface the first contact is either

- a terrain vertex entering the hull: exact and closed-form, since in the flipper frame the vertex
  turns on a circle about the hinge and the profile meets that circle in one arc (`entry_angle`), or
- a corner of the hull reaching a triangle: the earliest root of the corners' smallest gap, found
  by safe advancement (no corner can move faster than its hinge radius times (1 + slope)) with
  Newton steps, then bracketed (Illinois) to `ANGLE_TOL`.

Only an edge of the hull crossing an edge of the surface between corners and vertices is not
tested; the hull's corners are at most a few centimetres apart, so that residual is small (the
tests measure it against MuJoCo's collision of the same hull).
"""

from __future__ import annotations

import math

import numba

from ..terrain.surface import surface_height_gradient

#: first-contact angles are bracketed to this width, radians.
ANGLE_TOL = 1e-7
#: a hull corner this close to the surface (m) touches it.
TOUCH_GAP = 1e-9
#: cap on advancement and bracketing steps per flipper.
MAX_STEPS = 256

#: flags of `first_contact`
FREE, CONTACT, AT_LIMIT = 0, 1, 2


@numba.njit(cache=True, nogil=True)
def flipper_frame(robot, k, R, T, cq, sq, Af, cf):
    """World frame of flipper k at alpha = 0: world = cf + Af @ Ry(alpha) @ p for a flipper-frame p.

    Af (3, 3) = R @ R_parent @ mount (the mount turns a backward flipper by pi about z); cf (3,) is
    the pivot in the world.
    """
    root = robot.flip_root[k]
    off = robot.flip_offset[k]
    d = robot.flip_dir[k]
    if root < 0:
        p0, p1, p2 = off[0], off[1], off[2]
        for r in range(3):
            Af[r, 0] = d * R[r, 0]
            Af[r, 1] = d * R[r, 1]
            Af[r, 2] = R[r, 2]
    else:
        c, s = cq[root], sq[root]
        piv = robot.bogie_pivot[root]
        p0 = piv[0] + c * off[0] + s * off[2]
        p1 = piv[1] + off[1]
        p2 = piv[2] - s * off[0] + c * off[2]
        for r in range(3):  # R @ Ry(q) @ diag(d, d, 1)
            Af[r, 0] = d * (R[r, 0] * c - R[r, 2] * s)
            Af[r, 1] = d * R[r, 1]
            Af[r, 2] = R[r, 0] * s + R[r, 2] * c
    for r in range(3):
        cf[r] = T[r] + R[r, 0] * p0 + R[r, 1] * p1 + R[r, 2] * p2


@numba.njit(cache=True, nogil=True)
def corner_gaps(corners, grid, alpha, Af, cf, slope, at, reach, horizon):
    """Gaps above the surface of a flipper's hull corners at angle alpha.

    Parameters
    ----------
    corners : ndarray (C, 3), the corners in the flipper frame that turning moves (off the pivot wheel).
    grid : TerrainGrid; alpha : rad; Af, cf : the flipper's frame (`flipper_frame`).
    slope : bound of the terrain's slope |grad h| there.
    at, reach : ndarray (>= C,): corner i was last evaluated at angle at[i], and cannot reach the
        surface within reach[i] rad of it (its gap over its hinge radius times 1 + slope); corners
        still more than ``horizon`` rad inside that range are skipped, the others evaluated and
        their ranges renewed. Set reach < 0 to evaluate every corner.
    horizon : rad, the turn the caller expects to take next (so skipped corners never cap it).

    Returns
    -------
    (smallest gap m of the evaluated corners, its derivative by alpha m/rad, the turn from alpha in
    rad that no corner can reach the surface within): NaN when a corner is off the terrain.
    """
    ca, sa = math.cos(alpha), math.sin(alpha)
    gmin = math.inf
    dmin = 0.0
    safe = math.inf
    for i in range(corners.shape[0]):
        left = reach[i] - abs(alpha - at[i])
        if left > horizon:
            safe = min(safe, left)
            continue
        p = corners[i]
        u0, u1, u2 = ca * p[0] + sa * p[2], p[1], -sa * p[0] + ca * p[2]
        wx = cf[0] + Af[0, 0] * u0 + Af[0, 1] * u1 + Af[0, 2] * u2
        wy = cf[1] + Af[1, 0] * u0 + Af[1, 1] * u1 + Af[1, 2] * u2
        wz = cf[2] + Af[2, 0] * u0 + Af[2, 1] * u1 + Af[2, 2] * u2
        h, hx, hy = surface_height_gradient(grid.heights, grid.origin_x, grid.origin_y, grid.inv_res, wx, wy)
        if h != h:
            return math.nan, math.nan, math.nan
        g = wz - h
        r = g / (math.sqrt(p[0] * p[0] + p[2] * p[2]) * (1.0 + slope))
        at[i], reach[i] = alpha, r
        safe = min(safe, r)
        if g < gmin:
            d0, d2 = -sa * p[0] + ca * p[2], -ca * p[0] - sa * p[2]  # d(Ry(alpha) p)/dalpha
            gmin = g
            dmin = ((Af[2, 0] - hx * Af[0, 0] - hy * Af[1, 0]) * d0 + (Af[2, 2] - hx * Af[0, 2] - hy * Af[1, 2]) * d2)
    return gmin, dmin, safe


@numba.njit(cache=True, nogil=True)
def profile_half_angle(ch, rho):
    """Half-width (rad) of the arc in which the circle of radius rho about the hinge meets a
    flipper's side profile (symmetric about its axis), given its upper chain ``ch`` (C, 2) from the
    tip to the back (`RobotArrays.flip_chain`); pi inside the profile's inner radius, -1 beyond its tip."""
    if rho * rho >= ch[0, 0] ** 2 + ch[0, 1] ** 2:
        return -1.0
    for j in range(1, ch.shape[0]):
        qx, qz = ch[j, 0], ch[j, 1]
        if qx * qx + qz * qz < rho * rho:
            px, pz = ch[j - 1, 0], ch[j - 1, 1]
            ex, ez = qx - px, qz - pz
            a = ex * ex + ez * ez
            bb = px * ex + pz * ez
            cc = px * px + pz * pz - rho * rho
            t = (-bb - math.sqrt(max(bb * bb - a * cc, 0.0))) / a
            return math.atan2(pz + t * ez, px + t * ex)
    return math.pi


@numba.njit(cache=True, nogil=True)
def entry_angle(robot, grid, k, alpha0, Af, cf, out_vertex):
    """Smallest alpha >= alpha0 at which a terrain vertex enters flipper k's hull (rad, inf if none).

    A vertex at hinge-frame polar angle phi and radius rho is inside the hull at alpha when
    |wrap(phi + alpha)| <= `profile_half_angle`(rho) and it lies within the flipper's width. The
    entering vertex goes to ``out_vertex`` (3,).
    """
    chain = robot.flip_chain[robot.flip_cidx[k]:robot.flip_cidx[k + 1]]
    r_tip = math.sqrt(chain[0, 0] ** 2 + chain[0, 1] ** 2)
    half_w = robot.flip_half_width[k]
    heights = grid.heights
    rows, cols = heights.shape
    fx = (cf[0] - grid.origin_x) * grid.inv_res
    fy = (cf[1] - grid.origin_y) * grid.inv_res
    rc = r_tip * grid.inv_res
    best = math.inf
    two_pi = 2.0 * math.pi
    # only vertices within the flipper's width can enter: |q1| <= half_w, and a vertex that can enter
    # is within r_tip of the pivot, so |a dx + b dy| <= half_w + |Af[2, 1]| r_tip (a, b = Af[0:2, 1])
    la, lb = Af[0, 1], Af[1, 1]
    band = half_w + abs(Af[2, 1]) * r_tip
    for i in range(max(0, int(math.ceil(fy - rc))), min(rows - 1, int(math.floor(fy + rc))) + 1):
        dy = grid.origin_y + i * grid.resolution - cf[1]
        j_lo, j_hi = fx - rc, fx + rc
        if abs(la) > 1e-9:
            e0, e1 = (-band - lb * dy) / la, (band - lb * dy) / la
            j_lo = max(j_lo, fx + min(e0, e1) * grid.inv_res)
            j_hi = min(j_hi, fx + max(e0, e1) * grid.inv_res)
        elif abs(lb * dy) > band:
            continue
        for j in range(max(0, int(math.ceil(j_lo))), min(cols - 1, int(math.floor(j_hi))) + 1):
            h = heights[i, j]
            if h != h:
                continue
            dx = grid.origin_x + j * grid.resolution - cf[0]
            dz = h - cf[2]
            q1 = Af[0, 1] * dx + Af[1, 1] * dy + Af[2, 1] * dz
            if abs(q1) > half_w:
                continue
            q0 = Af[0, 0] * dx + Af[1, 0] * dy + Af[2, 0] * dz
            q2 = Af[0, 2] * dx + Af[1, 2] * dy + Af[2, 2] * dz
            rho = math.sqrt(q0 * q0 + q2 * q2)
            beta = profile_half_angle(chain, rho)
            if beta < 0.0 or beta >= math.pi:
                continue  # beyond the tip, or inside the pivot wheel (which turning maps onto itself)
            psi = math.atan2(q2, q0) + alpha0
            psi -= two_pi * math.floor((psi + math.pi) / two_pi)  # wrap to [-pi, pi)
            if abs(psi) <= beta:
                a = alpha0
            else:
                a = alpha0 + ((-beta - psi) % two_pi)
            if a < best:
                best = a
                out_vertex[0], out_vertex[1], out_vertex[2] = dx + cf[0], dy + cf[1], h
    return best


@numba.njit(cache=True, nogil=True)
def first_contact(robot, grid, k, slope, Af, cf, vertex, at, reach):
    """Algorithm 2 for flipper k: (angle rad, flag FREE / CONTACT / AT_LIMIT, vertex_contact).

    The angle is exact to `ANGLE_TOL` (the hull touches the surface, penetrating it by at most
    its tip radius times `ANGLE_TOL`); ``vertex_contact`` tells whether a terrain vertex (written to
    ``vertex``) made the contact. NaN angle when a corner leaves the known terrain. ``at``,
    ``reach``: scratch of `corner_gaps`, one entry per corner.
    """
    a0 = robot.flip_start[k]
    a_hi = robot.flip_hi[k]
    a_vert = entry_angle(robot, grid, k, a0, Af, cf, vertex)
    a_lim = min(a_hi, a_vert)
    # the pivot wheel's corners turn onto each other: in contact at the start or never first
    v0, v1 = robot.flip_vidx[k], robot.flip_vidx[k + 1]
    n_pivot = robot.flip_pivot_corners[k]
    for i in range(v1 - v0):
        reach[i] = -1.0
    g_pivot, _, _ = corner_gaps(robot.flip_verts[v0:v0 + n_pivot], grid, a0, Af, cf, slope, at, reach, 0.0)
    for i in range(v1 - v0):
        reach[i] = -1.0
    corners = robot.flip_verts[v0 + n_pivot:v1]
    g, d, safe = corner_gaps(corners, grid, a0, Af, cf, slope, at, reach, 0.0)
    if g != g or g_pivot != g_pivot:
        return math.nan, FREE, False
    if g <= TOUCH_GAP or g_pivot <= TOUCH_GAP:
        return a0, CONTACT, False
    lo, g_lo = a0, g
    hi, g_hi = math.nan, math.nan
    for _ in range(MAX_STEPS):
        step = safe
        if d < 0.0:
            step = max(safe, min(-g_lo / d, 16.0 * safe))
        b = min(lo + step, a_lim)
        gb, db, safe = corner_gaps(corners, grid, b, Af, cf, slope, at, reach, 2.0 * step)
        if gb != gb:
            return math.nan, FREE, False
        if gb <= TOUCH_GAP:
            hi, g_hi = b, gb
            break
        if b >= a_lim:
            if a_vert <= a_hi:
                return a_vert, CONTACT, True
            return a_hi, AT_LIMIT, False
        lo, g_lo, d = b, gb, db
    if hi != hi:  # advancement capped: report the last free angle as a contact to be safe
        return lo, CONTACT, False
    if g_hi > -TOUCH_GAP:
        return hi, CONTACT, False
    # Illinois (regula falsi with halving) on [lo, hi]: g_lo > 0 >= g_hi
    side = 0
    for _ in range(MAX_STEPS):
        if hi - lo <= ANGLE_TOL:
            break
        m = (lo * g_hi - hi * g_lo) / (g_hi - g_lo)
        if not (lo < m < hi):
            m = 0.5 * (lo + hi)
        gm, _, _ = corner_gaps(corners, grid, m, Af, cf, slope, at, reach, hi - lo)
        if gm != gm:
            return math.nan, FREE, False
        if gm <= TOUCH_GAP:
            hi, g_hi = m, gm
            if gm > -TOUCH_GAP:
                break
            if side == -1:
                g_lo *= 0.5
            side = -1
        else:
            lo, g_lo = m, gm
            if side == 1:
                g_hi *= 0.5
            side = 1
    return hi, CONTACT, False
