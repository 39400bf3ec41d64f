"""Algorithm 1 of the paper: overlay the robot above the terrain and step until it is at rest."""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from ..robot.geometry import body_poses, collision_primitives, underside_samples
from ..robot.model import RobotModel
from ..terrain.features import fit_plane
from ..transforms import matrix_from_rpy, quat_from_matrix, rpy_from_plane
from .guards import check_step, warning_counts
from .scene import Patch, Scene, off_patch_reason


@dataclass
class SettleResult:
    """The chassis at rest (patch-local frame) and how it got there."""

    converged: bool
    steps: int
    speed_history: np.ndarray  # (steps, 2): linear m/s, angular rad/s
    qpos_history: np.ndarray   # (steps + 1, nq): the joint positions before the first step and after each


_OUTLINE_CACHE: dict = {}


def robot_outline(robot: RobotModel) -> dict[str, np.ndarray]:
    """Points on the robot's lower surfaces, (P_b, 3) in each body's frame, keyed by body.

    The terrain-facing samples of the base plus the flipper hull vertices: enough to place the
    robot's lowest point at the overlay.
    """
    cached = _OUTLINE_CACHE.get(robot)
    if cached is None:
        points, bodies = underside_samples(robot, 0.04)
        bodies = np.array(bodies)
        cached = {b: points[bodies == b] for b in np.unique(bodies)}
        for p in collision_primitives(robot):
            if p.kind == "hull":
                cached[p.body] = p.vertices
        _OUTLINE_CACHE[robot] = cached
    return cached


def plane_orientation(patch: Patch, robot: RobotModel, x_local: float, y_local: float, yaw: float):
    """(roll, pitch) that align the base with the best-fit plane of the terrain under the robot."""
    terrain = patch.terrain
    xs, ys = terrain.xy_grid()
    cx, cy = patch.frame.offset[:2]
    near = np.hypot(xs - cx - x_local, ys - cy - y_local) <= robot.reach
    plane = fit_plane(xs[near], ys[near], patch.heights_local[near])
    return rpy_from_plane(plane.a, plane.b, yaw)


def overlay_height(patch: Patch, robot: RobotModel, x_local: float, y_local: float, yaw: float, roll: float,
                   pitch: float, bogie_angles, drop_height: float) -> float:
    """Base height (patch-local) that puts the robot's lowest point ``drop_height`` above the terrain."""
    terrain = patch.terrain
    cx, cy = patch.frame.offset[:2]
    poses = body_poses(robot, bogie_angles)
    base = np.vstack([pts @ poses[b][0].T + poses[b][1] for b, pts in robot_outline(robot).items()])
    world = base @ matrix_from_rpy(roll, pitch, yaw).T + np.array([x_local, y_local, 0.0])
    ground = terrain.height_at(world[:, 0] + cx, world[:, 1] + cy) - patch.frame.offset[2]
    return float(np.nanmax(ground - world[:, 2])) + drop_height


def reset_robot(scene: Scene, robot: RobotModel, x: float, y: float, z: float, roll: float, pitch: float,
                yaw: float, bogie_angles) -> None:
    """Put the robot at a pose (patch-local), flippers held at their start angles, at rest."""
    m, d = scene.model, scene.data
    mujoco.mj_resetData(m, d)
    a = scene.free_qpos
    d.qpos[a:a + 3] = (x, y, z)
    d.qpos[a + 3:a + 7] = quat_from_matrix(matrix_from_rpy(roll, pitch, yaw))
    for k, f in enumerate(robot.flippers):
        d.qpos[scene.flipper_qpos[k]] = f.start
        m.eq_data[scene.hold_eq[k], 0] = f.start
    d.qpos[scene.bogie_qpos] = bogie_angles
    mujoco.mj_forward(m, d)


def settle(scene: Scene, options, state: dict) -> SettleResult:
    """Step until the chassis's linear and angular speeds stay below the tolerances.

    Both speeds must stay below ``options.linear_tolerance`` / ``options.angular_tolerance`` for
    ``options.rest_steps`` consecutive steps; at ``options.max_steps`` the result is returned with
    ``converged=False``. Every step is guarded (`PhysicsError` on warnings or NaN).
    """
    m, d = scene.model, scene.data
    v_adr = m.jnt_dofadr[0]
    history = np.empty((options.max_steps, 2))
    # kept for the pictures of the paper's Fig. 4 (a copy of 13-odd numbers costs ~1 % of a step)
    qpos_history = np.empty((options.max_steps + 1, m.nq))
    qpos_history[0] = d.qpos
    calm = 0
    warnings_before = warning_counts(d)
    for step in range(options.max_steps):
        mujoco.mj_step(m, d)
        check_step(d, warnings_before, state)
        v = d.qvel[v_adr:v_adr + 6]
        linear = math.sqrt(v[:3] @ v[:3])
        angular = math.sqrt(v[3:] @ v[3:])
        history[step] = (linear, angular)
        qpos_history[step + 1] = d.qpos
        calm = calm + 1 if (linear < options.linear_tolerance and angular < options.angular_tolerance) else 0
        if off_patch_reason(scene):  # left the simulated patch: no rest to wait for (the state names it)
            return SettleResult(False, step + 1, history[:step + 1].copy(), qpos_history[:step + 2].copy())
        if calm >= options.rest_steps:
            return SettleResult(True, step + 1, history[:step + 1].copy(), qpos_history[:step + 2].copy())
    return SettleResult(False, options.max_steps, history, qpos_history)
