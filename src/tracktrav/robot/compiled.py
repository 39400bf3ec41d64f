"""The compiled robot: one description of a `RobotModel` as flat arrays for compiled kernels.

`compile_robot` derives, once per robot, everything the quasi-static solver, Algorithm 2's
geometry and the costs read: bodies and joints, the collision primitives (the same shapes as the
MuJoCo scene, `tracktrav.robot.geometry.collision_primitives`), the contact samples of those shapes,
the terrain-facing underside samples of G, masses and centres of mass. The arrays live in a
`RobotArrays` named tuple, which numba passes to kernels as one structured value.

Bodies are numbered 0 = chassis, 1..nb = the bogie tracks (`RobotModel.bogie_tracks` order),
nb+1..nb+nf = the flippers (robot order); a rigid track is geometry of the chassis. Every point is
stored in the frame of its *root*: the chassis (root -1) or the bogie it rides on (root 0..nb-1),
whose frame has its origin at the bogie pivot and turns about +y by the bogie angle q
(base = pivot + Ry(q) point). Flipper points are stored in their flipper frame (origin at the
pivot, x along the flipper at alpha = 0, tip down for alpha > 0; see `tracktrav.robot.geometry`).
"""

from __future__ import annotations

from collections import namedtuple
from dataclasses import dataclass

import numpy as np

from ..geometry.hull import support_polygon_kernel
from .geometry import body_origin, flipper_hull_vertices, track_body, underside_samples
from .model import RobotModel

#: Spacing (m) of the contact samples along the lower run of a track's two lateral edges.
TRACK_RUN_SPACING = 0.04
#: Angular spacing (rad) of the samples on each wheel arc, from the bottom 150 deg round outward.
WHEEL_ARC_SPACING = np.radians(10.0)
WHEEL_ARC = np.radians(150.0)
#: Spacing (m) of the samples on the perimeter of the chassis's bottom face.
CHASSIS_EDGE_SPACING = 0.06
#: The flipper hull's side profile is sampled at its corners and along its edges this far apart
#: (m), so a terrain edge crossing the hull between corners is met within about this spacing.
FLIPPER_EDGE_SPACING = 0.03

RobotArrays = namedtuple("RobotArrays", [
    # joints
    "bogie_pivot",      # (nb, 3) bogie pivots in the base frame, m
    "coupling",         # (nb, ns) q_bogie = coupling @ s (a differential: one variable, q_l = s, q_r = -s)
    "s_lo", "s_hi",     # (ns,) limits of the bogie variables, rad
    "bogie_stiffness",  # (nb,) springs towards q = 0, N m / rad
    # masses
    "mass",             # (B,) kg, per body
    "mass_pos",         # (B, 3) centre of mass per body in its root frame (flippers at their start angle), m
    "mass_root",        # (B,) int64 root of each body
    # contact samples of the pose solve (chassis, tracks, flippers at their start angles)
    "pts", "pts_root",  # (P, 3) root frames, m; (P,) int64
    "n_base_pts",       # the first n_base_pts samples are the chassis's and tracks'; the rest the flippers' at start
    # primitives that terrain vertices are tested against (chassis bottom, track stadiums)
    "prim_root", "prim_kind", "prim_center", "prim_half",  # (Q,), (Q,) 0 box / 1 stadium / 2 flipper hull at
                        # its start angle, (Q, 3) centre, (Q, 3) half extents (x, y, z), root frames
    "prim_edges",       # (E, 3) half-planes (n_x, n_z, d) of the flipper hulls: outside when n . (x, z) > d
    "prim_eidx",        # (Q + 1,) primitive q owns prim_edges[prim_eidx[q]:prim_eidx[q + 1]]
    # flippers
    "flip_root",        # (nf,) root of each flipper's parent
    "flip_offset",      # (nf, 3) pivot in the parent's root frame, m
    "flip_dir",         # (nf,) +1 forward, -1 backward (mounted turned by pi about z)
    "flip_start", "flip_hi", "flip_inc",  # (nf,) rad: start angle, upper limit, Algorithm 2's increment
    "flip_verts",       # (V, 3) corners of the flipper's hull in the flipper frame, m (of the MuJoCo hull)
    "flip_vidx",        # (nf + 1,) flipper k owns flip_verts[flip_vidx[k]:flip_vidx[k + 1]]: its side
                        # profile's points (C_k, in order round the profile) on the face y = -w/2, then
                        # the same on y = +w/2 (the hull's edges join consecutive points and each
                        # point's two faces: `quasistatic._crossings`)
    "flip_chain",       # (C, 2) upper boundary of the side profile (x, z) from the tip to the back, m
    "flip_cidx",        # (nf + 1,) flipper k owns flip_chain[flip_cidx[k]:flip_cidx[k + 1]]
    "flip_half_width",  # (nf,) m
    "flip_com",         # (nf, 3) centre of mass in the flipper frame, m
    # G (eq. 1)
    "under_pts", "under_root",  # (U, 3) underside samples in root frames, m; (U,)
    # bounds
    "scale",            # lever arm (m) that scales angles in the pose solve
    "rho",              # largest distance of a pose sample from the base origin (any bogie angle), m
    "rho_b",            # largest distance of a bogie-borne sample from its pivot, m
    "base_radius",      # horizontal radius around the base origin that holds the chassis and tracks, m
    "reach",            # `RobotModel.reach`: horizontal radius any part can reach, m
    "pose_radius",      # horizontal radius holding every shape of the pose solve (flippers at their start), m
])


