"""The pipeline: one prescribed state (x, y, yaw) in, one `Assessment` out; batches of states.

``method="physics"`` runs MuJoCo (Algorithms 1 and 2 of the paper, `tracktrav.physics`);
``method="quasistatic"`` runs the fast solver (`tracktrav.quasistatic`). Both implement one
contract, ``stable_states(terrain, robot, states, options) -> StableStates`` (one row per state; a
single state is a batch of one), and `stable_states` here is the one place that picks between them
by the method. Both are scored with the same cost functions (`tracktrav.costs`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from ._typing import ArrayLike
from ._checks import check_method, check_state, check_states
from .costs import angle_stability, ground_clearance, orientation_cost
from .options import AssessOptions, check_options, weights_for
from .result import BATCH_FIELDS, Assessment, BatchAssessment, StableState, StableStates
from .robot.model import RobotModel, check_robot
from .status import Status
from .terrain.dem import Terrain, check_terrain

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
    if state.status == Status.SLIDES and options.slides == "physics":  # only the quasi-static method says slides
        a = _hand_over(terrain, robot, x, y, yaw, options, t0)
    else:
        a = assessment_from_state(state, robot, options, method, (x, y, yaw), t0)
    if options.perturb:
        a.spread = perturbation_spread(terrain, robot, x, y, yaw, method, options, state)
    return a


#: the k-th changed start of `AssessOptions.perturb` rolls the overlay by this much more, alternating
#: in sign and growing: +0.3, -0.3, +0.6, -0.6, ... deg (the validation's change of start).
PERTURB_ROLL = np.radians(0.3)


@dataclass(frozen=True)
class Schedule:
    """How a stabiliser is best fed, for callers that cut work into calls (maps, learning).

    Attributes
    ----------
    states_per_call : states per `stable_states` call that keep a progress bar live and a Ctrl-C
        cheap (per worker process where ``processes``).
    processes : True: the stabiliser runs its rows in a pool of processes (physics); False: in
        threads of this process (the quasi-static kernel), so one large call is best.
    """

    states_per_call: int
    processes: bool


#: the `Schedule` of each method (quasistatic: about 16k states is a few seconds; physics: about 1000
#: states per core, so the idle tail at the end of a call stays small)
SCHEDULES = {"quasistatic": Schedule(16384, processes=False), "physics": Schedule(1000, processes=True)}


def schedule(method: str) -> Schedule:
    """The `Schedule` of a method (checked)."""
    check_method(method)
    return SCHEDULES[method]


def _stabiliser(method: str):
    """The `stable_states` of a checked method: the one branch on the method (each stabiliser is
    imported only when it is called)."""
    if method == "quasistatic":
        from .quasistatic import stable_states
    else:
        from .physics import stable_states
    return stable_states


def stable_states(terrain: Terrain, robot: RobotModel, states: ArrayLike, *, method: str = "physics",
                  options: AssessOptions | dict | None = None, workers: int | None = None, progress: bool = False,
                  keep_contacts: bool = True, strict: bool = False) -> StableStates:
    """Stable states of an (N, 3) array of (x, y, yaw) by either stabiliser: the one contract.

    Parameters
    ----------
    terrain : Terrain. robot : RobotModel.
    states : array_like of shape (N, 3): x, y metres, yaw radians.
    method : ``"physics"`` or ``"quasistatic"``. options : AssessOptions or dict of its fields.
    workers : processes of the physics (default: all cores; 1 = in this process); the quasi-static
        batch runs on numba's threads. progress : a progress bar (physics).
    keep_contacts : keep each row's contact points. strict : raise the error of a state that cannot
        be assessed instead of making it an invalid row (a single assessment).

    Returns
    -------
    StableStates, one row per state (``valid``, ``rest``, ``status``, ``reason`` per row).
    """
    options = _check_inputs(terrain, robot, method, options)
    return _stabiliser(method)(terrain, robot, check_states(states), options, workers=workers, progress=progress,
                               keep_contacts=keep_contacts, strict=strict)


def _stable_state(terrain, robot, x, y, yaw, method, options) -> StableState:
    """One checked state as a batch of one, in this process; its failure is raised."""
    return _stabiliser(method)(terrain, robot, np.array([[x, y, yaw]], float), options, workers=1,
                               strict=True).row(0)


def _hand_over(terrain, robot, x, y, yaw, options, t0) -> Assessment:
    """The physics' answer for a quasi-static pose that slides, started from that pose."""
    a = assessment_from_state(_stable_state(terrain, robot, x, y, yaw, "physics", replace(options, overlay="quasistatic")),
                              robot, options, "physics", (x, y, yaw), t0)
    a.handed_over = True
    return a


