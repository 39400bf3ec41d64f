"""Algorithm 2 solved geometrically: each flipper's exact first-contact angle (numba kernels).

With the chassis at rest, flipper k turns from its start angle towards the ground (alpha grows,
tip down) until its hull first touches the DEM's surface, or reaches its limit. The hull is the
one MuJoCo collides (`tracktrav.robot.geometry.flipper_hull_vertices`): a convex side profile P
(the hull of two polygonal wheels, in the flipper's x-z plane) extruded over the flipper's width,
|y| <= w / 2. The surface is MuJoCo's triangulation of the DEM (`tracktrav.terrain.surface`).

**The grazing rule.** A flipper is in contact at alpha when its hull comes within `GRAZE` of the
surface measured vertically: some hull point (x, y, z) has z <= h(x, y) + GRAZE. That is, it
touches the surface raised by GRAZE (its Euclidean distance to the surface is then at most
GRAZE). Algorithm 2 stops at the first such alpha >= the start; the physics' geometric Algorithm 2
shares this kernel, its MuJoCo loop and the tests collide with the height field raised by GRAZE.

**Exact first contact.** In the hinge frame (the flipper frame at alpha = 0, hinge along y) every
point of the fixed surface stays put while the hull turns about y, so every hull vertex moves on
a circle in its side plane y = +-w/2 and every extrusion edge (a profile vertex times the width)
on a cylinder about the hinge. A turning convex prism first meets a triangulated surface at one
of finitely many feature pairs, each a closed-form angle:

(i) a terrain vertex (|y| <= w/2) meets the profile's boundary: intersect the vertex's circle about
    the hinge with the profile's edges;
(ii) a terrain edge meets a profile edge: the edge's crossing of a side plane y = +-w/2 is a fixed
    point of that plane, tested as in (i);
(iii) a terrain edge meets an extrusion edge: the edge's points at that edge's hinge radius, with
    |y| <= w/2 (a quadratic), are reached when the edge's polar angle comes round to them;
(iv) a hull vertex meets a terrain triangle: the triangle's cross-section in the vertex's side plane
    is a segment; intersect the vertex's circle with it.

Every candidate is an angle at which the hull touches the surface, and the first touch is among
them, so their minimum over alpha >= start is the first contact, exact to rounding (no step, no
bisection). A hull already overlapping the raised surface at the start (a corner below it, a hull
edge dipping below it, or a terrain vertex inside the hull) is in contact there.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..terrain.surface import grid_height

#: the grazing rule: a hull within this vertical distance (m) of the surface touches it.
GRAZE = 1e-4

#: flags of `first_contact`
FREE, CONTACT, AT_LIMIT = 0, 1, 2

TWO_PI = 2.0 * math.pi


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
def segment_gap(grid, ax, ay, az, bx, by, bz):
    """(gap, u): the smallest height (m) of the segment a -> b (world) above the DEM's surface and
    where, a + u (b - a); NaN gap where it leaves the known terrain. Along the segment the surface
    is linear between its crossings of the triangles' edges (the grid lines and the cells'
    diagonals), so the minimum is at an end or a crossing."""
    ox, oy, inv = grid.origin_x, grid.origin_y, grid.inv_res
    ga = az - grid_height(grid, ax, ay)
    gb = bz - grid_height(grid, bx, by)
    if ga != ga or gb != gb:
        return math.nan, 0.0
    gmin, umin = (ga, 0.0) if ga <= gb else (gb, 1.0)
    fx0, fy0 = (ax - ox) * inv, (ay - oy) * inv
    fx1, fy1 = (bx - ox) * inv, (by - oy) * inv
    for axis in range(3):  # x = j, y = i, x - y = j - i (the diagonals)
        if axis == 0:
            u0, u1 = fx0, fx1
        elif axis == 1:
            u0, u1 = fy0, fy1
        else:
            u0, u1 = fx0 - fy0, fx1 - fy1
        if u1 == u0:
            continue
        for c in range(int(math.ceil(min(u0, u1))), int(math.floor(max(u0, u1))) + 1):
            t = (c - u0) / (u1 - u0)
            if 0.0 < t < 1.0:
                x, y = ax + t * (bx - ax), ay + t * (by - ay)
                g = az + t * (bz - az) - grid_height(grid, x, y)
                if g != g:
                    return math.nan, 0.0
                if g < gmin:
                    gmin, umin = g, t
    return gmin, umin


@numba.njit(cache=True, nogil=True)
def _turn(p0, p2, e0, e2, span, cos_span):
    """Counter-clockwise angle (rad, [0, 2 pi)) from p to e in the x-z plane (|p| = |e|): the turn
    after which a hull feature now at e reaches the fixed point now at p. ``inf`` when it is not
    below ``span`` (tested without atan2 while span <= pi)."""
    cr = p0 * e2 - p2 * e0  # in the flipper frame a fixed point turns counter-clockwise as alpha grows
    dt = p0 * e0 + p2 * e2
    if span <= math.pi:
        if cr < 0.0 or dt < (p0 * p0 + p2 * p2) * cos_span:
            return math.inf
    t = math.atan2(cr, dt)
    if t < 0.0:
        t += TWO_PI
    return t


@numba.njit(cache=True, nogil=True)
def _circle_roots(ax, az, bx, bz, r2):
    """Parameters u0 <= u1 where the line a + u (b - a) meets the circle |x| = sqrt(r2) about the
    origin (NaN, NaN when it misses)."""
    dx, dz = bx - ax, bz - az
    A = dx * dx + dz * dz
    if A <= 0.0:
        return math.nan, math.nan
    B = ax * dx + az * dz
    C = ax * ax + az * az - r2
    disc = B * B - A * C
    if disc < 0.0:
        return math.nan, math.nan
    sq = math.sqrt(disc)
    return (-B - sq) / A, (-B + sq) / A


@numba.njit(cache=True, nogil=True)
def _start_overlap(grid, chain, n_chain, half_w, a0, Af, cf, slope, world, witness):
    """Whether the hull at its start angle a0 overlaps the surface raised by `GRAZE` through a
    corner below it or a hull edge dipping below it (1 yes, 0 no, -1 off the known terrain). With
    the terrain vertices inside the hull (tested by `first_contact`) that is every way a convex
    hull can meet the solid under a triangulated surface.

    ``world`` : scratch (>= 4 n_chain, 4): the corners in the world and their gaps. ``witness``
    (3,) out: on overlap, the surface's point (world, m) under the hull point found within GRAZE.
    """
    ca, sa = math.cos(a0), math.sin(a0)
    n = 2 * n_chain - 2  # the profile's corners: the chain, then its mirror image without its ends
    longest = 0.0
    for i in range(n):
        if i < n_chain:
            px, pz = chain[i, 0], chain[i, 1]
        else:
            px, pz = chain[2 * n_chain - 2 - i, 0], -chain[2 * n_chain - 2 - i, 1]
        u0, u2 = ca * px + sa * pz, -sa * px + ca * pz
        for face in range(2):
            u1 = -half_w if face == 0 else half_w
            c = 2 * i + face
            for r in range(3):
                world[c, r] = cf[r] + Af[r, 0] * u0 + Af[r, 1] * u1 + Af[r, 2] * u2
            h = grid_height(grid, world[c, 0], world[c, 1])
            g = world[c, 2] - GRAZE - h
            if g != g:
                return -1
            if g <= 0.0:
                witness[0], witness[1], witness[2] = world[c, 0], world[c, 1], h
                return 1
            world[c, 3] = g
    for i in range(n):
        j = (i + 1) % n
        for e in range(3):  # along the profile on both faces, and across the width
            a, b = (2 * i, 2 * j) if e == 0 else ((2 * i + 1, 2 * j + 1) if e == 1 else (2 * i, 2 * i + 1))
            half_length = 0.5 * math.hypot(world[b, 0] - world[a, 0], world[b, 1] - world[a, 1])
            longest = max(longest, half_length)
            if min(world[a, 3], world[b, 3]) > slope * half_length:
                continue  # the surface rises at most slope x half the length above the ends' chord
            g, u = segment_gap(grid, world[a, 0], world[a, 1], world[a, 2] - GRAZE, world[b, 0], world[b, 1],
                               world[b, 2] - GRAZE)
            if g != g:
                return -1
            if g <= 0.0:
                x = world[a, 0] + u * (world[b, 0] - world[a, 0])
                y = world[a, 1] + u * (world[b, 1] - world[a, 1])
                witness[0], witness[1], witness[2] = x, y, grid_height(grid, x, y)
                return 1
    return 0


#: bound (rad) of the error of `_fast_atan2` (1.7e-6 measured over [0, 1]), padded
FAST_ATAN_ERR = 1e-5


@numba.njit(cache=True, nogil=True)
def _fast_atan2(y, x):
    """atan2(y, x) within `FAST_ATAN_ERR` (a degree-11 odd polynomial on [0, 1] and the octants):
    the culls' angles only, never a contact angle."""
    ax, ay = abs(x), abs(y)
    if ax == 0.0 and ay == 0.0:
        return 0.0
    swap = ay > ax
    t = ax / ay if swap else ay / ax
    t2 = t * t
    r = t * (0.99997726 + t2 * (-0.33262347 + t2 * (0.19354346 + t2 * (-0.11643287 + t2 * (0.05265332
                                                                                          - t2 * 0.01172120)))))
    if swap:
        r = 0.5 * math.pi - r
    if x < 0.0:
        r = math.pi - r
    return -r if y < 0.0 else r


