"""Public entry points of the quasi-static stabiliser: `stable_state` (one) and `stable_states` (many).

Both run the same compiled kernel (`tracktrav.quasistatic._kernel.solve_rows`) with the same
sampling: a single state is a batch of one, so a batch row equals the single answer bit for bit.
`tracktrav.pipeline` turns their results into assessments.
"""

from __future__ import annotations

import math
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numba
import numpy as np

from .._checks import (check_options, check_robot, check_state, check_states, check_terrain, friction_for,
                       usable_states, weights_for)
from ..errors import InputError
from ..options import AssessOptions
from ..result import TIP_ANGLE, StableState
from ..robot.compiled import CompiledRobot, compile_robot
from ..robot.geometry import body_poses
from ..robot.model import RobotModel
from ..status import Status
from ..terrain.dem import Terrain
from ..terrain.surface import FOOTPRINT_OFF_MAP, FOOTPRINT_REASONS, FOOTPRINT_UNKNOWN, grid_of
from ..transforms import matrix_from_rpy
from . import _kernel as K

METHOD = "quasistatic"
#: cap on the support solve's QP steps (past it: `Status.NOT_CONVERGED`).
MAX_ITER = 60
#: contacts kept per state by `stable_states` (a state on flat ground has about 110).
MAX_CONTACTS = 256
#: states per call of the compiled batch (bounds the contact buffers: 8192 x 256 x 3 floats).
CHUNK = 8192
#: states solved with one workspace, a task of the batch's thread pool (at most; fewer in a batch too
#: small to give every thread this many).
STATES_PER_TASK = 64

#: one-line reasons per kernel status (the empty string for a rest)
REASONS = {
    K.S_REST: "",
    K.S_NOT_CONVERGED: f"not converged: the support solve reached its cap of {MAX_ITER} steps",
    K.S_TIPPED: (f"tipped over: roll or pitch past {math.degrees(TIP_ANGLE):.0f} deg, the centre of mass "
                 "outside the support polygon (A > 1), or a weight the contacts cannot balance at any friction"),
    K.S_LEFT_TERRAIN: "left the terrain: a part of the robot reached unknown terrain during the solve",
    K.S_OFF_MAP: FOOTPRINT_REASONS[FOOTPRINT_OFF_MAP],
    K.S_UNKNOWN: FOOTPRINT_REASONS[FOOTPRINT_UNKNOWN],
    K.S_NON_FINITE: "non-finite state: x, y and yaw must be finite numbers, |yaw| at most 1e6 rad",
    K.S_SLIDES: "slides: the contacts cannot hold the rest; the pin at (x, y, yaw) would have to supply {force:.0f} N "
                "and {moment:.1f} N m more than friction {mu:g} at the contacts gives",
}
#: the kernel statuses that are results (the others are invalid states)
RESULTS = (K.S_REST, K.S_NOT_CONVERGED, K.S_TIPPED, K.S_LEFT_TERRAIN, K.S_SLIDES)
#: the kernel statuses with a pose (z, roll, pitch, costs)
POSED = (K.S_REST, K.S_NOT_CONVERGED, K.S_TIPPED, K.S_SLIDES)
#: the one mapping of kernel status codes to public statuses (`tracktrav.status.Status`); the codes
#: of states that cannot be assessed (off the map, unknown cells, not finite) are `Status.INVALID`
STATUS_OF_CODE = {K.S_REST: Status.REST, K.S_NOT_CONVERGED: Status.NOT_CONVERGED, K.S_TIPPED: Status.TIPPED_OVER,
                  K.S_LEFT_TERRAIN: Status.LEFT_TERRAIN, K.S_SLIDES: Status.SLIDES, K.S_OFF_MAP: Status.INVALID,
                  K.S_UNKNOWN: Status.INVALID, K.S_NON_FINITE: Status.INVALID}