@dataclass(frozen=True, eq=False)
class CompiledRobot:
    """A `RobotModel` compiled for the kernels.

    Attributes
    ----------
    robot : the model it was compiled from.
    arrays : `RobotArrays` (see the module docstring for frames and shapes).
    n_bogies, n_bogie_vars, n_flippers : int.
    clearance_spacing : spacing of the underside samples of G, m.
    """

    robot: RobotModel
    arrays: RobotArrays
    n_bogies: int
    n_bogie_vars: int
    n_flippers: int
    clearance_spacing: float


def _lin(lo: float, hi: float, spacing: float) -> np.ndarray:
    """Samples from lo to hi inclusive, about ``spacing`` apart."""
    n = max(2, int(np.ceil((hi - lo) / spacing)) + 1)
    return np.linspace(lo, hi, n)


def _track_profile(cx: float, cz: float, length: float, r: float) -> np.ndarray:
    """Side-view (x, z) samples of a track: the lower run and both wheel arcs past the bottom."""
    xs = _lin(cx - length / 2, cx + length / 2, TRACK_RUN_SPACING)
    theta = _lin(0.0, WHEEL_ARC, WHEEL_ARC_SPACING)[1:]
    return np.vstack([np.column_stack([xs, np.full_like(xs, cz - r)]),
                      np.column_stack([cx + length / 2 + r * np.sin(theta), cz - r * np.cos(theta)]),
                      np.column_stack([cx - length / 2 - r * np.sin(theta), cz - r * np.cos(theta)])])


def _rectangle_perimeter(cx, cy, hx, hy, z, spacing) -> np.ndarray:
    """Samples of the perimeter of an axis-aligned rectangle at height z, corners included."""
    xs = _lin(cx - hx, cx + hx, spacing)
    ys = _lin(cy - hy, cy + hy, spacing)[1:-1]
    pts = [np.column_stack([xs, np.full_like(xs, y), np.full_like(xs, z)]) for y in (cy - hy, cy + hy)]
    pts += [np.column_stack([np.full_like(ys, x), ys, np.full_like(ys, z)]) for x in (cx - hx, cx + hx)]
    return np.vstack(pts)