#: slots of a terrain vertex in `first_contact`'s row buffers
_Q0, _Q1, _Q2, _P0, _P2, _PSI, _RHO, _SIDE, _OK = range(9)


@numba.njit(cache=True, nogil=True)
def _fill_row(grid, i, j_lo, j_hi, jb, Af, cf, start, B, r):
    """Row i's vertices j_lo..j_hi (raised by GRAZE) into B[r] (at j - jb): hinge frame q, the same
    turned to the start angle (p, its polar angle psi and radius), the side of the width's slab
    (-1, 0 inside, 1) and whether it is known (1.0) or not (0.0). Indexed in place: a row view
    per vertex costs a reference count. ``start`` = (cos, sin) of the start angle and the half width."""
    ca, sa, half_w = start
    heights, r0, c0 = grid.heights, grid.row0, grid.col0
    for c in range(B.shape[1]):
        B[r, c, _OK] = 0.0
    dy = grid.origin_y + i * grid.resolution - cf[1]  # i, j count in the grid's frame (`TerrainGrid`)
    for j in range(j_lo, j_hi + 1):
        h = heights[i - r0, j - c0]
        if h != h:
            continue
        dx = grid.origin_x + j * grid.resolution - cf[0]
        dz = h + GRAZE - cf[2]
        q0 = Af[0, 0] * dx + Af[1, 0] * dy + Af[2, 0] * dz
        q1 = Af[0, 1] * dx + Af[1, 1] * dy + Af[2, 1] * dz
        q2 = Af[0, 2] * dx + Af[1, 2] * dy + Af[2, 2] * dz
        c = j - jb
        B[r, c, _Q0], B[r, c, _Q1], B[r, c, _Q2] = q0, q1, q2
        p0, p2 = ca * q0 - sa * q2, sa * q0 + ca * q2
        B[r, c, _P0], B[r, c, _P2] = p0, p2
        B[r, c, _PSI] = _fast_atan2(p2, p0)
        B[r, c, _RHO] = math.sqrt(p0 * p0 + p2 * p2)
        B[r, c, _SIDE] = -1.0 if q1 < -half_w else (1.0 if q1 > half_w else 0.0)
        B[r, c, _OK] = 1.0


