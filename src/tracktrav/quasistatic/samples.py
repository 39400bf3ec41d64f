"""Robot-specific arrays of the quasi-static solver: contact samples, mass points, kinematic tree.

Everything here depends on the robot only, is computed once per (robot, fineness) and cached.
The samples lie on the surfaces of the SAME collision primitives as the MuJoCo scene
(`tracktrav.robot.geometry.collision_primitives`): the chassis box, each track's belt box and its
two axle cylinders, and each flipper's hull of two circles extruded over its width.

Bodies are numbered: 0 = chassis, 1..nb = the bogie tracks (`RobotModel.bogie_tracks` order),
nb+1..nb+nf = the flippers (robot order). A rigid track is geometry of the chassis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..robot.geometry import body_origin, track_body, underside_samples
from ..robot.model import RobotModel

#: Sample spacings (metres) and lateral sample counts of the two finenesses. "fine" is the
#: reference; "coarse" is the batch mode's cheaper sampling, validated against "fine" in
#: tests/test_quasistatic_solver.py (same pose to < 0.2 deg / 2 mm on the validation terrains).
FINENESS = {
    #          run     arc(rad) chassis side   flipper track_lat flip_lat
    "fine": (0.010, np.radians(7.5), 0.030, 0.040, 0.012, 3, 2),
    "coarse": (0.025, np.radians(15.0), 0.060, 0.080, 0.025, 3, 2),
}

#: Wheel arcs are sampled from the bottom of each axle cylinder this far round (radians), outward:
#: past the horizontal, so a step edge or riser in front of (or behind) a wheel is felt.
WHEEL_ARC = np.radians(150.0)


@dataclass(frozen=True, eq=False)
class RobotArrays:
    """Flat arrays describing one robot for the compiled kernels (all float64 unless stated).

    Attributes
    ----------
    n_bogies, n_flippers : int
    pts : ndarray (P, 3), metres, each sample in its body's frame.
    body : ndarray (P,), int64, body number of each sample.
    mass_pts : ndarray (B, 3), centre of mass of each body in its frame, metres; mass : (B,), kg.
    bogie_pivot : ndarray (nb, 3), metres, base frame. bogie_lo, bogie_hi : (nb,), radians.
    bogie_stiffness : (nb,), N m / rad.
    coupling : ndarray (nb, ns): q_bogie = coupling @ s. A differential couples two bogies into one
        variable s (q_left = s, q_right = -s); otherwise each bogie is its own variable.
    s_lo, s_hi : (ns,), bounds of s, radians.
    flip_parent : (nf,), int64, body number of the flipper's parent (0 or a bogie's number).
    flip_offset : (nf, 3), pivot in the parent's frame, metres. flip_dir : (nf,), +1 / -1.
    flip_lo, flip_hi, flip_start, flip_inc : (nf,), radians.
    under_pts : ndarray (U, 3) and under_body (U,): the uniform underside samples of G (eq. 1).
    scale : lever arm (metres) used to scale angles in the solver.
    """

    n_bogies: int
    n_flippers: int
    pts: np.ndarray
    body: np.ndarray
    mass_pts: np.ndarray
    mass: np.ndarray
    bogie_pivot: np.ndarray
    bogie_lo: np.ndarray
    bogie_hi: np.ndarray
    bogie_stiffness: np.ndarray
    coupling: np.ndarray
    s_lo: np.ndarray
    s_hi: np.ndarray
    flip_parent: np.ndarray
    flip_offset: np.ndarray
    flip_dir: np.ndarray
    flip_lo: np.ndarray
    flip_hi: np.ndarray
    flip_start: np.ndarray
    flip_inc: np.ndarray
    under_pts: np.ndarray
    under_body: np.ndarray
    scale: float


def _lin(lo: float, hi: float, spacing: float) -> np.ndarray:
    """Samples from lo to hi inclusive at about ``spacing``."""
    n = max(2, int(np.ceil((hi - lo) / spacing)) + 1)
    return np.linspace(lo, hi, n)


def _box_samples(center, half, spacing_bottom: float, spacing_side: float) -> np.ndarray:
    """The bottom face (with its edges) and the four side faces of a box, points (S, 3)."""
    cx, cy, cz = center
    hx, hy, hz = half
    xs = _lin(cx - hx, cx + hx, spacing_bottom)
    ys = _lin(cy - hy, cy + hy, spacing_bottom)
    gx, gy = np.meshgrid(xs, ys)
    out = [np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, cz - hz)])]
    zs = _lin(cz - hz, cz + hz, spacing_side)[1:]  # bottom row is already in the bottom face
    xs_s = _lin(cx - hx, cx + hx, spacing_side)
    ys_s = _lin(cy - hy, cy + hy, spacing_side)
    for x in (cx - hx, cx + hx):
        a, b = np.meshgrid(ys_s, zs)
        out.append(np.column_stack([np.full(a.size, x), a.ravel(), b.ravel()]))
    for y in (cy - hy, cy + hy):
        a, b = np.meshgrid(xs_s, zs)
        out.append(np.column_stack([a.ravel(), np.full(a.size, y), b.ravel()]))
    return np.vstack(out)


def _track_profile(cx: float, cz: float, length: float, r: float, run: float, arc: float) -> np.ndarray:
    """Side-view (x, z) samples of a track: lower run and the two wheel arcs past the bottom."""
    xs = _lin(cx - length / 2, cx + length / 2, run)
    theta = _lin(0.0, WHEEL_ARC, arc)[1:]
    prof = [np.column_stack([xs, np.full_like(xs, cz - r)]),
            np.column_stack([cx + length / 2 + r * np.sin(theta), cz - r * np.cos(theta)]),
            np.column_stack([cx - length / 2 - r * np.sin(theta), cz - r * np.cos(theta)])]
    return np.vstack(prof)


def _flipper_profile(length: float, rp: float, rt: float, spacing: float) -> np.ndarray:
    """Side-view (x, z) samples of the whole outline of the hull of the two flipper circles."""
    nx = np.clip((rp - rt) / length, -1.0, 1.0)
    nz = np.sqrt(1.0 - nx * nx)
    a_up, a_lo = np.arctan2(nz, nx), np.arctan2(-nz, nx)  # normal angles of the two tangents
    # pivot circle: from the upper tangent's normal the long way round (backward) to the lower one
    span_p = 2 * np.pi - (a_up - a_lo)
    tp = a_up + _lin(0.0, span_p, spacing / rp)
    tt = a_lo + _lin(0.0, a_up - a_lo, spacing / rt)
    prof = [np.column_stack([rp * np.cos(tp), rp * np.sin(tp)]),
            np.column_stack([length + rt * np.cos(tt), rt * np.sin(tt)])]
    for nzs in (nz, -nz):
        p0 = np.array([rp * nx, rp * nzs])
        p1 = np.array([length + rt * nx, rt * nzs])
        s = _lin(0.0, 1.0, spacing / max(np.linalg.norm(p1 - p0), 1e-9))[1:-1]
        prof.append(p0 + s[:, None] * (p1 - p0))
    return np.vstack(prof)


def _extrude(profile: np.ndarray, ys: np.ndarray) -> np.ndarray:
    px = np.repeat(profile[:, 0][None, :], len(ys), 0).ravel()
    pz = np.repeat(profile[:, 1][None, :], len(ys), 0).ravel()
    py = np.repeat(ys, len(profile))
    return np.column_stack([px, py, pz])


def build_arrays(robot: RobotModel, fineness: str = "fine", clearance_spacing: float = 0.02) -> RobotArrays:
    """Build the `RobotArrays` of ``robot`` (see `robot_arrays` for the cached version)."""
    run, arc, ch_bottom, ch_side, flip_sp, n_lat_track, n_lat_flip = FINENESS[fineness]
    bogies = robot.bogie_tracks
    nb, nf = len(bogies), robot.n_flippers
    body_index = {"chassis": 0}
    for k, t in enumerate(bogies):
        body_index[t.name] = 1 + k
    for k, f in enumerate(robot.flippers):
        body_index[f.name] = 1 + nb + k

    chunks, bodies = [], []
    c = robot.chassis
    box = _box_samples(c.center, tuple(s / 2 for s in c.size), ch_bottom, ch_side)
    chunks.append(box)
    bodies.append(np.zeros(len(box), np.int64))
    for t in robot.tracks:
        name = track_body(robot, t)
        cx, cy, cz = np.asarray(t.center) - body_origin(robot, name)
        prof = _track_profile(cx, cz, t.length, t.wheel_radius, run, arc)
        ys = np.linspace(cy - t.width / 2, cy + t.width / 2, n_lat_track)
        pts = _extrude(prof, ys)
        chunks.append(pts)
        bodies.append(np.full(len(pts), body_index[name], np.int64))
    for f in robot.flippers:
        prof = _flipper_profile(f.length, f.radius_pivot, f.radius_tip, flip_sp)
        pts = _extrude(prof, np.linspace(-f.width / 2, f.width / 2, n_lat_flip))
        chunks.append(pts)
        bodies.append(np.full(len(pts), body_index[f.name], np.int64))

    n_bodies = 1 + nb + nf
    mass_pts = np.zeros((n_bodies, 3))
    mass = np.zeros(n_bodies)
    mass_pts[0] = c.com
    mass[0] = c.mass
    for t in robot.tracks:  # rigid tracks add their mass at their centre on the chassis
        if t.bogie is None:
            m_new = mass[0] + t.mass
            mass_pts[0] = (mass_pts[0] * mass[0] + np.asarray(t.center) * t.mass) / m_new
            mass[0] = m_new
    for k, t in enumerate(bogies):
        mass_pts[1 + k] = np.asarray(t.center) - np.asarray(t.bogie.pivot)
        mass[1 + k] = t.mass
    for k, f in enumerate(robot.flippers):
        mass_pts[1 + nb + k] = (f.length / 2, 0.0, 0.0)
        mass[1 + nb + k] = f.mass

    if robot.bogie_differential and nb == 2:
        coupling = np.array([[1.0], [-1.0]])
        lo = [b.bogie.limits[0] for b in bogies]
        hi = [b.bogie.limits[1] for b in bogies]
        s_lo = np.array([max(lo[0], -hi[1])])
        s_hi = np.array([min(hi[0], -lo[1])])
    else:
        coupling = np.eye(nb)
        s_lo = np.array([b.bogie.limits[0] for b in bogies], dtype=float)
        s_hi = np.array([b.bogie.limits[1] for b in bogies], dtype=float)

    under, under_names = underside_samples(robot, spacing=clearance_spacing)
    under_body = np.array([body_index[n] for n in under_names], np.int64)

    def arr(values, n=None, dtype=float):
        out = np.asarray(values, dtype=dtype)
        return out.reshape((n, 3)) if n is not None else out

    return RobotArrays(
        n_bogies=nb, n_flippers=nf,
        pts=np.ascontiguousarray(np.vstack(chunks)), body=np.concatenate(bodies),
        mass_pts=mass_pts, mass=mass,
        bogie_pivot=arr([t.bogie.pivot for t in bogies], nb),
        bogie_lo=arr([t.bogie.limits[0] for t in bogies]), bogie_hi=arr([t.bogie.limits[1] for t in bogies]),
        bogie_stiffness=arr([t.bogie.stiffness for t in bogies]),
        coupling=np.ascontiguousarray(coupling, dtype=float), s_lo=s_lo, s_hi=s_hi,
        flip_parent=arr([body_index[f.body] for f in robot.flippers], dtype=np.int64),
        flip_offset=arr([np.asarray(f.pivot) - body_origin(robot, f.body) for f in robot.flippers], nf),
        flip_dir=arr([float(f.direction) for f in robot.flippers]),
        flip_lo=arr([f.limits[0] for f in robot.flippers]), flip_hi=arr([f.limits[1] for f in robot.flippers]),
        flip_start=arr([f.start for f in robot.flippers]), flip_inc=arr([f.increment for f in robot.flippers]),
        under_pts=np.ascontiguousarray(under), under_body=under_body,
        scale=max(0.5 * robot.reach, 0.05),
    )


_CACHE: dict = {}


def robot_arrays(robot: RobotModel, fineness: str = "fine", clearance_spacing: float = 0.02) -> RobotArrays:
    """The cached `RobotArrays` of ``robot`` (robots are frozen dataclasses, so hashable)."""
    key = (robot, fineness, float(clearance_spacing))
    out = _CACHE.get(key)
    if out is None:
        if len(_CACHE) > 32:
            _CACHE.clear()
        out = _CACHE[key] = build_arrays(robot, fineness, clearance_spacing)
    return out


@dataclass(frozen=True, eq=False)
class SolverArrays:
    """`RobotArrays` rearranged for the kernels: every sample in its *root* frame.

    The root of a sample is the chassis (-1) or the bogie it rides on (0..nb-1); flipper samples
    and flipper masses are placed at the flippers' start angles (held there during the pose solve).

    Attributes
    ----------
    pv : (P, 3) samples in their root frames, metres; proot : (P,) int64; n_base : the first n_base
        rows are chassis and track samples, the rest flipper samples at the start angles.
    mv, mroot, mass : body centres of mass (B, 3) in root frames, roots (B,), masses (B,) kg.
    fpts : (F, 3) flipper samples in their flipper frames; fstart_idx : (nf + 1,) int64, flipper k
        owns rows fstart_idx[k]:fstart_idx[k + 1].
    fparent : (nf,) root of each flipper (-1 chassis, else bogie); frho : (nf,) radius of each
        flipper's pivot wheel, m (a turn maps its samples onto each other); fcom : (nf, 3) centre of
        mass in the flipper frame.
    uv, uroot : underside samples of G (U, 3) in root frames and their roots.
    vroot, vkind, vcen, vhalf : the primitives terrain vertices are tested against: root (-1 chassis
        or a bogie), kind (0 = chassis box from below, 1 = track stadium: belt box + axle cylinders),
        centre (3,) in the root frame and half extents (3,) (a track: half axle distance, half width,
        wheel radius), metres.
    rho : largest distance of a sample from the base origin (any bogie angle), m; rho_b : largest
        distance of a bogie-borne sample from its pivot, m (bound how far a turn moves a sample).
    """

    arrays: RobotArrays
    pv: np.ndarray
    proot: np.ndarray
    n_base: int
    mv: np.ndarray
    mroot: np.ndarray
    fpts: np.ndarray
    fstart_idx: np.ndarray
    fparent: np.ndarray
    frho: np.ndarray
    fcom: np.ndarray
    uv: np.ndarray
    uroot: np.ndarray
    vroot: np.ndarray
    vkind: np.ndarray
    vcen: np.ndarray
    vhalf: np.ndarray
    rho: float
    rho_b: float

    def kernel_args(self) -> tuple:
        """The robot arguments of `kernel.solve_state` / `kernel.solve_batch`, in order."""
        a = self.arrays
        return (self.pv, self.proot, self.n_base, self.mv, self.mroot, a.mass, a.bogie_pivot.reshape(-1, 3),
                a.coupling, a.s_lo, a.s_hi, a.bogie_stiffness, self.fpts, self.fstart_idx, self.fparent,
                a.flip_offset.reshape(-1, 3), a.flip_dir, a.flip_start, a.flip_inc, a.flip_hi, self.frho,
                self.fcom.reshape(-1, 3), self.uv, self.uroot, a.scale, self.vroot, self.vkind, self.vcen,
                self.vhalf, self.rho, self.rho_b)


def _flipper_to_root(a: RobotArrays, k: int, p: np.ndarray, alpha: float) -> np.ndarray:
    c, s = np.cos(alpha), np.sin(alpha)
    u = np.column_stack([c * p[:, 0] + s * p[:, 2], p[:, 1], -s * p[:, 0] + c * p[:, 2]])
    u[:, :2] *= a.flip_dir[k]
    return u + a.flip_offset[k]


def solver_arrays(robot: RobotModel, fineness: str = "fine", clearance_spacing: float = 0.02) -> SolverArrays:
    """The cached `SolverArrays` of ``robot``."""
    key = ("solver", robot, fineness, float(clearance_spacing))
    out = _CACHE.get(key)
    if out is not None:
        return out
    a = robot_arrays(robot, fineness, clearance_spacing)
    nb, nf = a.n_bogies, a.n_flippers
    root_of_body = np.concatenate([[-1], np.arange(nb), a.flip_parent - 1]).astype(np.int64)
    base = a.body <= nb
    pv = [a.pts[base]]
    proot = [root_of_body[a.body[base]]]
    fpts, fidx, frho = [], [0], []
    for k in range(nf):
        p = a.pts[a.body == 1 + nb + k]
        fpts.append(p)
        fidx.append(fidx[-1] + len(p))
        frho.append(float(robot.flippers[k].radius_pivot))
        pv.append(_flipper_to_root(a, k, p, a.flip_start[k]))
        proot.append(np.full(len(p), root_of_body[1 + nb + k], np.int64))
    mv = a.mass_pts.copy()
    for k in range(nf):
        mv[1 + nb + k] = _flipper_to_root(a, k, a.mass_pts[1 + nb + k][None, :], a.flip_start[k])[0]
    fcom = a.mass_pts[1 + nb:].copy()
    c = robot.chassis
    vroot, vkind, vcen, vhalf = [-1], [0], [np.asarray(c.center, float)], [np.asarray(c.size, float) / 2]
    for t in robot.tracks:
        name = track_body(robot, t)
        vroot.append(-1 if t.bogie is None else [b.name for b in robot.bogie_tracks].index(t.name))
        vkind.append(1)
        vcen.append(np.asarray(t.center) - body_origin(robot, name))
        vhalf.append(np.array([t.length / 2, t.width / 2, t.wheel_radius]))
    pv_all = np.vstack(pv)
    proot_all = np.concatenate(proot)
    on_bogie = proot_all >= 0
    pivots = a.bogie_pivot.reshape(-1, 3)
    rho_b = float(np.linalg.norm(pv_all[on_bogie], axis=1).max()) if on_bogie.any() else 0.0
    rho = float(np.linalg.norm(np.where(on_bogie[:, None], 0.0, pv_all), axis=1).max())
    if on_bogie.any():
        rho = max(rho, float(np.linalg.norm(pivots, axis=1).max()) + rho_b)
    out = SolverArrays(
        arrays=a, rho=rho, rho_b=rho_b, pv=np.ascontiguousarray(np.vstack(pv)), proot=np.concatenate(proot), n_base=int(base.sum()),
        mv=np.ascontiguousarray(mv), mroot=root_of_body.copy(),
        fpts=np.ascontiguousarray(np.vstack(fpts)) if nf else np.zeros((0, 3)),
        fstart_idx=np.asarray(fidx, np.int64), fparent=(a.flip_parent - 1).astype(np.int64),
        frho=np.asarray(frho, dtype=float), fcom=np.ascontiguousarray(fcom),
        uv=a.under_pts.copy(), uroot=root_of_body[a.under_body].copy(),
        vroot=np.asarray(vroot, np.int64), vkind=np.asarray(vkind, np.int64), vcen=np.vstack(vcen),
        vhalf=np.vstack(vhalf))
    _CACHE[key] = out
    return out