def flipper_profile_chain(verts_xz: np.ndarray) -> np.ndarray:
    """Upper boundary of a flipper's convex side profile, from its front (max x) to its back (min x).

    Parameters
    ----------
    verts_xz : ndarray (V, 2), the profile's vertices (x, z) in the flipper frame, symmetric about z = 0.

    Returns
    -------
    ndarray (C, 2): the hull vertices with z >= 0 in counter-clockwise order, first (max x, 0),
    last (min x, 0).
    """
    pts = np.ascontiguousarray(np.column_stack([verts_xz, np.zeros(len(verts_xz))]))  # C order: the kernel's one compile
    idx = np.empty(len(pts), np.int64)
    m = support_polygon_kernel(pts, len(pts), idx)
    hull = pts[idx[:m], :2]  # counter-clockwise from the smallest x
    start = int(np.argmax(hull[:, 0]))
    ring = np.roll(hull, -start, axis=0)  # from max x, counter-clockwise: up over the top, then down
    end = int(np.argmin(ring[:, 0]))
    return np.ascontiguousarray(ring[:end + 1])


def _points_in_base(points: np.ndarray, roots: np.ndarray, pivots: np.ndarray) -> np.ndarray:
    """Root-frame points (P, 3) in the base frame with the bogies at zero."""
    out = points.copy()
    on = roots >= 0
    out[on] += pivots[roots[on]]
    return out


def _subdivide(polygon: np.ndarray, spacing: float) -> np.ndarray:
    """A closed polygon (C, 2) with points inserted along each edge at most ``spacing`` apart."""
    out = []
    for a, b in zip(polygon, np.roll(polygon, -1, axis=0)):
        n = max(1, int(np.ceil(np.hypot(*(b - a)) / spacing)))
        out.append(a + np.linspace(0.0, 1.0, n, endpoint=False)[:, None] * (b - a))
    return np.vstack(out)


def _flipper_to_root(offset, direction, p, alpha):
    """Flipper-frame points (K, 3) at angle alpha in the parent's root frame."""
    c, s = np.cos(alpha), np.sin(alpha)
    u = np.column_stack([c * p[:, 0] + s * p[:, 2], p[:, 1], -s * p[:, 0] + c * p[:, 2]])
    u[:, :2] *= direction
    return u + offset


def _base_radius(robot: RobotModel) -> float:
    """Horizontal radius (m) around the base origin holding the chassis and every track, plus 5 cm."""
    c = robot.chassis
    r = [np.hypot(abs(c.center[0]) + c.size[0] / 2, abs(c.center[1]) + c.size[1] / 2)]
    r += [np.hypot(abs(t.x_offset) + t.length / 2 + t.wheel_radius, abs(t.lateral_offset) + t.width / 2)
          for t in robot.tracks]
    return float(max(r)) + 0.05