@numba.njit(cache=True, nogil=True)
def _row_range(grid, i, fx, rc, cf, band_cut, back_cut):
    """Columns (j_lo, j_hi) of row i that `first_contact` visits: within rc cells of the pivot
    (horizontally), in the band |la dx + lb dy| <= band and, if ``forward``, ka dx + kb dy >= -back
    (m); ``band_cut`` = (la, lb, band), ``back_cut`` = (forward, ka, kb, back)."""
    la, lb, band = band_cut
    forward, ka, kb, back = back_cut
    dy = grid.origin_y + i * grid.resolution - cf[1]
    di = dy * grid.inv_res
    if di * di >= rc * rc:
        return 1, 0
    chord = math.sqrt(rc * rc - di * di)  # the disc of radius rc cells about the pivot
    j_lo, j_hi = fx - chord, fx + chord
    if abs(la) > 1e-9:
        e0, e1 = (-band - lb * dy) / la, (band - lb * dy) / la
        j_lo = max(j_lo, fx + min(e0, e1) * grid.inv_res)
        j_hi = min(j_hi, fx + max(e0, e1) * grid.inv_res)
    elif abs(lb * dy) > band:
        return 1, 0
    if forward:
        if abs(ka) > 1e-9:
            e0 = (-back - kb * dy) / ka
            if ka > 0.0:
                j_lo = max(j_lo, fx + e0 * grid.inv_res)
            else:
                j_hi = min(j_hi, fx + e0 * grid.inv_res)
        elif kb * dy < -back:
            return 1, 0
    return int(math.ceil(j_lo)), int(math.floor(j_hi))


@numba.njit(cache=True, nogil=True)
def _reachable(B, feature, n, z_max, r_max, span):
    """Whether the hull, turning by at most ``span`` from the start, can reach the feature with the
    vertices B[ra, ca], B[rb, cb] (and B[rc, cc] if n == 3) (rows of `_fill_row`): a conservative
    test on their polar angles and radii.

    Beyond the radius z_max (the profile's largest |z|) every hull point lies within asin(z_max /
    rho) <= pi z_max / (2 rho) of the flipper's axis, so a fixed point there is reached within the
    turn only if its angle at the start lies in [-beta - span, beta]. The feature's points lie
    within its vertices' angular range and no nearer the hinge than rho_min cos(range / 2) (bounded
    below by 1 - range^2 / 8). ``feature`` = (ra, ca, rb, cb, rc, cc).
    """
    ra, ca, rb, cb, rc, cc = feature
    lo, hi = B[ra, ca, _PSI], B[ra, ca, _PSI]
    r = B[ra, ca, _RHO]
    if n >= 2:
        lo, hi = min(lo, B[rb, cb, _PSI]), max(hi, B[rb, cb, _PSI])
        r = min(r, B[rb, cb, _RHO])
    if n >= 3:
        lo, hi = min(lo, B[rc, cc, _PSI]), max(hi, B[rc, cc, _PSI])
        r = min(r, B[rc, cc, _RHO])
    lo -= FAST_ATAN_ERR  # the vertices' angles come from `_fast_atan2`
    hi += FAST_ATAN_ERR
    width = hi - lo
    if width >= 0.5 * math.pi:
        return True  # wide, or across the back of the hinge: not worth bounding
    r *= 1.0 - 0.125 * width * width  # <= cos(width / 2)
    if r >= r_max:
        return False
    if r <= z_max:
        return True
    beta = 0.5 * math.pi * z_max / r
    t1, t2 = -beta - span, beta
    for shift in range(-1, 2):
        if lo <= t2 + shift * TWO_PI and t1 + shift * TWO_PI <= hi:
            return True
    return False


