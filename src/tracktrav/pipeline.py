"""The pipeline: one prescribed state (x, y, yaw) in, one `Assessment` out; batches of states.

``method="physics"`` runs MuJoCo (Algorithms 1 and 2 of the paper, `tracktrav.physics`);
``method="quasistatic"`` runs the fast solver (`tracktrav.quasistatic`). Both score the stable
state with the same cost functions (`tracktrav.costs`).
"""

from __future__ import annotations

import os
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from ._typing import ArrayLike
from ._checks import (check_method, check_options, check_robot, check_state, check_states, check_terrain,
                      usable_states, weights_for)
from ._procs import die_with_parent
from .costs import angle_stability, ground_clearance, orientation_cost
from .errors import TracktravError
from .options import AssessOptions
from .progress import ProgressBar
from .result import BATCH_FIELDS, Assessment, BatchAssessment, StableState
from .robot.model import RobotModel
from .status import Status
from .terrain.dem import Terrain

def _check_inputs(terrain, robot, method, options) -> AssessOptions:
    check_terrain(terrain)
    check_robot(robot)
    check_method(method)
    return check_options(options)


def assess(terrain: Terrain, robot: RobotModel, x: float, y: float, yaw: float, *, method: str = "physics",
           options: AssessOptions | dict | None = None) -> Assessment:
    """Stable state and costs of ``robot`` on ``terrain`` at s_path = (x, y, yaw).

    Parameters
    ----------
    terrain : Terrain
    robot : RobotModel
    x, y : float, metres (world)
    yaw : float, radians
    method : ``"physics"`` (MuJoCo, the paper's method) or ``"quasistatic"``.
    options : AssessOptions or dict of its fields.

    Returns
    -------
    Assessment, with its ``status`` (`tracktrav.result.STATUSES`) and ``reason``; with
    ``options.perturb = k`` also its ``spread`` over k changed starts (`perturbation_spread`).

    Raises
    ------
    InputError
        Bad arguments, a pose off the map or too near its edge, unknown cells under the robot.
    PhysicsError
        The simulation diverged (the message holds the state).
    """
    options = _check_inputs(terrain, robot, method, options)
    x, y, yaw = check_state(x, y, yaw)
    t0 = time.perf_counter()
    state = _stable_state(terrain, robot, x, y, yaw, method, options)
    if method == "quasistatic" and state.status == Status.SLIDES and options.slides == "physics":
        a = _hand_over(terrain, robot, x, y, yaw, options, t0)
    else:
        a = assessment_from_state(state, robot, options, method, (x, y, yaw), t0)
    if options.perturb:
        a.spread = perturbation_spread(terrain, robot, x, y, yaw, method, options, state)
    return a


#: the k-th changed start of `AssessOptions.perturb` rolls the overlay by this much more, alternating
#: in sign and growing: +0.3, -0.3, +0.6, -0.6, ... deg (the validation's change of start).
PERTURB_ROLL = np.radians(0.3)


def _stable_state(terrain, robot, x, y, yaw, method, options) -> StableState:
    if method == "quasistatic":
        from . import quasistatic

        return quasistatic.stable_state(terrain, robot, x, y, yaw, options)[0]
    from .physics import stable_state

    return stable_state(terrain, robot, x, y, yaw, options)


def _hand_over(terrain, robot, x, y, yaw, options, t0) -> Assessment:
    """The physics' answer for a quasi-static pose that slides, started from that pose."""
    from dataclasses import replace

    a = assessment_from_state(_stable_state(terrain, robot, x, y, yaw, "physics", replace(options, overlay="quasistatic")),
                              robot, options, "physics", (x, y, yaw), t0)
    a.handed_over = True
    return a