def build_robot(robot: RobotModel, clearance_spacing: float = 0.02) -> CompiledRobot:
    """Compile ``robot`` (see `compile_robot` for the cached version).

    Parameters
    ----------
    robot : RobotModel
    clearance_spacing : spacing of the underside samples of G, metres.
    """
    bogies = robot.bogie_tracks
    nb, nf = len(bogies), robot.n_flippers
    bogie_names = [t.name for t in bogies]
    root_of = {"chassis": -1, **{name: k for k, name in enumerate(bogie_names)}}

    pivots, coupling, s_lo, s_hi = _joints(robot)

    # flippers
    fl_root = np.array([root_of[f.body] for f in robot.flippers], np.int64)
    fl_offset = np.array([np.asarray(f.pivot) - body_origin(robot, f.body) for f in robot.flippers],
                         dtype=float).reshape(nf, 3)
    fl_dir = np.array([float(f.direction) for f in robot.flippers])
    fl_start = np.array([f.start for f in robot.flippers], dtype=float)
    verts, vidx, chains, cidx, profiles = _flipper_hulls(robot)

    # masses, per body, in root frames
    mass, mass_pos, mass_root, fl_com = _masses(robot, fl_root, fl_offset, fl_dir, fl_start)

    # contact samples of the pose solve and the primitives terrain vertices meet
    pts, roots, prim_root, prim_kind, prim_center, prim_half = _base_samples(robot, root_of)
    n_base_pts = sum(len(p) for p in pts)
    edges, eidx = [], [0, 0, *([0] * len(robot.tracks))]
    for k, f in enumerate(robot.flippers):
        centre, half, planes = _flipper_hull_planes(f, profiles[k], fl_offset[k], fl_dir[k], fl_start[k])
        edges += planes
        eidx.append(len(edges))
        prim_root.append(fl_root[k])
        prim_kind.append(2)
        prim_center.append(centre)
        prim_half.append(half)
    for k in range(nf):
        v = verts[k]
        pts.append(_flipper_to_root(fl_offset[k], fl_dir[k], v, fl_start[k]))
        roots.append(np.full(len(v), fl_root[k]))
    pts_all = np.ascontiguousarray(np.vstack(pts))
    roots_all = np.concatenate(roots).astype(np.int64)
    pts_base = _points_in_base(pts_all, roots_all, pivots)

    # G's underside samples
    under, under_names = underside_samples(robot, spacing=clearance_spacing)
    under_root = np.array([root_of[n] for n in under_names], np.int64)

    base_radius = _base_radius(robot)
    on_bogie = roots_all >= 0
    rho_b = float(np.linalg.norm(pts_all[on_bogie], axis=1).max()) if on_bogie.any() else 0.0
    rho = float(np.linalg.norm(pts_all[~on_bogie], axis=1).max()) if (~on_bogie).any() else 0.0
    if nb:
        rho = max(rho, float(np.linalg.norm(pivots, axis=1).max()) + rho_b)

    arrays = RobotArrays(
        bogie_pivot=np.ascontiguousarray(pivots), coupling=np.ascontiguousarray(coupling, dtype=float),
        s_lo=s_lo.astype(float), s_hi=s_hi.astype(float),
        bogie_stiffness=np.array([t.bogie.stiffness for t in bogies], dtype=float),
        mass=mass, mass_pos=np.ascontiguousarray(mass_pos), mass_root=mass_root,
        pts=pts_all, pts_root=roots_all, n_base_pts=int(n_base_pts),
        prim_root=np.asarray(prim_root, np.int64), prim_kind=np.asarray(prim_kind, np.int64),
        prim_center=np.ascontiguousarray(np.vstack(prim_center)), prim_half=np.ascontiguousarray(np.vstack(prim_half)),
        prim_edges=np.asarray(edges, dtype=float).reshape(-1, 3), prim_eidx=np.asarray(eidx, np.int64),
        flip_root=fl_root, flip_offset=np.ascontiguousarray(fl_offset), flip_dir=fl_dir, flip_start=fl_start,
        flip_hi=np.array([f.limits[1] for f in robot.flippers], dtype=float),
        flip_inc=np.array([f.increment for f in robot.flippers], dtype=float),
        flip_verts=np.ascontiguousarray(np.vstack(verts)) if nf else np.zeros((0, 3)),
        flip_vidx=np.asarray(vidx, np.int64),
        flip_chain=np.ascontiguousarray(np.vstack(chains)) if nf else np.zeros((0, 2)),
        flip_cidx=np.asarray(cidx, np.int64),
        flip_half_width=np.array([f.width / 2 for f in robot.flippers], dtype=float),
        flip_com=np.ascontiguousarray(fl_com),
        under_pts=np.ascontiguousarray(under), under_root=under_root,
        scale=max(0.5 * robot.reach, 0.05), rho=rho, rho_b=rho_b, base_radius=base_radius,
        reach=float(robot.reach), pose_radius=max(base_radius, float(np.hypot(pts_base[:, 0], pts_base[:, 1]).max()) + 0.05),
    )
    return CompiledRobot(robot=robot, arrays=arrays, n_bogies=nb, n_bogie_vars=coupling.shape[1], n_flippers=nf,
                         clearance_spacing=float(clearance_spacing))


