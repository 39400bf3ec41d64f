"""The MuJoCo scene: the robot on a height field holding a local patch of the DEM.

MuJoCo height fields have no mid-phase, so each query simulates only the patch around the pose
(the robot's reach plus a margin). A compiled scene is reused by every query of the same robot,
patch size and physics options: only ``hfield_data`` changes between queries.

Patch-local frame: the height field is centred on the DEM cell nearest the pose and its heights
are taken relative to the patch's lowest cell, so the scene's coordinates stay small whatever the
map's extent and elevation; `PatchFrame` converts back to world coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ..errors import InputError
from ..robot.export import FREEJOINT, bogie_joint, flipper_joint, mjcf_robot
from ..robot.geometry import collision_primitives
from ..robot.model import RobotModel
from ..terrain.dem import Terrain

TERRAIN_GEOM = "terrain"
_CACHE: dict = {}
_CACHE_SIZE = 8


@dataclass(frozen=True)
class PatchFrame:
    """Where a simulated patch sits in the world: patch-local = world - offset."""

    offset: np.ndarray  # (3,) world x, y of the patch centre and the patch's base height

    def to_world(self, points) -> np.ndarray:
        return np.asarray(points, dtype=float) + self.offset

    def to_local(self, points) -> np.ndarray:
        return np.asarray(points, dtype=float) - self.offset


def patch_half_size(robot: RobotModel, margin: float) -> float:
    """Half side of the simulated square patch, metres."""
    return robot.reach + margin


def _elevation_scale(height_range: float) -> float:
    """Height field z scale: a power of two >= the range (>= 1 m), so few scenes are compiled."""
    return float(2.0 ** max(0, int(np.ceil(np.log2(max(height_range, 1e-9))))))


class Scene:
    """A compiled MuJoCo model of ``robot`` on an n x n height field, with its data and lookups."""

    def __init__(self, robot: RobotModel, n: int, resolution: float, z_scale: float, timestep: float,
                 friction: float):
        self.robot = robot
        self.n = n
        self.resolution = resolution
        self.z_scale = z_scale
        half = (n - 1) * resolution / 2
        parts = mjcf_robot(robot)
        hold = "\n".join(
            f'<joint name="hold_{f.name}" joint1="{flipper_joint(f.name)}" polycoef="{f.start:.6g} 0 0 0 0"/>'
            for f in robot.flippers)
        xml = f"""<mujoco model="{robot.name}_on_patch">
<compiler angle="radian"/>
<option timestep="{timestep:.6g}" integrator="implicitfast" cone="elliptic" gravity="0 0 -9.81">
  <flag energy="disable"/>
</option>
<default>
  <default class="robot"><geom contype="1" conaffinity="0" condim="3"
    friction="{friction:.6g} 0.005 0.0001" solref="0.02 1" solimp="0.95 0.99 0.001"/></default>
</default>
<asset>
<hfield name="{TERRAIN_GEOM}" nrow="{n}" ncol="{n}" size="{half:.9g} {half:.9g} {z_scale:.9g} {max(0.1, z_scale / 4):.6g}"/>
{parts.assets}
</asset>
<worldbody>
<geom name="{TERRAIN_GEOM}" type="hfield" hfield="{TERRAIN_GEOM}" contype="0" conaffinity="1" condim="3"
  friction="{friction:.6g} 0.005 0.0001"/>
{parts.body}
</worldbody>
<equality>
{parts.equality}
{hold}
</equality>
</mujoco>"""
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.chassis_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "chassis")
        self.terrain_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, TERRAIN_GEOM)
        self.free_qpos = m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, FREEJOINT)]

        def qadr(name):
            return m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)]

        self.flipper_qpos = np.array([qadr(flipper_joint(f.name)) for f in robot.flippers], dtype=int)
        self.bogie_qpos = np.array([qadr(bogie_joint(t.name)) for t in robot.bogie_tracks], dtype=int)
        self.hold_eq = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, f"hold_{f.name}")
                                 for f in robot.flippers], dtype=int)
        # geom id -> flipper index (-1 for the rest), to tell which flipper touches the terrain
        self.geom_flipper = np.full(m.ngeom, -1, dtype=int)
        for k, f in enumerate(robot.flippers):
            self.geom_flipper[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f.name)] = k
        self.body_ids = {name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
                         for name in {p.body for p in collision_primitives(robot)}}

    def load_patch(self, heights_local: np.ndarray) -> None:
        """Write patch heights (n, n), metres above the patch base, into the height field."""
        self.model.hfield_data[:] = (heights_local / self.z_scale).ravel()


def get_scene(robot: RobotModel, n: int, resolution: float, height_range: float, timestep: float,
              friction: float) -> Scene:
    """A cached `Scene` for this robot, patch size and options (compiled on first use)."""
    key = (robot, n, round(resolution, 12), _elevation_scale(height_range), timestep, friction)
    scene = _CACHE.get(key)
    if scene is None:
        if len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        scene = Scene(robot, n, resolution, key[3], timestep, friction)
        _CACHE[key] = scene
    return scene


@dataclass(frozen=True)
class Patch:
    """The DEM patch simulated for one query."""

    terrain: Terrain          # the patch, in world coordinates
    heights_local: np.ndarray  # (n, n), metres above ``frame.offset[2]``
    frame: PatchFrame


UNKNOWN_DEPTH = 1.0  # m below the lowest known cell: where a simulated patch puts unknown cells


def extract_patch(terrain: Terrain, robot: RobotModel, x: float, y: float, margin: float) -> Patch:
    """The square patch around (x, y) that the scene simulates; `InputError` when it is unusable.

    Every cell within the robot's reach (plus one cell) must be known. Unknown cells beyond it, in
    the margin, become a void ``UNKNOWN_DEPTH`` below the lowest known cell: the robot can rest on
    nothing it has not seen, and the DEM itself is left unchanged (its NaNs stay NaN for the costs).
    """
    patch = terrain.crop(x, y, patch_half_size(robot, margin))
    h = patch.heights
    unknown = np.isnan(h)
    if unknown.any():
        xs, ys = patch.xy_grid()
        under = np.hypot(xs - x, ys - y) <= robot.reach + patch.resolution
        if (unknown & under).any():
            raise InputError(f"terrain has unknown (NaN) cells within {robot.reach:.2f} m of (x={x:.3f}, y={y:.3f}); "
                             "the robot needs known ground under it")
        h = np.where(unknown, np.nanmin(h) - UNKNOWN_DEPTH, h)
    base = float(h.min())
    n = h.shape[0]
    centre = patch.origin + (n - 1) / 2 * patch.resolution
    return Patch(patch, h - base, PatchFrame(np.array([centre[0], centre[1], base])))