@numba.njit(cache=True, nogil=True)
def _chain_radii(chain, at, reach):
    """The profile chain's radii from the hinge into ``at`` (m) and their squares into ``reach``;
    returns (r_in2, z_max): the square of the profile's inner radius (its nearest point to the
    hinge, m^2) and its largest z (m)."""
    nc = chain.shape[0]
    r_in2 = math.inf
    z_max = 0.0
    for i in range(nc):
        at[i] = math.sqrt(chain[i, 0] ** 2 + chain[i, 1] ** 2)
        reach[i] = at[i] * at[i]
        z_max = max(z_max, chain[i, 1])
    for i in range(nc - 1):
        ex, ez = chain[i + 1, 0] - chain[i, 0], chain[i + 1, 1] - chain[i, 1]
        u = min(max(-(chain[i, 0] * ex + chain[i, 1] * ez) / (ex * ex + ez * ez), 0.0), 1.0)
        r_in2 = min(r_in2, (chain[i, 0] + u * ex) ** 2 + (chain[i, 1] + u * ez) ** 2)
    return r_in2, z_max


# inlined (numba IR): as a call per cell, Algorithm 2 took 12-14 % longer (51 against 45 us per state)
@numba.njit(cache=True, nogil=True, inline="always")
def _cell_candidates(chain, at, reach, B, cur, nxt, c0, prof, found):
    """Algorithm 2's candidates of one DEM cell (`first_contact`'s (i)-(iv)): its vertex 00 (row
    ``cur``, column ``c0`` of the row buffer ``B``), the edges 00-01, 00-10, 00-11 and the
    triangles (00, 01, 11), (00, 11, 10), each against the hull turning from ``a0``.

    prof : (a0, half_w, r_max, r_max2, r_in2, z_max) of the flipper's profile (rad, m, m, m^2, m^2, m).
    found : (best, span, cos_span, bq0, bq1, bq2): the first contact so far (rad, rad, -, and its
        hinge-frame point, m), lowered here where the hull touches this cell sooner.

    Returns (at_start, best, span, cos_span, bq0, bq1, bq2); ``at_start``: the vertex lies inside
    the hull at the start (a contact at ``a0`` at the vertex; the rest is then unchanged).
    """
    a0, half_w, r_max, r_max2, r_in2, z_max = prof
    best, span, cos_span, bq0, bq1, bq2 = found
    # (i) the vertex against the profile's boundary (|y| <= w/2)
    if B[cur, c0, _SIDE] == 0.0 and B[cur, c0, _RHO] < r_max:
        rho2 = B[cur, c0, _RHO] * B[cur, c0, _RHO]
        if rho2 <= r_in2 or _inside(chain, B[cur, c0, _P0], B[cur, c0, _P2]):
            return True, best, span, cos_span, bq0, bq1, bq2  # overlapping at the start
        if _reachable(B, (cur, c0, cur, c0, cur, c0), 1, z_max, r_max, span):
            t = _point_vs_profile(chain, at, reach, B[cur, c0, _P0], B[cur, c0, _P2], rho2, span, cos_span)
            if a0 + t < best:
                best = a0 + t
                span, cos_span = best - a0, math.cos(best - a0)
                bq0, bq1, bq2 = B[cur, c0, _Q0], B[cur, c0, _Q1], B[cur, c0, _Q2]
    # the edges 00-01, 00-10, 00-11
    for e in range(3):
        r_e = cur if e == 0 else nxt
        c_e = c0 if e == 1 else c0 + 1
        if B[r_e, c_e, _OK] == 0.0 or (B[cur, c0, _SIDE] == B[r_e, c_e, _SIDE] and B[cur, c0, _SIDE] != 0.0):
            continue  # unknown, or beside the width's slab
        if not _reachable(B, (cur, c0, r_e, c_e, r_e, c_e), 2, z_max, r_max, span):
            continue
        # (ii) crossings of the side planes against the profile's boundary
        for face in range(2):
            s = -half_w if face == 0 else half_w
            da, db = B[cur, c0, _Q1] - s, B[r_e, c_e, _Q1] - s
            if (da < 0.0) == (db < 0.0) or da == db:
                continue
            u = da / (da - db)
            x0 = B[cur, c0, _P0] + u * (B[r_e, c_e, _P0] - B[cur, c0, _P0])
            x2 = B[cur, c0, _P2] + u * (B[r_e, c_e, _P2] - B[cur, c0, _P2])
            rho2 = x0 * x0 + x2 * x2
            if rho2 >= r_max2 or rho2 <= r_in2:
                continue  # beyond the tip, or inside at every angle (then overlapping at the start)
            t = _point_vs_profile(chain, at, reach, x0, x2, rho2, span, cos_span)
            if a0 + t < best:
                best = a0 + t
                span, cos_span = best - a0, math.cos(best - a0)
                bq0 = B[cur, c0, _Q0] + u * (B[r_e, c_e, _Q0] - B[cur, c0, _Q0])
                bq1 = s
                bq2 = B[cur, c0, _Q2] + u * (B[r_e, c_e, _Q2] - B[cur, c0, _Q2])
        # (iii) the part with |y| <= w/2 against the extrusion edges
        u_lo, u_hi = 0.0, 1.0
        d1 = B[r_e, c_e, _Q1] - B[cur, c0, _Q1]
        if d1 != 0.0:
            ua, ub = (-half_w - B[cur, c0, _Q1]) / d1, (half_w - B[cur, c0, _Q1]) / d1
            u_lo, u_hi = max(u_lo, min(ua, ub)), min(u_hi, max(ua, ub))
        if u_lo > u_hi:
            continue
        t, u = _segment_vs_corners(chain, reach, B[cur, c0, _P0], B[cur, c0, _P2], B[r_e, c_e, _P0],
                                   B[r_e, c_e, _P2], u_lo, u_hi, span)
        if a0 + t < best:
            best = a0 + t
            span, cos_span = best - a0, math.cos(best - a0)
            bq0 = B[cur, c0, _Q0] + u * (B[r_e, c_e, _Q0] - B[cur, c0, _Q0])
            bq1 = B[cur, c0, _Q1] + u * (B[r_e, c_e, _Q1] - B[cur, c0, _Q1])
            bq2 = B[cur, c0, _Q2] + u * (B[r_e, c_e, _Q2] - B[cur, c0, _Q2])
    # (iv) the triangles (00, 01, 11) and (00, 11, 10): cross-sections in the side planes
    if B[nxt, c0 + 1, _OK] == 0.0:
        return False, best, span, cos_span, bq0, bq1, bq2
    for tri in range(2):
        rb, cb = (cur, c0 + 1) if tri == 0 else (nxt, c0 + 1)
        rcc, ccc = (nxt, c0 + 1) if tri == 0 else (nxt, c0)
        if B[rb, cb, _OK] == 0.0 or B[rcc, ccc, _OK] == 0.0:
            continue
        lo_side = min(B[cur, c0, _Q1], min(B[rb, cb, _Q1], B[rcc, ccc, _Q1]))
        hi_side = max(B[cur, c0, _Q1], max(B[rb, cb, _Q1], B[rcc, ccc, _Q1]))
        for face in range(2):
            s = -half_w if face == 0 else half_w
            if s < lo_side or s > hi_side:
                continue
            if not _reachable(B, (cur, c0, rb, cb, rcc, ccc), 3, z_max, r_max, span):
                break
            t, w0, w1, w2 = _triangle_section(chain, reach, B, (cur, c0, rb, cb, rcc, ccc), s, span)
            if a0 + t < best:
                best = a0 + t
                span, cos_span = best - a0, math.cos(best - a0)
                bq0, bq1, bq2 = w0, w1, w2
    return False, best, span, cos_span, bq0, bq1, bq2