def perturbation_spread(terrain, robot, x, y, yaw, method, options, state: StableState) -> float:
    """Largest roll or pitch difference (rad) between ``state`` and the rests from ``options.perturb``
    changed starts (see `PERTURB_ROLL`). Near 0: a well-defined rest; above about 2 deg the rest
    depends on how the robot is put down (bench/validate_quasistatic.py calls such states ambiguous).
    """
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
    t_start : perf_counter at the start of the query (for ``timings["total"]``); None: the total is
        the state's own stage times plus the costs'.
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
                   total=(t3 - t_start) * 1e3 if t_start is not None
                   else (t3 - t0) * 1e3 + sum(s.timings.values()))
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
    b = stable_states(terrain, robot, states, method=method, options=options, workers=workers, progress=progress)
    batch = assessments_from_states(b, robot, options)
    if options.perturb:
        batch.spread[:] = _batch_spread(terrain, robot, states, method, options, workers, b)
    slides = np.flatnonzero(np.array([s == Status.SLIDES for s in batch.status], dtype=bool))
    if options.slides == "physics" and len(slides):  # hand them over: the physics from the quasi-static pose
        p = assess_many(terrain, robot, states[slides], method="physics", options=replace(options, overlay="quasistatic"))
        for name in (*BATCH_FIELDS, "flipper_angles", "flipper_in_contact", "flipper_at_limit", "bogie_angles", "com",
                     "converged", "steps", "valid"):
            getattr(batch, name)[slides] = getattr(p, name)
        for k, i in enumerate(slides):
            batch.status[i], batch.reason[i], batch.contacts[i] = p.status[k], p.reason[k], p.contacts[k]
            batch.support_polygon[i], batch.tipover_angles[i] = p.support_polygon[k], p.tipover_angles[k]
        batch.handed_over[slides] = True
    return batch


def _batch_spread(terrain, robot, states, method, options, workers, b: StableStates) -> np.ndarray:
    """`perturbation_spread` of every row: ``options.perturb`` more batches from changed starts."""
    poses = [np.column_stack([b.roll, b.pitch])]
    for k in range(1, options.perturb + 1):
        roll = options.overlay_roll + (1 if k % 2 else -1) * PERTURB_ROLL * ((k + 1) // 2)
        s = stable_states(terrain, robot, states, method=method, workers=workers, keep_contacts=False,
                          options=replace(options, overlay_roll=float(roll), perturb=0))
        poses.append(np.column_stack([s.roll, s.pitch]))
    p = np.stack(poses, axis=1)  # (N, k + 1, 2)
    return np.max(np.abs(p[:, :, None, :] - p[:, None, :, :]), axis=(1, 2, 3))


def add_support_polygons(batch: BatchAssessment) -> BatchAssessment:
    """Fill ``support_polygon`` and ``tipover_angles`` of the rows that lack them (None: the
    quasi-static rows, whose kernel keeps only A) from their contacts and centre of mass, with
    `tracktrav.costs.angle_stability` (about 40 us per row); returns ``batch``."""
    for i, polygon in enumerate(batch.support_polygon):
        if polygon is None:
            s = angle_stability(batch.contacts[i], batch.com[i]) if len(batch.contacts[i]) else None
            batch.support_polygon[i] = s.polygon if s is not None else np.zeros((0, 3))
            batch.tipover_angles[i] = s.angles if s is not None else np.zeros(0)
    return batch


def assessments_from_states(b: StableStates, robot: RobotModel, options: AssessOptions) -> BatchAssessment:
    """The batch form of `assessment_from_state`: the costs of every row of ``b``.

    Costs the stabiliser fused (``b.fused_costs``: the quasi-static kernel) are copied column by
    column; otherwise each row with a state is scored by `assessment_from_state`.
    """
    states = b.states
    batch = BatchAssessment.empty(b.method, states, tuple(f.name for f in robot.flippers),
                                  len(robot.bogie_tracks), drift_modelled=b.method == "physics")
    if not b.fused_costs:
        for i, status in enumerate(b.status):
            if status == Status.INVALID:
                batch.reason[i] = b.reason[i]
            else:
                batch.set_row(i, assessment_from_state(b.row(i), robot, options, b.method, states[i]))
        return batch
    has = b.valid
    nan = np.where(has, 0.0, np.nan)
    for name in ("x", "y", "yaw", "dx", "dy", "dyaw"):
        getattr(batch, name)[:] = getattr(b, name) + nan
    for name in ("z", "roll", "pitch", "G", "O", "A"):
        getattr(batch, name)[:] = getattr(b, name)
    batch.com[:] = b.com
    batch.bogie_angles[:] = b.bogie_angles
    batch.flipper_angles[:] = b.flipper_angles
    batch.flipper_in_contact[:] = b.flipper_in_contact & has[:, None]
    batch.flipper_at_limit[:] = b.flipper_at_limit & has[:, None]
    batch.converged[:] = b.converged & has
    batch.steps[:] = b.steps
    batch.valid[:] = has
    batch.reason = list(b.reason)
    batch.status = list(b.status)
    if b.contacts is not None:
        batch.contacts = [c if h else np.zeros((0, 3)) for c, h in zip(b.contacts, has)]
    batch.support_polygon = [None if h else np.zeros((0, 3)) for h in has]  # see `add_support_polygons`
    batch.tipover_angles = [None if h else np.zeros(0) for h in has]
    batch.timings = {"total": np.sum(list(b.timings.values()), axis=0)} if b.timings else {}
    return batch
