"""One query through the physics stabiliser: patch, Algorithm 1, Algorithm 2, world-frame state."""

from __future__ import annotations

import time
from dataclasses import dataclass

import mujoco
import numpy as np

from ..options import AssessOptions, friction_for
from ..result import TIP_ANGLE, Pose, StableState
from ..robot.geometry import underside_samples
from ..robot.model import RobotModel
from ..status import Status
from ..terrain.dem import Terrain
from ..transforms import matrix_from_quat, rpy_from_matrix, wrap_angle
from .articulate import articulate
from .scene import extract_patch, get_scene, off_patch_reason
from .settle import overlay_height, plane_orientation, reset_robot, settle


@dataclass
class Snapshot(Pose):
    """The robot's configuration at one moment of Algorithm 1 or 2 (world frame), for pictures:
    the base's pose, its bogie and flipper angles (rad).

    ``step`` counts simulation steps (Algorithm 1) or flipper iterations (Algorithm 2); ``time``
    is the simulated time, s (Algorithm 2 takes none).
    """

    label: str
    step: int
    time: float
    bogie_angles: np.ndarray
    flipper_angles: np.ndarray


_UNDERSIDE: dict = {}


def _underside(robot: RobotModel, spacing: float):
    """G's underside samples (P, 3) in their bodies' frames and, per body, the rows it owns."""
    key = (robot, spacing)
    if key not in _UNDERSIDE:
        points, bodies = underside_samples(robot, spacing)
        names = np.array(bodies)
        _UNDERSIDE[key] = (points, {b: np.nonzero(names == b)[0] for b in dict.fromkeys(bodies)})
    return _UNDERSIDE[key]


def stable_state(terrain: Terrain, robot: RobotModel, x: float, y: float, yaw: float,
                 options: AssessOptions) -> StableState:
    """Run Algorithms 1 and 2 at s_path = (x, y, yaw) and return the world-frame state."""
    t0 = time.perf_counter()
    patch = extract_patch(terrain, robot, x, y, options.patch_margin)
    h_range = float(patch.heights_local.max())
    scene = get_scene(robot, patch.heights_local.shape[0], terrain.resolution, h_range, options.timestep,
                      friction_for(robot, options), options.contact)
    scene.load_patch(patch.heights_local)
    xl, yl = np.array([x, y]) - patch.frame.offset[:2]
    start = _quasistatic_start(terrain, robot, x, y, yaw, options, patch) if options.overlay == "quasistatic" else None
    if start is None:  # the paper's overlay
        roll0, pitch0 = plane_orientation(patch, robot, xl, yl, yaw)
        roll0 += options.overlay_roll
        bogies0 = np.zeros(len(robot.bogie_tracks))
        z0 = overlay_height(patch, robot, xl, yl, yaw, roll0, pitch0, bogies0, options.drop_height)
    else:
        z0, roll0, pitch0, bogies0 = start
    reset_robot(scene, robot, xl, yl, z0, roll0, pitch0, yaw, bogies0)
    where = {"x": float(x), "y": float(y), "yaw_deg": float(np.degrees(yaw))}
    settled = settle(scene, options, where)
    off_patch = off_patch_reason(scene, h_range)
    t1 = time.perf_counter()

    m, d = scene.model, scene.data
    d.qvel[:] = 0.0
    art = articulate(scene, robot, options.flipper_tolerance, terrain, patch.frame)
    mujoco.mj_comPos(m, d)
    t2 = time.perf_counter()

    contacts = art.contacts
    chassis = scene.chassis_body
    R = d.xmat[chassis].reshape(3, 3)
    roll, pitch, yaw_final = rpy_from_matrix(R)
    position = patch.frame.to_world(d.xpos[chassis])
    points, rows_of = _underside(robot, options.clearance_spacing)
    underside = np.empty_like(points)
    for body, rows in rows_of.items():
        bid = scene.body_ids[body]
        underside[rows] = points[rows] @ d.xmat[bid].reshape(3, 3).T + d.xpos[bid]
    stages = _stages(scene, patch, settled, art, options.timestep)
    status, reason = _status(settled, roll, pitch, float(position[2]), patch.terrain, off_patch)
    return StableState(
        x=float(position[0]), y=float(position[1]), z=float(position[2]), roll=roll, pitch=pitch, yaw=yaw_final,
        dx=float(position[0] - x), dy=float(position[1] - y), dyaw=float(wrap_angle(yaw_final - yaw)),
        bogie_angles=d.qpos[scene.bogie_qpos].copy(), flipper_angles=art.angles,
        flipper_in_contact=art.in_contact, flipper_at_limit=art.at_limit,
        contacts=patch.frame.to_world(contacts), com=patch.frame.to_world(d.subtree_com[chassis]),
        underside=patch.frame.to_world(underside), vicinity=patch.terrain,
        converged=settled.converged, steps=settled.steps, speed_history=settled.speed_history,
        status=status, reason=reason,
        timings={"stabilize": (t1 - t0) * 1e3, "articulate": (t2 - t1) * 1e3}, stages=stages)