@dataclass
class QuasiStaticBatch:
    """Stable states and fused costs of N prescribed states (NaN where ``code`` says why not).

    Attributes
    ----------
    states : ndarray (N, 3). z, roll, pitch : ndarray (N,), metres and radians.
    bogie_angles : (N, nb); flipper_angles : (N, nf) radians; flipper_flag : (N, nf) int8
        (1 in contact, 2 at its limit). com : (N, 3) metres. G, O, A : (N,), the fused costs.
    code : (N,) int64 kernel status (`REASONS`); steps : (N,) support-solve steps.
    contacts : list of N arrays (K_i, 3), or None when not kept. seconds : wall time of the batch.
    pin_force, pin_moment : (N,) N and N m the pin would still have to supply beyond the contacts'
        friction (status ``slides``; 0 for a rest, NaN where the test did not run).
    friction : the Coulomb coefficient the equilibrium test used.
    """

    states: np.ndarray
    z: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    bogie_angles: np.ndarray
    flipper_angles: np.ndarray
    flipper_flag: np.ndarray
    com: np.ndarray
    G: np.ndarray
    O: np.ndarray
    A: np.ndarray
    code: np.ndarray
    steps: np.ndarray
    contacts: list | None
    seconds: float
    pin_force: np.ndarray
    pin_moment: np.ndarray
    friction: float

    @property
    def status(self) -> list[str]:
        """Public status per state: a `Status` (`Status.INVALID` for a state that cannot be assessed)."""
        return [STATUS_OF_CODE[int(c)] for c in self.code]

    @property
    def reason(self) -> list[str]:
        return [REASONS[int(c)].format(force=f, moment=m, mu=self.friction)
                for c, f, m in zip(self.code, self.pin_force, self.pin_moment)]


def _check(terrain, robot, options) -> AssessOptions:
    check_terrain(terrain)
    check_robot(robot)
    return check_options(options)


def _kernel_options(robot: RobotModel, options: AssessOptions) -> np.ndarray:
    weights = weights_for(robot, options)
    tol = options.flipper_tolerance
    return np.array([*weights, -1.0 if tol is None else float(tol), float(MAX_ITER), float(options.overlay_roll),
                     friction_for(robot, options)])


def _vertex_capacity(compiled: CompiledRobot, resolution: float) -> int:
    """Rows of the vertex buffer: every cell within the base radius, once per primitive."""
    cells = (2.0 * compiled.arrays.pose_radius / resolution + 3.0) ** 2
    return int(cells * len(compiled.arrays.prim_kind)) + 1


