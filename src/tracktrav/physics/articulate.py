"""Algorithm 2 of the paper: lower each flipper by its increment until it touches the terrain or
reaches its limit, all flippers in one loop, with the chassis held where Algorithm 1 left it.

Collision is MuJoCo's own (the same geoms as the simulation), evaluated kinematically
(``mj_kinematics`` + ``mj_collision``) since the chassis does not move in this stage.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ..errors import InputError
from .scene import Scene


@dataclass
class ArticulationResult:
    angles: np.ndarray      # (n,) radians
    in_contact: np.ndarray  # (n,) bool
    at_limit: np.ndarray    # (n,) bool
    iterations: int
    angle_history: np.ndarray  # (iterations + 1, n) radians: the start angles, then each iteration's


def flipper_collisions(scene: Scene, angles: np.ndarray) -> np.ndarray:
    """Which flippers (n,) penetrate the terrain with their joints at ``angles``."""
    m, d = scene.model, scene.data
    d.qpos[scene.flipper_qpos] = angles
    mujoco.mj_kinematics(m, d)
    mujoco.mj_collision(m, d)
    hit = np.zeros(len(angles), dtype=bool)
    if d.ncon:
        touching = d.contact.geom[d.contact.dist < 0].ravel()  # (pairs of) geoms in penetration
        k = scene.geom_flipper[touching]
        hit[k[k >= 0]] = True
    return hit


def articulate(scene: Scene, robot, tolerance: float | None) -> ArticulationResult:
    """Run Algorithm 2 on the scene's current state; leaves the flippers at the result.

    Parameters
    ----------
    tolerance : radians, or None
        After a flipper's first colliding step, bisect between its last free angle and that step
        until the bracket is narrower than ``tolerance`` (None = the paper's plain steps).
    """
    m = scene.model
    saved_contype = m.geom_contype.copy()
    # only the flippers move in this stage: test only their geoms against the terrain
    m.geom_contype[(scene.geom_flipper < 0) & (np.arange(m.ngeom) != scene.terrain_geom)] = 0
    try:
        result = _lower_flippers(scene, robot, tolerance)
    finally:
        m.geom_contype[:] = saved_contype
    flipper_collisions(scene, result.angles)  # all geoms again: the contacts of the whole robot
    return result


def _lower_flippers(scene: Scene, robot, tolerance: float | None) -> ArticulationResult:
    n = robot.n_flippers
    angles = np.array([f.start for f in robot.flippers])
    step = np.array([f.increment for f in robot.flippers])
    upper = np.array([f.limits[1] for f in robot.flippers])
    _check_step_count(robot, angles, step, upper)
    stopped = np.zeros(n, dtype=bool)
    in_contact = np.zeros(n, dtype=bool)
    at_limit = np.zeros(n, dtype=bool)
    free_below = np.full(n, np.nan)  # last angle known free of the terrain
    iterations = 0
    history = [angles.copy()]
    while not stopped.all():
        iterations += 1
        hit = flipper_collisions(scene, angles)
        for k in np.nonzero(~stopped)[0]:
            if hit[k]:
                stopped[k], in_contact[k] = True, True
            elif angles[k] + step[k] <= upper[k]:
                free_below[k] = angles[k]
                angles[k] += step[k]
            elif angles[k] < upper[k]:
                # the paper sets the limit when it is met before contact; check the limit itself next
                free_below[k] = angles[k]
                angles[k] = upper[k]
            else:
                stopped[k], at_limit[k] = True, True
        history.append(angles.copy())
    if tolerance is not None:
        refine = in_contact & np.isfinite(free_below)
        lo, hi = free_below.copy(), angles.copy()
        while refine.any() and (hi[refine] - lo[refine]).max() > tolerance:
            iterations += 1
            mid = np.where(refine, (lo + hi) / 2, angles)
            hit = flipper_collisions(scene, mid)
            hi = np.where(refine & hit, mid, hi)
            lo = np.where(refine & ~hit, mid, lo)
            refine &= (hi - lo) > tolerance
            history.append(np.where(in_contact & np.isfinite(free_below), hi, angles))
        angles = np.where(in_contact & np.isfinite(free_below), hi, angles)
    history.append(angles)
    return ArticulationResult(angles, in_contact, at_limit, iterations, np.array(history))


def _check_step_count(robot, angles, step, upper) -> None:
    """Refuse increments that would make Algorithm 2 loop (near) forever (a model built in code
    bypasses the robot file's check)."""
    from ..robot.loading import MAX_FLIPPER_STEPS

    with np.errstate(divide="ignore", invalid="ignore"):
        count = np.where(step > 0, np.ceil((upper - angles) / step), np.inf)
    bad = np.nonzero(~(count <= MAX_FLIPPER_STEPS))[0]
    if len(bad):
        f = robot.flippers[int(bad[0])]
        raise InputError(f"flipper {f.name}: increment {np.degrees(f.increment):.3g} deg needs more than "
                         f"{MAX_FLIPPER_STEPS} steps over its range: use a larger increment_deg")