def perturbation_spread(terrain, robot, x, y, yaw, method, options, state: StableState) -> float:
    """Largest roll or pitch difference (rad) between ``state`` and the rests from ``options.perturb``
    changed starts (see `PERTURB_ROLL`). Near 0: a well-defined rest; above about 2 deg the rest
    depends on how the robot is put down (bench/validate_quasistatic.py calls such states ambiguous).
    """
    from dataclasses import replace

    poses = [(state.roll, state.pitch)]
    for k in range(1, options.perturb + 1):
        roll = options.overlay_roll + (1 if k % 2 else -1) * PERTURB_ROLL * ((k + 1) // 2)
        s = _stable_state(terrain, robot, x, y, yaw, method, replace(options, overlay_roll=float(roll), perturb=0))
        poses.append((s.roll, s.pitch))
    p = np.array(poses)
    return float(np.max(np.abs(p[:, None, :] - p[None, :, :])))


def assessment_from_state(s: StableState, robot: RobotModel, options: AssessOptions, method: str, path,
                          t_start: float | None = None) -> Assessment:
    """The one place a `StableState` becomes an `Assessment`: the costs G, O, A of that state.

    Parameters
    ----------
    s : StableState; robot : RobotModel; options : AssessOptions (weights of O)
    method : the stabiliser that gave ``s``; path : the prescribed (x, y, yaw).
    t_start : perf_counter at the start of the query (for ``timings["total"]``).
    """
    t0 = time.perf_counter()
    G = ground_clearance(s.underside, s.vicinity) if len(s.underside) else float("nan")
    t1 = time.perf_counter()
    O = float(orientation_cost(s.roll, s.pitch, s.dyaw, weights_for(robot, options))) if np.isfinite(s.roll) \
        else float("nan")
    t2 = time.perf_counter()
    stability = angle_stability(s.contacts, s.com) if len(s.contacts) else None
    t3 = time.perf_counter()
    A = float(stability.A) if stability is not None else float("nan")
    status, reason = s.status, s.reason
    if status == Status.REST and A > 1.0:
        status, reason = Status.TIPPED_OVER, "tipped over: the centre of mass is outside the support polygon (A > 1)"
    timings = dict(s.timings)
    timings.update(G=(t1 - t0) * 1e3, O=(t2 - t1) * 1e3, A=(t3 - t2) * 1e3,
                   total=(t3 - (t_start if t_start is not None else t0)) * 1e3)
    return Assessment(
        method=method, x=s.x, y=s.y, z=s.z, roll=s.roll, pitch=s.pitch, yaw=s.yaw,
        x_path=path[0], y_path=path[1], yaw_path=path[2], dx=s.dx, dy=s.dy, dyaw=s.dyaw,
        bogie_angles=s.bogie_angles, flipper_names=tuple(f.name for f in robot.flippers),
        flipper_angles=s.flipper_angles, flipper_in_contact=s.flipper_in_contact,
        flipper_at_limit=s.flipper_at_limit, contacts=s.contacts,
        support_polygon=stability.polygon if stability is not None else np.zeros((0, 3)),
        tipover_angles=stability.angles if stability is not None else np.zeros(0), com=s.com, G=float(G), O=O,
        A=A, converged=s.converged, steps=s.steps, drift_modelled=method == "physics", timings=timings,
        speed_history=s.speed_history, stages=s.stages, status=status, reason=reason)


def _assess_physics(terrain, robot, x, y, yaw, options) -> Assessment:
    t0 = time.perf_counter()
    return assessment_from_state(_stable_state(terrain, robot, x, y, yaw, "physics", options), robot, options,
                                 "physics", (x, y, yaw), t0)


#: (terrain, robot, options) of the batch a pool worker serves, set once by `_init_physics_worker`
_worker_batch: tuple | None = None


def _init_physics_worker(parent_pid: int, terrain: Terrain, robot: RobotModel, options: AssessOptions) -> None:
    """Pool initializer: die with the parent, and keep the batch's inputs (handed over once per
    worker, not pickled again with every chunk of states)."""
    global _worker_batch
    die_with_parent(parent_pid)
    _worker_batch = (terrain, robot, options)


def _physics_chunk(args):
    """Pool worker: `_physics_rows` of a chunk (states, indices) of the batch `_init_physics_worker` set."""
    terrain, robot, options = _worker_batch
    return _physics_rows(terrain, robot, options, *args)


def _physics_rows(terrain, robot, options, states, indices):
    """Assess a chunk of states; bad states come back as (index, reason)."""
    out = []
    for i, (x, y, yaw) in zip(indices, states):
        try:
            out.append((i, _assess_physics(terrain, robot, float(x), float(y), float(yaw), options)))
        except Exception as exc:  # noqa: BLE001 - one state's failure (e.g. OverflowError) must not end the batch
            reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            out.append((i, reason if isinstance(exc, TracktravError) else f"{type(exc).__name__}: {reason}"[:300]))
    return out


def assess_many(terrain: Terrain, robot: RobotModel, states: ArrayLike, *, method: str = "physics",
                options: AssessOptions | dict | None = None, workers: int | None = None,
                progress: bool = False) -> BatchAssessment:
    """Assess an (N, 3) array of (x, y, yaw); never stops for one bad state.

    Parameters
    ----------
    states : array_like of shape (N, 3): x, y metres, yaw radians.
    workers : processes for ``method="physics"`` (default: all cores; 1 = in this process).
    progress : show a progress bar (physics).

    Returns
    -------
    BatchAssessment with ``valid`` False and a ``reason`` for each state that could not be assessed.
    """
    options = _check_inputs(terrain, robot, method, options)
    states = check_states(states)
    if method == "quasistatic":
        return _batch_quasistatic(terrain, robot, states, options)
    batch = BatchAssessment.empty("physics", states, [f.name for f in robot.flippers], len(robot.bogie_tracks),
                                  drift_modelled=True)
    finite = usable_states(states)
    for i in np.nonzero(~finite)[0]:
        batch.reason[i] = "state is not finite (x, y, yaw must be numbers, |yaw| at most 1e6 rad)"
    todo = np.nonzero(finite)[0]
    workers = (os.cpu_count() or 1) if workers is None else max(1, int(workers))
    chunk = max(1, min(64, len(todo) // (4 * workers) or 1))
    jobs = [(states[todo[k:k + chunk]], todo[k:k + chunk]) for k in range(0, len(todo), chunk)]
    with ProgressBar(len(todo), "assess (physics)", progress) as bar:
        if workers == 1 or len(jobs) <= 1:
            _collect(batch, (_physics_rows(terrain, robot, options, *job) for job in jobs), bar)
        else:
            # the workers die with this process, however it ends (library callers too, not only the CLI)
            pool = ProcessPoolExecutor(max_workers=workers, initializer=_init_physics_worker,
                                       initargs=(os.getpid(), terrain, robot, options))
            try:
                _collect(batch, pool.map(_physics_chunk, jobs), bar)
            except BaseException:
                # interrupted (SIGTERM, Ctrl-C) or failed: leave without joining the pool, whose
                # workers may be dead already; a joining shutdown can wait forever on its feeder thread
                pool.shutdown(wait=False, cancel_futures=True)
                raise
            pool.shutdown()
    return batch


def _collect(batch: BatchAssessment, results, bar) -> None:
    for chunk in results:
        for i, result in chunk:
            if isinstance(result, str):
                batch.reason[i] = result
            else:
                batch.set_row(i, result)
        bar.update(len(chunk))


def _batch_quasistatic(terrain, robot, states, options) -> BatchAssessment:
    """The quasi-static batch (costs fused in the kernel) as a `BatchAssessment`."""
    from . import quasistatic

    b = quasistatic.stable_states(terrain, robot, states, options)
    batch = BatchAssessment.empty("quasistatic", states, tuple(f.name for f in robot.flippers),
                                  len(robot.bogie_tracks), drift_modelled=False)
    status = b.status
    has = np.isfinite(b.z)
    nan = np.where(has, 0.0, np.nan)
    batch.x[:] = states[:, 0] + nan
    batch.y[:] = states[:, 1] + nan
    batch.yaw[:] = states[:, 2] + nan
    for name in ("z", "roll", "pitch", "G", "O", "A"):
        getattr(batch, name)[:] = getattr(b, name)
    for name in ("dx", "dy", "dyaw"):
        getattr(batch, name)[:] = nan
    batch.com[:] = b.com
    batch.bogie_angles[:] = b.bogie_angles
    batch.flipper_angles[:] = b.flipper_angles
    batch.flipper_in_contact[:] = (b.flipper_flag == 1) & has[:, None]
    batch.flipper_at_limit[:] = (b.flipper_flag == 2) & has[:, None]
    batch.converged[:] = np.array([s != Status.NOT_CONVERGED for s in status], dtype=bool) & has
    batch.steps[:] = b.steps
    batch.valid[:] = has
    batch.reason = b.reason
    batch.status = status
    batch.contacts = [c if h else np.zeros((0, 3)) for c, h in zip(b.contacts, has)]
    slides = np.nonzero(np.array([s == Status.SLIDES for s in status], dtype=bool))[0]
    if options.slides == "physics" and len(slides):  # hand them over: the physics from the quasi-static pose
        from dataclasses import replace

        p = assess_many(terrain, robot, states[slides], method="physics", options=replace(options, overlay="quasistatic"))
        for name in (*BATCH_FIELDS, "flipper_angles", "flipper_in_contact", "flipper_at_limit", "bogie_angles", "com",
                     "converged", "steps", "valid"):
            getattr(batch, name)[slides] = getattr(p, name)
        for k, i in enumerate(slides):
            batch.status[i], batch.reason[i], batch.contacts[i] = p.status[k], p.reason[k], p.contacts[k]
        batch.handed_over[slides] = True
    batch.timings = {"total": np.full(len(states), b.seconds * 1e3 / max(len(states), 1))}
    return batch