@numba.njit(cache=True, nogil=True)
def first_contact(robot, grid, k, slope, Af, cf, vertex, at, reach):
    """Algorithm 2 for flipper k: (angle rad, flag CONTACT / AT_LIMIT, point_found).

    The angle is the first alpha >= the start at which the hull touches the surface raised by
    `GRAZE` (the module's grazing rule), exact to rounding, or the limit. ``point_found`` tells
    whether a point of the surface within GRAZE of the hull was written to ``vertex`` (3,)
    (world, m): the touching point of a contact on the way, a point under the hull's overlap for
    one at the start (always, for a contact). NaN angle when the hull at the start leaves the
    known terrain.

    Parameters
    ----------
    robot : RobotArrays; grid : TerrainGrid; k : the flipper.
    slope : bound of the surface's slope |grad h| within the robot's reach (`footprint_code`).
    Af, cf : the flipper's frame (`flipper_frame`).
    vertex : (3,) out. at, reach : scratch of at least ``C`` entries (C the profile chain's
        corners; a flipper's sampled corners are more): the chain's radii and their squares.
    """
    a0 = robot.flip_start[k]
    a_hi = robot.flip_hi[k]
    chain = robot.flip_chain[robot.flip_cidx[k]:robot.flip_cidx[k + 1]]
    nc = chain.shape[0]
    half_w = robot.flip_half_width[k]
    world = np.empty((4 * nc, 4))
    hit = _start_overlap(grid, chain, nc, half_w, a0, Af, cf, slope, world, vertex)
    if hit < 0:
        return math.nan, FREE, False
    if hit > 0:
        return a0, CONTACT, True
    r_in2, z_max = _chain_radii(chain, at, reach)
    r_max = at[0]
    r_max2 = r_max * r_max
    prof = (a0, half_w, r_max, r_max2, r_in2, z_max)  # the profile, for `_cell_candidates`
    ca, sa = math.cos(a0), math.sin(a0)
    best = a_hi
    span = best - a0
    cos_span = math.cos(span)
    bq0, bq1, bq2 = math.nan, math.nan, math.nan  # the touching point, hinge frame
    heights = grid.heights
    rows, cols = heights.shape
    res = grid.resolution
    # the turning hull stays within R_h of the pivot; a feature that meets it has a point there with
    # |q1| <= w/2, so |la dx + lb dy| <= w/2 + |lc| R_h, and its vertices lie within one cell in x
    # and in y of that point, a cell's diagonal away (la, lb, lc = Af[:, 1], the hinge axis)
    la, lb, lc = Af[0, 1], Af[1, 1], Af[2, 1]
    r_h = math.sqrt(r_max2 + half_w * half_w)
    diag = res * math.sqrt(2.0)
    band = half_w + abs(lc) * r_h + res * (abs(la) + abs(lb))
    # nor can it reach behind the hinge: while the start and the limit are within 90 deg of the
    # axis, every point it reaches has q0 >= -z_max (beyond z_max a hull point is within
    # asin(z_max / rho) of the axis), so its vertices have ka dx + kb dy >= -back (ka, kb, kc =
    # Af[:, 0], the axis at alpha = 0)
    ka, kb, kc = Af[0, 0], Af[1, 0], Af[2, 0]
    forward = abs(a0) <= 0.5 * math.pi and abs(a_hi) <= 0.5 * math.pi
    back = z_max + abs(kc) * r_h + res * (abs(ka) + abs(kb))
    fx = (cf[0] - grid.origin_x) * grid.inv_res
    fy = (cf[1] - grid.origin_y) * grid.inv_res
    rc = (r_h + diag) * grid.inv_res
    # rows and columns in the grid's frame (`TerrainGrid`): the array holds [row0, row0 + rows) x ...
    row0, col0 = grid.row0, grid.col0
    i0 = max(row0, int(math.ceil(fy - rc)))
    i1 = min(row0 + rows - 1, int(math.floor(fy + rc)))
    jb = max(col0, int(math.ceil(fx - rc)))
    je = min(col0 + cols - 1, int(math.floor(fx + rc)))
    if i1 < i0 or je < jb:
        return a_hi, AT_LIMIT, False
    rows_buf = np.empty((2, je - jb + 2, 9))  # rows i and i + 1 of the window (one spare column)
    for r in range(2):
        for c in range(rows_buf.shape[1]):
            rows_buf[r, c, _OK] = 0.0
    lo_c, hi_c = np.empty(2, np.int64), np.empty(2, np.int64)  # each buffer's filled columns
    for i in range(i0, i1 + 1):
        cur, nxt = (i - i0) % 2, (i - i0 + 1) % 2  # row i was row i + 1 of the last pass
        for ii, r in ((i, cur), (i + 1, nxt)):
            if ii == i and i > i0:
                continue
            if ii > i1:
                for c in range(rows_buf.shape[1]):
                    rows_buf[r, c, _OK] = 0.0
                lo_c[r], hi_c[r] = 1, 0
                continue
            j_lo, j_hi = _row_range(grid, ii, fx, rc, cf, (la, lb, band), (forward, ka, kb, back))
            lo_c[r], hi_c[r] = max(jb, j_lo), min(je, j_hi)
            _fill_row(grid, ii, lo_c[r], hi_c[r], jb, Af, cf, (ca, sa, half_w), rows_buf, r)
        B = rows_buf
        for j in range(lo_c[cur], hi_c[cur] + 1):
            c0 = j - jb
            if B[cur, c0, _OK] == 0.0:
                continue
            at_start, best, span, cos_span, bq0, bq1, bq2 = _cell_candidates(
                chain, at, reach, B, cur, nxt, c0, prof, (best, span, cos_span, bq0, bq1, bq2))
            if at_start:
                vertex[0], vertex[1], vertex[2] = _to_world(Af, cf, B[cur, c0, _Q0], B[cur, c0, _Q1], B[cur, c0, _Q2])
                return a0, CONTACT, True
    if bq0 != bq0:
        return a_hi, AT_LIMIT, False
    vertex[0], vertex[1], vertex[2] = _to_world(Af, cf, bq0, bq1, bq2)
    return best, CONTACT, True


