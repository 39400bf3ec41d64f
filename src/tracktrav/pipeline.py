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

from ._checks import check_finite_float, check_states
from .costs import angle_stability, ground_clearance, orientation_cost
from .errors import InputError, TracktravError
from .options import AssessOptions
from .progress import ProgressBar
from .result import Assessment, BatchAssessment
from .robot.model import RobotModel
from .terrain.dem import Terrain

METHODS = ("physics", "quasistatic")


def _check_inputs(terrain, robot, method, options) -> AssessOptions:
    if not isinstance(terrain, Terrain):
        raise InputError(f"terrain must be a tracktrav.Terrain, got {type(terrain).__name__}")
    if not isinstance(robot, RobotModel):
        raise InputError(f"robot must be a tracktrav.Robot (RobotModel), got {type(robot).__name__}")
    if method not in METHODS:
        raise InputError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if options is None:
        return AssessOptions()
    if isinstance(options, dict):
        return AssessOptions.from_mapping(options)
    if not isinstance(options, AssessOptions):
        raise InputError(f"options must be an AssessOptions or a dict, got {type(options).__name__}")
    return options


def weights_of(robot: RobotModel, options: AssessOptions) -> tuple[float, float, float]:
    """(o_r, o_p, o_y) for O: the call's, else the robot's."""
    if options.weights is not None:
        return tuple(float(w) for w in options.weights)
    w = robot.cost_weights
    return (w.roll, w.pitch, w.yaw)


def assess(terrain: Terrain, robot: RobotModel, x, y, yaw, *, method: str = "physics",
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
    Assessment

    Raises
    ------
    InputError
        Bad arguments, a pose off the map or too near its edge, unknown cells under the robot.
    PhysicsError
        The simulation diverged (the message holds the state).
    """
    options = _check_inputs(terrain, robot, method, options)
    x, y, yaw = (check_finite_float(v, name) for v, name in ((x, "x"), (y, "y"), (yaw, "yaw")))
    if method == "quasistatic":
        from . import quasistatic

        return quasistatic.assess_one(terrain, robot, x, y, yaw, options)
    return _assess_physics(terrain, robot, x, y, yaw, options)


def _assess_physics(terrain, robot, x, y, yaw, options) -> Assessment:
    from .physics import stable_state

    t_start = time.perf_counter()
    s = stable_state(terrain, robot, x, y, yaw, options)
    t0 = time.perf_counter()
    G = ground_clearance(s.underside, s.vicinity)
    t1 = time.perf_counter()
    O = float(orientation_cost(s.roll, s.pitch, s.dyaw, weights_of(robot, options)))
    t2 = time.perf_counter()
    stability = angle_stability(s.contacts, s.com)
    t3 = time.perf_counter()
    timings = dict(s.timings)
    timings.update(G=(t1 - t0) * 1e3, O=(t2 - t1) * 1e3, A=(t3 - t2) * 1e3, total=(t3 - t_start) * 1e3)
    return Assessment(
        method="physics", x=s.x, y=s.y, z=s.z, roll=s.roll, pitch=s.pitch, yaw=s.yaw,
        x_path=x, y_path=y, yaw_path=yaw, dx=s.dx, dy=s.dy, dyaw=s.dyaw, bogie_angles=s.bogie_angles,
        flipper_names=tuple(f.name for f in robot.flippers), flipper_angles=s.flipper_angles,
        flipper_in_contact=s.flipper_in_contact, flipper_at_limit=s.flipper_at_limit, contacts=s.contacts,
        support_polygon=stability.polygon, tipover_angles=stability.angles, com=s.com, G=float(G), O=O,
        A=float(stability.A), converged=s.converged, steps=s.steps, drift_modelled=True, timings=timings,
        speed_history=s.speed_history, stages=s.stages)


def _physics_chunk(args):
    """Worker: assess a chunk of states; bad states come back as (index, reason)."""
    terrain, robot, states, indices, options = args
    out = []
    for i, (x, y, yaw) in zip(indices, states):
        try:
            out.append((i, _assess_physics(terrain, robot, float(x), float(y), float(yaw), options)))
        except Exception as exc:  # noqa: BLE001 - one state's failure (e.g. OverflowError) must not end the batch
            reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            out.append((i, reason if isinstance(exc, TracktravError) else f"{type(exc).__name__}: {reason}"[:300]))
    return out


def assess_many(terrain: Terrain, robot: RobotModel, states, *, method: str = "physics",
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
        from . import quasistatic

        return quasistatic.assess_batch(terrain, robot, states, options)
    batch = BatchAssessment.empty("physics", states, [f.name for f in robot.flippers], len(robot.bogie_tracks),
                                  drift_modelled=True)
    finite = np.isfinite(states).all(axis=1)
    for i in np.nonzero(~finite)[0]:
        batch.reason[i] = "state is not finite (x, y, yaw must be numbers)"
    todo = np.nonzero(finite)[0]
    workers = (os.cpu_count() or 1) if workers is None else max(1, int(workers))
    chunk = max(1, min(64, len(todo) // (4 * workers) or 1))
    jobs = [(terrain, robot, states[todo[k:k + chunk]], todo[k:k + chunk], options)
            for k in range(0, len(todo), chunk)]
    with ProgressBar(len(todo), "assess (physics)", progress) as bar:
        if workers == 1 or len(jobs) <= 1:
            _collect(batch, map(_physics_chunk, jobs), bar)
        else:
            with ProcessPoolExecutor(max_workers=workers) as pool:
                _collect(batch, pool.map(_physics_chunk, jobs), bar)
    return batch


def _collect(batch: BatchAssessment, results, bar) -> None:
    for chunk in results:
        for i, result in chunk:
            if isinstance(result, str):
                batch.reason[i] = result
            else:
                batch.set_row(i, result)
        bar.update(len(chunk))