def _quasistatic_start(terrain, robot, x, y, yaw, options, patch):
    """(z patch-local, roll, pitch, bogie angles) of the quasi-static rest at (x, y, yaw); None
    where that solve ends in no pose (a pose its contacts cannot hold, ``slides``, is a start).
    No drop is added: that rest already touches the terrain, and a drop would only add a fall to
    the settle (5 mm: 16 instead of 10 median steps on 60 rough-ground states, and the rests as
    close to the paper's overlay's either way, 0.5 deg at the 95th percentile).
    """
    from ..quasistatic import rest_pose

    status, z, roll, pitch, bogies = rest_pose(terrain, robot, x, y, yaw, options)
    if status not in (Status.REST, Status.SLIDES):  # a pose that slides starts the physics too (it slides there)
        return None
    return z - patch.frame.offset[2], roll, pitch, bogies


#: a base this far (m) below the lowest known ground has fallen off the simulated patch.
FALL_DEPTH = 0.3


def _status(settled, roll: float, pitch: float, z: float, ground: Terrain, off_patch: str) -> tuple[Status, str]:
    """(status, reason) of a physics settle (`tracktrav.status.Status`). ``ground`` is the simulated
    patch: below its lowest known cell the robot has fallen off what was simulated (and a window of a
    DEM cuts the same patch as the whole DEM, so a tiled map gets the same status)."""
    if off_patch:
        return Status.LEFT_TERRAIN, f"left the terrain: {off_patch}"
    if max(abs(roll), abs(pitch)) > TIP_ANGLE:
        return Status.TIPPED_OVER, (f"tipped over: roll {np.degrees(roll):.1f} deg, pitch {np.degrees(pitch):.1f} deg "
                               f"(limit {np.degrees(TIP_ANGLE):.0f} deg)")
    if z < float(np.nanmin(ground.heights)) - FALL_DEPTH:
        return Status.LEFT_TERRAIN, f"left the terrain: the base fell to z = {z:.2f} m, below the known ground"
    if not settled.converged:
        return Status.NOT_CONVERGED, f"not converged: still moving after {settled.steps} steps (the cap)"
    return Status.REST, ""


def _stages(scene, patch, settled, art, timestep: float) -> tuple[Snapshot, ...]:
    """Six snapshots like the paper's Fig. 4: Algorithm 1 at its start, half-way and at rest, then
    Algorithm 2 from the chassis at rest, half-way in flipper travel, and at the result."""
    a = scene.free_qpos

    def snap(label, step, time, qpos, flippers):
        position = patch.frame.to_world(qpos[a:a + 3])
        roll, pitch, yaw = rpy_from_matrix(matrix_from_quat(qpos[a + 3:a + 7]))
        return Snapshot(x=float(position[0]), y=float(position[1]), z=float(position[2]), roll=roll, pitch=pitch,
                        yaw=yaw, label=label, step=int(step), time=float(time),
                        bogie_angles=qpos[scene.bogie_qpos].copy(),
                        flipper_angles=np.asarray(flippers, dtype=float).copy())

    q = settled.qpos_history
    start = q[0, scene.flipper_qpos]
    mid_step = len(q) // 2
    rest = q[-1]
    angles = art.angle_history
    travel = np.abs(angles - angles[0]).sum(axis=1)
    mid_iter = int(np.argmax(travel >= travel[-1] / 2))  # half-way in flipper travel, not in iterations
    return (snap("Algorithm 1: initial", 0, 0.0, q[0], start),
            snap("Algorithm 1: intermediate", mid_step, mid_step * timestep, q[mid_step], start),
            snap("Algorithm 1: at rest", len(q) - 1, (len(q) - 1) * timestep, rest, start),
            snap("Algorithm 2: chassis at rest", 0, 0.0, rest, angles[0]),
            snap("Algorithm 2: intermediate", mid_iter, 0.0, rest, angles[mid_iter]),
            snap("Algorithm 2: final", len(angles) - 1, 0.0, rest, angles[-1]))