def _solve_parallel(arrays, grid, states, opts, cap, out) -> None:
    """`_kernel.solve_rows` over tasks of `STATES_PER_TASK` rows on numba's thread count (the
    kernel releases the GIL; a thread pool compiles far faster than a numba ``prange``)."""
    n = len(states)
    threads = numba.get_num_threads()
    per_task = max(1, min(STATES_PER_TASK, -(-n // threads)))  # a small batch still uses every thread
    tasks = [(lo, min(n, lo + per_task)) for lo in range(0, n, per_task)]
    threads = min(threads, len(tasks))
    if threads <= 1:
        for lo, hi in tasks:
            K.solve_rows(arrays, grid, states, opts, cap, lo, hi, out)
        return
    with ThreadPoolExecutor(max_workers=threads) as pool:
        for done in [pool.submit(K.solve_rows, arrays, grid, states, opts, cap, lo, hi, out) for lo, hi in tasks]:
            done.result()


def stable_states(terrain: Terrain, robot: RobotModel, states, options: AssessOptions | None = None, *,
                  keep_contacts: bool = True) -> QuasiStaticBatch:
    """Quasi-static stable states and costs of many prescribed states, in compiled parallel chunks.

    Parameters
    ----------
    terrain : Terrain
    robot : RobotModel
    states : array_like of shape (N, 3): (x, y, yaw) rows, metres and radians.
    options : AssessOptions, optional. Reads ``flipper_tolerance`` (None: the paper's plain
        increments; a number: the exact first-contact angle), ``clearance_spacing`` (G's underside
        samples), ``weights`` (of O), ``overlay_roll`` (a roll added to the start) and ``friction``
        (the equilibrium test's; None: the robot's). The other physics fields do not apply.
    keep_contacts : keep every state's contact points (at most `MAX_CONTACTS`).

    Returns
    -------
    QuasiStaticBatch. A state off the map, on unknown cells or not finite gets its code and NaN
    values; the batch never fails for one state.
    """
    options = _check(terrain, robot, options)
    states = check_states(states)
    usable = usable_states(states)
    if not usable.all():  # the kernel calls non-finite rows non-finite; a yaw of 1e308 rad joins them
        states = np.where(usable[:, None], states, np.nan)
    compiled = compile_robot(robot, float(options.clearance_spacing))
    grid = grid_of(terrain)
    opts = _kernel_options(robot, options)
    cap = _vertex_capacity(compiled, terrain.resolution)
    n, nb, nf = len(states), compiled.n_bogies, compiled.n_flippers
    k_keep = MAX_CONTACTS if keep_contacts else 0
    out_f = np.full((n, K.N_FLOAT), np.nan)
    bogie, flip = np.full((n, nb), np.nan), np.full((n, nf), np.nan)
    flag = np.zeros((n, nf), np.int8)
    code, steps = np.zeros(n, np.int64), np.zeros(n, np.int64)
    contacts = [] if keep_contacts else None
    t0 = time.perf_counter()
    for lo in range(0, n, CHUNK):
        hi = min(n, lo + CHUNK)
        buf = np.zeros((hi - lo, k_keep, 3))
        counts = np.zeros((hi - lo, 2), np.int64)
        out = (out_f[lo:hi], bogie[lo:hi], flip[lo:hi], flag[lo:hi], buf, counts, code[lo:hi], steps[lo:hi])
        _solve_parallel(compiled.arrays, grid, np.ascontiguousarray(states[lo:hi]), opts, cap, out)
        if keep_contacts:
            contacts.extend(buf[i, :counts[i, 0]].copy() for i in range(hi - lo))
    seconds = time.perf_counter() - t0
    has = np.isin(code, POSED)
    nan = np.where(has, 0.0, np.nan)
    tested = np.isin(code, (K.S_REST, K.S_SLIDES))
    return QuasiStaticBatch(
        states=states, z=out_f[:, K.Z] + nan, roll=out_f[:, K.ROLL] + nan, pitch=out_f[:, K.PITCH] + nan,
        bogie_angles=bogie + nan[:, None], flipper_angles=flip + nan[:, None], flipper_flag=flag,
        com=out_f[:, K.COM_X:K.COM_Z + 1] + nan[:, None], G=out_f[:, K.G_COST] + nan,
        O=out_f[:, K.O_COST] + nan, A=out_f[:, K.A_COST] + nan, code=code, steps=steps, contacts=contacts,
        seconds=seconds, pin_force=np.where(tested, out_f[:, K.PIN_FORCE], np.nan),
        pin_moment=np.where(tested, out_f[:, K.PIN_MOMENT], np.nan), friction=float(opts[K.OPT_FRICTION]))


def underside_in_world(compiled: CompiledRobot, x, y, z, roll, pitch, yaw, bogie_angles) -> np.ndarray:
    """G's underside samples (U, 3) of a compiled robot at a pose, world frame, metres."""
    a = compiled.arrays
    robot = compiled.robot
    poses = body_poses(robot, bogie_angles)
    names = ["chassis"] + [t.name for t in robot.bogie_tracks]
    base = np.empty_like(a.under_pts)
    for root, name in zip(range(-1, len(names) - 1), names):
        sel = a.under_root == root
        Rb, pb = poses[name]
        base[sel] = a.under_pts[sel] @ Rb.T + pb
    return base @ matrix_from_rpy(roll, pitch, yaw).T + np.array([x, y, z])


def stable_state(terrain: Terrain, robot: RobotModel, x: float, y: float, yaw: float,
                 options: AssessOptions | None = None) -> tuple[StableState, dict]:
    """The quasi-static stable state of one prescribed (x, y, yaw): a batch of one.

    Returns
    -------
    (StableState, fused): the state (drift 0: the base stays at the prescribed x, y, yaw) and the
    kernel's own costs {"G", "O", "A"} for the pipeline to check against.

    Raises
    ------
    InputError
        For a bad argument, or a state off the map, on unknown cells or not finite (the batch
        marks those invalid instead).
    """
    options = _check(terrain, robot, options)
    x, y, yaw = check_state(x, y, yaw)
    t0 = time.perf_counter()
    b = stable_states(terrain, robot, np.array([[x, y, yaw]]), options)
    c = int(b.code[0])
    if c not in RESULTS:
        raise InputError(f"state (x={x:.3f}, y={y:.3f}, yaw={np.degrees(yaw):.1f} deg) cannot be assessed: "
                         f"{REASONS[c]}")
    compiled = compile_robot(robot, float(options.clearance_spacing))
    flags = b.flipper_flag[0]
    valid = c != K.S_LEFT_TERRAIN
    underside = (underside_in_world(compiled, x, y, b.z[0], b.roll[0], b.pitch[0], yaw, b.bogie_angles[0])
                 if valid else np.zeros((0, 3)))
    state = StableState(
        x=x, y=y, z=float(b.z[0]), roll=float(b.roll[0]), pitch=float(b.pitch[0]), yaw=yaw, dx=0.0, dy=0.0, dyaw=0.0,
        bogie_angles=b.bogie_angles[0].copy(), flipper_angles=b.flipper_angles[0].copy(),
        flipper_in_contact=flags == 1, flipper_at_limit=flags == 2, contacts=b.contacts[0],
        com=b.com[0].copy(), underside=underside, vicinity=terrain, converged=c != K.S_NOT_CONVERGED,
        steps=int(b.steps[0]), status=b.status[0], reason=b.reason[0],
        timings={"stabilize": (time.perf_counter() - t0) * 1e3})
    return state, {"G": float(b.G[0]), "O": float(b.O[0]), "A": float(b.A[0])}