def _base_samples(robot: RobotModel, root_of: dict) -> tuple[list, list, list, list, list, list]:
    """The chassis's and tracks' contact samples (K, 3) m with their roots (K,), one array per edge,
    and their primitives: roots, kinds (0 box, 1 stadium), centres (3,) and half extents (3,) m, in
    the root frames; ``root_of`` maps a body name to its root."""
    c = robot.chassis
    pts, roots = [], []
    bottom = c.center[2] - c.size[2] / 2
    pts.append(_rectangle_perimeter(c.center[0], c.center[1], c.size[0] / 2, c.size[1] / 2, bottom,
                                    CHASSIS_EDGE_SPACING))
    roots.append(np.full(len(pts[-1]), -1))
    prim_root, prim_kind = [-1], [0]
    prim_center, prim_half = [np.asarray(c.center, float)], [np.asarray(c.size, float) / 2]
    for t in robot.tracks:
        body = track_body(t)
        cx, cy, cz = np.asarray(t.center) - body_origin(robot, body)
        prof = _track_profile(cx, cz, t.length, t.wheel_radius)
        for y in (cy - t.width / 2, cy + t.width / 2):  # a plane meets a stadium first at a lateral edge
            pts.append(np.column_stack([prof[:, 0], np.full(len(prof), y), prof[:, 1]]))
            roots.append(np.full(len(prof), root_of[body]))
        prim_root.append(root_of[body])
        prim_kind.append(1)
        prim_center.append(np.array([cx, cy, cz]))
        prim_half.append(np.array([t.length / 2, t.width / 2, t.wheel_radius]))
    return pts, roots, prim_root, prim_kind, prim_center, prim_half


def _joints(robot: RobotModel) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The bogie joints: pivots (nb, 3) m in the base frame, coupling (nb, ns) with q = coupling @ s, and
    the limits s_lo, s_hi (ns,) rad of the bogie variables (a differential pair: one variable)."""
    bogies = robot.bogie_tracks
    nb = len(bogies)
    pivots = np.array([t.bogie.pivot for t in bogies], dtype=float).reshape(nb, 3)
    if robot.bogie_differential and nb == 2:
        coupling = np.array([[1.0], [-1.0]])
        lo = [b.bogie.limits[0] for b in bogies]
        hi = [b.bogie.limits[1] for b in bogies]
        s_lo, s_hi = np.array([max(lo[0], -hi[1])]), np.array([min(hi[0], -lo[1])])
    else:
        coupling = np.eye(nb)
        s_lo = np.array([b.bogie.limits[0] for b in bogies], dtype=float)
        s_hi = np.array([b.bogie.limits[1] for b in bogies], dtype=float)
    return pivots, coupling, s_lo, s_hi


def _flipper_hulls(robot: RobotModel) -> tuple[list, list, list, list, list]:
    """Per flipper, in its flipper frame: the hull corners (V_k, 3) m (the side profile's points
    round the profile on the face y = -w/2, then on y = +w/2) and their running offsets; the upper
    profile chain (C_k, 2) and offsets; and the closed side profile (x, z) polygon."""
    verts, vidx, chains, cidx, profiles = [], [0], [], [0], []
    for f in robot.flippers:
        hull = flipper_hull_vertices(f)
        chain = flipper_profile_chain(hull[hull[:, 1] > 0][:, [0, 2]])
        chains.append(chain)
        cidx.append(cidx[-1] + len(chain))
        # the profile's corners (upper chain and its mirror image), on both lateral faces
        polygon = np.vstack([chain, chain[-2:0:-1] * [1.0, -1.0]])
        profiles.append(polygon)
        prof = _subdivide(polygon, FLIPPER_EDGE_SPACING)
        v = np.vstack([np.column_stack([prof[:, 0], np.full(len(prof), y), prof[:, 1]])
                       for y in (-f.width / 2, f.width / 2)])
        verts.append(v)
        vidx.append(vidx[-1] + len(v))
    return verts, vidx, chains, cidx, profiles


def _masses(robot: RobotModel, fl_root, fl_offset, fl_dir, fl_start) -> tuple:
    """Mass (B,) kg and centre of mass (B, 3) m of each body in its root frame, the roots (B,), and the
    flippers' centres of mass (nf, 3) m in their frames; the flippers at their start angles."""
    bogies = robot.bogie_tracks
    nb, nf = len(bogies), robot.n_flippers
    c = robot.chassis
    n_bodies = 1 + nb + nf
    mass = np.zeros(n_bodies)
    mass_pos = np.zeros((n_bodies, 3))
    mass_root = np.concatenate([[-1], np.arange(nb), fl_root]).astype(np.int64)
    mass[0], mass_pos[0] = c.mass, c.com
    for t in robot.tracks:  # a rigid track adds its mass at its centre on the chassis
        if t.bogie is None:
            m_new = mass[0] + t.mass
            mass_pos[0] = (mass_pos[0] * mass[0] + np.asarray(t.center) * t.mass) / m_new
            mass[0] = m_new
    for k, t in enumerate(bogies):
        mass[1 + k], mass_pos[1 + k] = t.mass, np.asarray(t.center) - np.asarray(t.bogie.pivot)
    fl_com = np.array([(f.length / 2, 0.0, 0.0) for f in robot.flippers], dtype=float).reshape(nf, 3)
    for k, f in enumerate(robot.flippers):
        mass[1 + nb + k] = f.mass
        mass_pos[1 + nb + k] = _flipper_to_root(fl_offset[k], fl_dir[k], fl_com[k:k + 1], fl_start[k])[0]
    return mass, mass_pos, mass_root, fl_com