@numba.njit(cache=True, nogil=True)
def _to_world(Af, cf, q0, q1, q2):
    """A hinge-frame point of the raised surface as the world point of the surface under it."""
    return (cf[0] + Af[0, 0] * q0 + Af[0, 1] * q1 + Af[0, 2] * q2,
            cf[1] + Af[1, 0] * q0 + Af[1, 1] * q1 + Af[1, 2] * q2,
            cf[2] + Af[2, 0] * q0 + Af[2, 1] * q1 + Af[2, 2] * q2 - GRAZE)


@numba.njit(cache=True, nogil=True)
def _inside(chain, x, z):
    """Whether (x, z) lies strictly inside the convex profile (the chain and its mirror image)."""
    az = abs(z)
    for i in range(chain.shape[0] - 1):
        ex, ez = chain[i + 1, 0] - chain[i, 0], chain[i + 1, 1] - chain[i, 1]
        if ex * (az - chain[i, 1]) - ez * (x - chain[i, 0]) <= 0.0:
            return False  # counter-clockwise chain: the inside is on the left of every edge
    return True


@numba.njit(cache=True, nogil=True)
def _point_vs_profile(chain, radius, radius2, x, z, rho2, span, cos_span):
    """Turn (rad, inf if none below span) after which the profile's boundary first reaches the
    fixed point (x, z) (flipper frame at the start angle): the circle of radius |(x, z)| meets the
    boundary's edges (the chain and its mirror image) at the points that can touch it."""
    best = math.inf
    rho = math.sqrt(rho2)
    for i in range(chain.shape[0] - 1):
        lo = min(radius[i], radius[i + 1])
        if rho > max(radius[i], radius[i + 1]):
            continue
        ax, az, bx, bz = chain[i, 0], chain[i, 1], chain[i + 1, 0], chain[i + 1, 1]
        if rho < lo:
            # the edge's nearest point to the hinge may dip below both ends
            ex, ez = bx - ax, bz - az
            u = -(ax * ex + az * ez) / (ex * ex + ez * ez)
            if not (0.0 < u < 1.0) or (ax + u * ex) ** 2 + (az + u * ez) ** 2 > rho2:
                continue
        u0, u1 = _circle_roots(ax, az, bx, bz, rho2)
        if u0 != u0:
            continue
        for r in range(2):
            u = u0 if r == 0 else u1
            if not (0.0 <= u <= 1.0):
                continue
            ex, ez = ax + u * (bx - ax), az + u * (bz - az)
            for m in range(2):  # the upper chain's point and its mirror image
                t = _turn(x, z, ex, ez if m == 0 else -ez, min(span, best), math.cos(min(span, best)))
                best = min(best, t)
    return best


