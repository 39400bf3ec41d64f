"""Public entry points of the quasi-static stabiliser: `stable_state` (one) and `stable_states` (many).

Both run the same compiled kernel (`tracktrav.quasistatic._kernel.solve_rows`) with the same
sampling: a single state is a batch of one, so a batch row equals the single answer bit for bit.
`tracktrav.pipeline` turns their results into assessments.
"""

from __future__ import annotations

import math
import os
import threading
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numba
import numpy as np

from .._checks import check_state, check_states, usable_states
from ..errors import InputError
from ..options import AssessOptions, check_options, friction_for, weights_for
from ..result import TIP_ANGLE, StableState, StableStates
from ..robot.compiled import CompiledRobot, compile_robot
from ..robot.geometry import body_poses
from ..robot.model import RobotModel, check_robot
from ..status import WITH_VALUES, Status
from ..terrain.dem import Terrain, check_terrain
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
# the sets above as lookup tables over the codes (np.isin costs some 80 us a call: a single state's tenth)
_IS_POSED, _IS_RESULT, _IS_TESTED = (np.isin(np.arange(K.S_SLIDES + 1), codes) for codes in
                                     (POSED, RESULTS, (K.S_REST, K.S_SLIDES)))
#: the one mapping of kernel status codes to public statuses (`tracktrav.status.Status`); the codes
#: of states that cannot be assessed (off the map, unknown cells, not finite) are `Status.INVALID`
STATUS_OF_CODE = {K.S_REST: Status.REST, K.S_NOT_CONVERGED: Status.NOT_CONVERGED, K.S_TIPPED: Status.TIPPED_OVER,
                  K.S_LEFT_TERRAIN: Status.LEFT_TERRAIN, K.S_SLIDES: Status.SLIDES, K.S_OFF_MAP: Status.INVALID,
                  K.S_UNKNOWN: Status.INVALID, K.S_NON_FINITE: Status.INVALID}


@dataclass
class QuasiStaticBatch(StableStates):
    """The quasi-static `StableStates` of N prescribed states, with the kernel's own columns.

    Besides the contract's columns (`tracktrav.result.StableStates`; ``x``, ``y``, ``yaw`` are the
    prescribed ones and the drift is 0 for every result, NaN for an invalid row; G, O, A fused in the kernel;
    ``timings["stabilize"]`` the batch's wall time shared equally among its rows, ms):

    Attributes
    ----------
    code : (N,) int64 kernel status (`REASONS`, `STATUS_OF_CODE`).
    flipper_flag : (N, nf) int8 (1 in contact, 2 at its limit).
    pin_force, pin_moment : (N,) N and N m the pin would still have to supply beyond the contacts'
        friction (status ``slides``; 0 for a rest, NaN where the test did not run).
    friction : the Coulomb coefficient the equilibrium test used.
    compiled, terrain : what `row` needs to place G's underside samples of a row.
    """

    code: np.ndarray = None
    flipper_flag: np.ndarray = None
    pin_force: np.ndarray = None
    pin_moment: np.ndarray = None
    friction: float = float("nan")
    compiled: CompiledRobot | None = None
    terrain: Terrain | None = None

    @property
    def seconds(self) -> float:
        """Deprecated: wall time of the batch, s; use ``timings["stabilize"].sum()`` (ms)."""
        warnings.warn("QuasiStaticBatch.seconds is deprecated (one time unit: milliseconds); use "
                      "timings['stabilize'].sum() / 1e3", DeprecationWarning, stacklevel=2)
        return float(np.sum(self.timings["stabilize"])) / 1e3

    def _underside(self, i: int):
        if self.status[i] not in WITH_VALUES:
            return np.zeros((0, 3)), self.terrain
        x, y, yaw = self.states[i]
        return (underside_in_world(self.compiled, x, y, self.z[i], self.roll[i], self.pitch[i], yaw,
                                   self.bogie_angles[i]), self.terrain)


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
    pool = _thread_pool(threads)
    for done in [pool.submit(K.solve_rows, arrays, grid, states, opts, cap, lo, hi, out) for lo, hi in tasks]:
        done.result()


#: the batch's threads, kept between batches (`_thread_pool`)
_POOL: dict = {}
_POOL_LOCK = threading.Lock()


def _thread_pool(threads: int) -> ThreadPoolExecutor:
    """A thread pool of ``threads`` workers, made once and kept: the planner and the ROS 2 node solve
    many small batches (about 20 states), and starting two threads per batch cost 0.8 ms, about
    as much as the solve. A forked child makes its own (its parent's threads are not in it)."""
    with _POOL_LOCK:
        pool = _POOL.get(threads)
        if pool is None:
            pool = _POOL[threads] = ThreadPoolExecutor(max_workers=threads, thread_name_prefix="tracktrav-qs")
        return pool


def _forget_pool() -> None:
    """In a forked child: its parent's pool threads are not there, and the lock may be held."""
    global _POOL_LOCK
    _POOL.clear()
    _POOL_LOCK = threading.Lock()


os.register_at_fork(after_in_child=_forget_pool)