def _flipper_hull_planes(f, profile, offset, direction, start) -> tuple[np.ndarray, np.ndarray, list]:
    """Flipper ``f``'s hull at its start angle as a primitive of its parent's root frame: centre (3,),
    half extents (3,) m and the half-planes [n_x, n_z, d] of its side ``profile`` (C, 2).
    ``offset`` (3,) m, ``direction`` +1 / -1 and ``start`` rad as in `RobotArrays`."""
    # the flipper's hull at its start angle, for the terrain vertices of the pose solve: the
    # half-planes of its side profile in the parent's x-z plane, over the flipper's width
    q = _flipper_to_root(offset, direction, np.column_stack([profile[:, 0], np.zeros(len(profile)), profile[:, 1]]),
                         start)[:, [0, 2]]
    centre = q.mean(axis=0)
    planes = []
    for a, b in zip(q, np.roll(q, -1, axis=0)):
        e = b - a
        if np.hypot(*e) < 1e-12:
            continue
        nrm = np.array([e[1], -e[0]]) / np.hypot(*e)
        if nrm @ ((a + b) / 2 - centre) < 0:
            nrm = -nrm
        planes.append([nrm[0], nrm[1], nrm @ a])
    lo, hi = q.min(axis=0), q.max(axis=0)
    return (np.array([(lo[0] + hi[0]) / 2, offset[1], (lo[1] + hi[1]) / 2]),
            np.array([(hi[0] - lo[0]) / 2, f.width / 2, (hi[1] - lo[1]) / 2]), planes)


_CACHE: dict = {}


def compile_robot(robot: RobotModel, clearance_spacing: float = 0.02) -> CompiledRobot:
    """The cached `CompiledRobot` of ``robot`` (robots are frozen dataclasses, so hashable)."""
    key = (robot, float(clearance_spacing))
    out = _CACHE.get(key)
    if out is None:
        if len(_CACHE) > 32:
            _CACHE.clear()
        out = _CACHE[key] = build_robot(robot, clearance_spacing)
    return out