@numba.njit(cache=True, nogil=True)
def _segment_vs_corners(chain, radius2, ax, az, bx, bz, u_lo, u_hi, span):
    """(turn rad, u): the first turn (inf if none below span) after which a profile corner (a hull
    vertex in a side plane, or an extrusion edge) reaches a point a + u (b - a), u in [u_lo, u_hi],
    of a fixed segment (flipper frame at the start angle, x-z)."""
    best, best_u = math.inf, math.nan
    ex, ez = bx - ax, bz - az
    sx, sz = ax + u_lo * ex, az + u_lo * ez
    fx, fz = ax + u_hi * ex, az + u_hi * ez
    r_hi2 = max(sx * sx + sz * sz, fx * fx + fz * fz)
    A = ex * ex + ez * ez
    r_lo2 = min(sx * sx + sz * sz, fx * fx + fz * fz)
    if A > 0.0:
        u = min(max(-(ax * ex + az * ez) / A, u_lo), u_hi)
        r_lo2 = (ax + u * ex) ** 2 + (az + u * ez) ** 2
    n = chain.shape[0]
    last_r2, u0, u1 = -1.0, math.nan, math.nan
    for i in range(n):
        r2 = radius2[i]
        if r2 < r_lo2 or r2 > r_hi2:
            continue
        if abs(r2 - last_r2) > 1e-12 * r2:  # the pivot wheel's corners share one radius (to rounding)
            u0, u1 = _circle_roots(ax, az, bx, bz, r2)
            last_r2 = r2
        if u0 != u0:
            continue
        for r in range(2):
            u = u0 if r == 0 else u1
            if not (u_lo <= u <= u_hi):
                continue
            px, pz = ax + u * ex, az + u * ez
            for m in range(2 if 0 < i < n - 1 else 1):  # a corner and its mirror image (not the axis' ends)
                cur = min(span, best)
                t = _turn(px, pz, chain[i, 0], chain[i, 1] if m == 0 else -chain[i, 1], cur, math.cos(cur))
                if t < best:
                    best, best_u = t, u
    return best, best_u