def stable_states(terrain: Terrain, robot: RobotModel, states, options: AssessOptions | None = None, *,
                  keep_contacts: bool = True, workers: int | None = None, progress: bool = False,
                  strict: bool = False) -> QuasiStaticBatch:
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
    workers, progress : accepted for the common contract; the batch runs on numba's thread count.
    strict : raise `InputError` for a state that cannot be assessed instead of flagging its row.

    Returns
    -------
    QuasiStaticBatch. A state off the map, on unknown cells or not finite gets its code, status
    `Status.INVALID` and NaN values; the batch never fails for one state (unless ``strict``).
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
    ms = (time.perf_counter() - t0) * 1e3
    has = _IS_POSED[code]
    nan = np.where(has, 0.0, np.nan)
    done = np.where(_IS_RESULT[code], 0.0, np.nan)  # a result (left_terrain too): the base stays at s_path
    tested = _IS_TESTED[code]
    pin_force = np.where(tested, out_f[:, K.PIN_FORCE], np.nan)
    pin_moment = np.where(tested, out_f[:, K.PIN_MOMENT], np.nan)
    friction = float(opts[K.OPT_FRICTION])
    reason = [REASONS[int(c)].format(force=f, moment=m, mu=friction) for c, f, m in zip(code, pin_force, pin_moment)]
    if strict and len(code) and int(code[0]) not in RESULTS:
        x, y, yaw = states[0]
        raise InputError(f"state (x={x:.3f}, y={y:.3f}, yaw={np.degrees(yaw):.1f} deg) cannot be assessed: "
                         f"{reason[0]}")
    if contacts is not None:
        contacts = [c if h else np.zeros((0, 3)) for c, h in zip(contacts, has)]
    return QuasiStaticBatch(
        method=METHOD, states=states, x=states[:, 0] + done, y=states[:, 1] + done, z=out_f[:, K.Z] + nan,
        roll=out_f[:, K.ROLL] + nan, pitch=out_f[:, K.PITCH] + nan, yaw=states[:, 2] + done, dx=done.copy(),
        dy=done.copy(), dyaw=done.copy(), bogie_angles=bogie + nan[:, None], flipper_angles=flip + nan[:, None],
        flipper_in_contact=flag == 1, flipper_at_limit=flag == 2,
        com=out_f[:, K.COM_X:K.COM_Z + 1] + nan[:, None], G=out_f[:, K.G_COST] + nan,
        O=out_f[:, K.O_COST] + nan, A=out_f[:, K.A_COST] + nan, converged=(code != K.S_NOT_CONVERGED) & np.isfinite(done),
        steps=steps, status=[STATUS_OF_CODE[int(c)] for c in code], reason=reason, contacts=contacts,
        timings={"stabilize": np.full(n, ms / max(n, 1))}, fused_costs=True, code=code, flipper_flag=flag,
        pin_force=pin_force, pin_moment=pin_moment, friction=friction, compiled=compiled, terrain=terrain)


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


def rest_pose(terrain: Terrain, robot: RobotModel, x: float, y: float, yaw: float,
              options: AssessOptions) -> tuple[Status, float, float, float, np.ndarray]:
    """The quasi-static rest of one prescribed state, for a start elsewhere (the physics'
    ``overlay="quasistatic"``): one state through the kernel itself, not the parallel batch whose
    thread start costs more than the solve for one state (about 0.25 ms).

    Parameters
    ----------
    terrain, robot, options : checked inputs. x, y : metres; yaw : radians.

    Returns
    -------
    (status, z, roll, pitch, bogie_angles): the `Status` of the solve (`Status.INVALID` where
    it cannot be assessed), the base's world z (m), roll and pitch (rad) and (n_bogies,) bogie
    angles (rad); NaN where the status has no pose.
    """
    compiled = compile_robot(robot, float(options.clearance_spacing))
    key = (id(compiled), float(terrain.resolution))
    hit = _WORKSPACES.get(key)
    if hit is None or hit[0] is not compiled:
        if len(_WORKSPACES) > 8:
            _WORKSPACES.clear()
        nb, nf = compiled.n_bogies, compiled.n_flippers
        hit = _WORKSPACES[key] = (
            compiled, K.new_workspace(compiled.arrays, _vertex_capacity(compiled, terrain.resolution)),
            (np.empty(K.N_FLOAT), np.empty(nb), np.empty(nf), np.empty(nf, np.int8), np.empty((0, 3))))
    _, ws, (out_f, bogies, flippers, flags, contacts) = hit
    code, _, _, _ = K.solve_state(compiled.arrays, grid_of(terrain), (float(x), float(y), float(yaw)),
                                  _kernel_options(robot, options), ws, (out_f, bogies, flippers, flags, contacts))
    if code not in POSED:
        return STATUS_OF_CODE[code], math.nan, math.nan, math.nan, np.full(len(bogies), math.nan)
    return (STATUS_OF_CODE[code], float(out_f[K.Z]), float(out_f[K.ROLL]), float(out_f[K.PITCH]),
            bogies.astype(float))


#: one workspace of `rest_pose` per compiled robot and resolution
_WORKSPACES: dict = {}


def stable_state(terrain: Terrain, robot: RobotModel, x: float, y: float, yaw: float,
                 options: AssessOptions | None = None) -> tuple[StableState, dict]:
    """Deprecated: use `stable_states` on a batch of one (``.row(0)``; its ``G``, ``O``, ``A`` are
    the fused costs), or `tracktrav.assess`.

    Returns
    -------
    (StableState, fused): the state (drift 0) and the kernel's own costs {"G", "O", "A"}.

    Raises
    ------
    InputError
        For a bad argument, or a state off the map, on unknown cells or not finite.
    """
    warnings.warn("tracktrav.quasistatic.stable_state is deprecated: use stable_states(terrain, robot, "
                  "[(x, y, yaw)], options, strict=True).row(0), the one contract of both stabilisers",
                  DeprecationWarning, stacklevel=2)
    options = _check(terrain, robot, options)
    x, y, yaw = check_state(x, y, yaw)
    b = stable_states(terrain, robot, np.array([[x, y, yaw]]), options, strict=True)
    return b.row(0), {"G": float(b.G[0]), "O": float(b.O[0]), "A": float(b.A[0])}