@numba.njit(cache=True, nogil=True)
def _triangle_section(chain, radius2, B, feature, s, span):
    """(iv): the triangle of the vertices B[ra, ca], B[rb, cb], B[rc, cc] (rows of `_fill_row`) cut
    by the side plane y = s, against the hull's corners turning in that plane. Returns (turn rad,
    inf if none below span; the touching point in the hinge frame). ``feature`` = (ra, ca, rb, cb, rc, cc)."""
    ra, ca, rb, cb, rc, cc = feature
    n_cut = 0
    ax = az = bx = bz = 0.0
    w0a = w2a = w0b = w2b = 0.0
    for e in range(3):
        rv, cv = (ra, ca) if e == 0 else ((rb, cb) if e == 1 else (rc, cc))
        rw, cw = (rb, cb) if e == 0 else ((rc, cc) if e == 1 else (ra, ca))
        dv, dw = B[rv, cv, _Q1] - s, B[rw, cw, _Q1] - s
        if (dv < 0.0) == (dw < 0.0) or dv == dw:
            continue
        u = dv / (dv - dw)
        px = B[rv, cv, _P0] + u * (B[rw, cw, _P0] - B[rv, cv, _P0])
        pz = B[rv, cv, _P2] + u * (B[rw, cw, _P2] - B[rv, cv, _P2])
        q0 = B[rv, cv, _Q0] + u * (B[rw, cw, _Q0] - B[rv, cv, _Q0])
        q2 = B[rv, cv, _Q2] + u * (B[rw, cw, _Q2] - B[rv, cv, _Q2])
        if n_cut == 0:
            ax, az, w0a, w2a = px, pz, q0, q2
        else:
            bx, bz, w0b, w2b = px, pz, q0, q2
        n_cut += 1
    if n_cut < 2:
        return math.inf, 0.0, 0.0, 0.0
    t, u = _segment_vs_corners(chain, radius2, ax, az, bx, bz, 0.0, 1.0, span)
    if t == math.inf:
        return math.inf, 0.0, 0.0, 0.0
    return t, w0a + u * (w0b - w0a), s, w2a + u * (w2b - w2a)


@numba.njit(cache=True, nogil=True)
def first_contacts(robot, grid, R, T, bogie_angles, slope, tol, overshoot, out_angle, out_flag):
    """Algorithm 2 for every flipper, the chassis and bogies held.

    Each flipper's exact first contact (`first_contact`), reported ``overshoot`` past it (with a
    tolerance) or at the first of the paper's increments at or past it (without), never past the
    limit. The kernel is exact, so the hull is free of the grazing rule's surface at every angle
    before the contact.

    Parameters
    ----------
    robot : RobotArrays; grid : TerrainGrid (world frame).
    R : ndarray (3, 3), T : ndarray (3,): the base frame in the world (base2world), m.
    bogie_angles : ndarray (nb,), rad, in `RobotModel.bogie_tracks` order.
    slope : bound of the surface's slope |grad h| within the robot's reach (`footprint_code`).
    tol : rad, the tolerance; <= 0 for the paper's plain increments.
    overshoot : rad (< tol) past the exact contact, so that a collision test sees the touch.
    out_angle : ndarray (nf,), rad; out_flag : ndarray (nf,) int8: CONTACT 1 / AT_LIMIT 2.

    Returns
    -------
    bool: False when a flipper's hull left the known terrain (the angles are then unusable).
    """
    nb = bogie_angles.shape[0]
    cq = np.ones(max(nb, 1))
    sq = np.zeros(max(nb, 1))
    for b in range(nb):
        cq[b] = math.cos(bogie_angles[b])
        sq[b] = math.sin(bogie_angles[b])
    nf = robot.flip_start.shape[0]
    n_chain = 1
    for k in range(nf):
        n_chain = max(n_chain, robot.flip_cidx[k + 1] - robot.flip_cidx[k])
    Af, cf, vertex = np.empty((3, 3)), np.empty(3), np.empty(3)
    at, reach = np.empty(n_chain), np.empty(n_chain)
    for k in range(nf):
        flipper_frame(robot, k, R, T, cq, sq, Af, cf)
        alpha, flag, _ = first_contact(robot, grid, k, slope, Af, cf, vertex, at, reach)
        if alpha != alpha:
            return False
        a0, inc, a_hi = robot.flip_start[k], robot.flip_inc[k], robot.flip_hi[k]
        if flag == CONTACT and alpha > a0:
            if tol > 0.0:
                alpha = min(alpha + overshoot, a_hi)
            else:  # the first increment at or past the contact, then the limit
                alpha = min(a0 + math.ceil((alpha - a0) / inc - 1e-9) * inc, a_hi)
        elif flag == AT_LIMIT:
            alpha = a_hi
        out_angle[k] = alpha
        out_flag[k] = flag
    return True
