"""MuJoCo's own offscreen renderer (EGL or OSMesa): the robot at given configurations on a terrain
patch, with the `Overlays` drawn into the scene.

The picture is made from a model of its own (not the physics scene): the terrain patch as a height
field textured with its height colours and a 0.5 m grid, and the robot's collision shapes posed
by their joints. Coordinates are patch-local (world minus the patch centre and base height), so the
GPU's single-precision floats stay exact on maps in UTM metres.

``MUJOCO_GL`` picks the OpenGL backend as in MuJoCo (``egl`` by default here, ``osmesa``); when
no backend can start, `GLUnavailable` says why and the caller falls back to matplotlib.
"""

from __future__ import annotations

import atexit
import math
import os
from dataclasses import dataclass

import mujoco
import numpy as np

from ..physics import guards as _guards  # noqa: F401 - MuJoCo warnings: into our errors, no MUJOCO_LOG.TXT
from ..robot.export import FREEJOINT, bogie_joint, flipper_joint, mjcf_robot
from ..robot.geometry import collision_primitives
from ..robot.model import RobotModel
from ..terrain.dem import Terrain
from ..transforms import matrix_from_rpy, quat_from_matrix
from .overlays import Overlays
from .relief import height_colours

# see-through, so that the contacts and the centre of mass inside show
CHASSIS_RGBA = (0.22, 0.42, 0.88, 0.45)
TRACK_RGBA = (0.22, 0.22, 0.25, 0.5)
FLIPPER_RGBA = (0.55, 0.58, 0.66, 0.5)
MARK_EMISSION = 0.5  # the marks keep their colour in shadow and behind the see-through shapes
TEXELS_PER_CELL = 4  # texels a DEM cell side, for the grid lines; fewer on big patches
MAX_TEXTURE_SIDE = 2048
TERRAIN_CMAP, TERRAIN_SPAN = "terrain", (0.25, 0.8)  # greens, yellows, browns: apart from the marks' colours
GRID_STEP = 0.5  # m between the grid lines drawn on the terrain

_CONTEXTS: dict = {}


class GLUnavailable(RuntimeError):
    """No OpenGL backend could start; the message says which one and why."""


@dataclass(frozen=True)
class Camera:
    """A camera around a target point: ``bearing`` (world, radians counter-clockwise from +x) of the
    camera seen from the target, ``elevation`` (radians above the horizon), ``distance`` (m)."""

    target: np.ndarray
    bearing: float
    elevation: float
    distance: float
    fovy_deg: float = 40.0


def backend_name() -> str:
    return os.environ.get("MUJOCO_GL", "egl").lower()


def _gl_context(width: int, height: int):
    """The process's OpenGL context (made once per size; MuJoCo renders into its own framebuffer)."""
    key = (width, height)
    if key not in _CONTEXTS:
        name = backend_name()
        try:
            if name == "egl":
                from mujoco.egl import GLContext
            elif name == "osmesa":
                from mujoco.osmesa import GLContext
            elif name == "glfw":
                from mujoco.glfw import GLContext
            else:
                raise GLUnavailable(f"MUJOCO_GL={name!r} is not one of egl, osmesa, glfw")
            context = GLContext(width, height)
        except GLUnavailable:
            raise
        except Exception as exc:  # each backend fails its own way (ImportError, RuntimeError, GLError...)
            raise GLUnavailable(f"MuJoCo's {name} OpenGL backend did not start ({type(exc).__name__}: "
                                f"{str(exc).strip().splitlines()[0] if str(exc).strip() else 'no message'})") from exc
        _CONTEXTS[key] = context
    context = _CONTEXTS[key]
    context.make_current()
    return context


@atexit.register
def _free_contexts() -> None:
    """Free the OpenGL contexts while the interpreter can still run their backend's code."""
    for context in _CONTEXTS.values():
        context.free()
    _CONTEXTS.clear()


def _relief_texture(patch: Terrain) -> np.ndarray:
    """Texture (rows * k, cols * k, 3) uint8 of the patch's height colours with a grid, row 0 at +y
    (MuJoCo maps a height field's texture from its far edge)."""
    k = max(1, min(TEXELS_PER_CELL, MAX_TEXTURE_SIDE // max(patch.shape)))
    rgb = np.repeat(np.repeat(height_colours(patch, cmap=TERRAIN_CMAP, span=TERRAIN_SPAN), k, axis=0), k, axis=1)
    x_min, _, y_min, _ = patch.bounds
    r = patch.resolution
    xs = x_min - r / 2 + (np.arange(rgb.shape[1]) + 0.5) * r / k
    ys = y_min - r / 2 + (np.arange(rgb.shape[0]) + 0.5) * r / k
    half_texel = r / k / 2

    def on_grid(v):
        return np.abs(v - GRID_STEP * np.round(v / GRID_STEP)) <= half_texel

    rgb[on_grid(ys), :] *= 0.7
    rgb[:, on_grid(xs)] *= 0.7
    return (np.clip(rgb[::-1], 0, 1) * 255).astype(np.uint8)


def _scene_xml(patch: Terrain, robot: RobotModel, origin: np.ndarray, z_size: float, texture_shape,
               width: int, height: int, fovy_deg: float) -> str:
    """The picture's MJCF: the patch as a textured height field, the robot, a sky and the lights."""
    rows, cols = patch.shape
    half_x = (cols - 1) * patch.resolution / 2
    half_y = (rows - 1) * patch.resolution / 2
    cx, cy = (patch.bounds[0] + patch.bounds[1]) / 2, (patch.bounds[2] + patch.bounds[3]) / 2
    parts = mjcf_robot(robot)
    reach = robot.reach
    return f"""<mujoco model="{robot.name}_picture">
<compiler angle="radian"/>
<visual>
  <global offwidth="{width}" offheight="{height}" fovy="{fovy_deg:.6g}"/>
  <quality shadowsize="2048" offsamples="4"/>
  <headlight ambient="0.45 0.45 0.45" diffuse="0.45 0.45 0.45" specular="0.05 0.05 0.05"/>
  <map znear="0.01" zfar="60"/>
</visual>
<default><default class="robot"><geom contype="0" conaffinity="0"/></default></default>
<asset>
  <texture name="sky" type="skybox" builtin="gradient" rgb1="0.98 0.98 1" rgb2="0.72 0.80 0.90" width="64" height="64"/>
  <texture name="relief" type="2d" builtin="flat" width="{texture_shape[1]}" height="{texture_shape[0]}" rgb1="1 1 1"/>
  <material name="relief" texture="relief" specular="0.05" shininess="0.1"/>
  <hfield name="terrain" nrow="{rows}" ncol="{cols}" size="{half_x:.9g} {half_y:.9g} {z_size:.9g} {0.1 * reach:.6g}"/>
  {parts.assets}
</asset>
<worldbody>
  <light directional="true" pos="0 0 6" dir="0.35 -0.45 -1" diffuse="0.45 0.45 0.45" castshadow="true"/>
  <geom name="terrain" type="hfield" hfield="terrain" material="relief" contype="0" conaffinity="0"
    pos="{cx - origin[0]:.9g} {cy - origin[1]:.9g} 0"/>
  {parts.body}
</worldbody>
</mujoco>"""


class PatchPicture:
    """A compiled picture model of ``robot`` on ``patch``, rendered at any number of configurations.

    Parameters
    ----------
    patch : the terrain around the robot (world coordinates).
    robot : `RobotModel`.
    origin : (3,) world point that becomes the picture model's origin; its z must be at or below
        the patch's lowest known cell (cells below it, and unknown cells, are drawn at it).
    width, height : pixels.
    """

    def __init__(self, patch: Terrain, robot: RobotModel, origin, width: int, height: int, fovy_deg: float = 40.0):
        _gl_context(width, height)
        self.robot = robot
        self.origin = np.asarray(origin, dtype=float)
        self.width, self.height = int(width), int(height)
        base = self.origin[2]
        heights = np.where(np.isfinite(patch.heights), np.clip(patch.heights - base, 0.0, None), 0.0)
        z_size = max(float(heights.max()), 1e-3)
        texture = _relief_texture(patch)
        m = mujoco.MjModel.from_xml_string(_scene_xml(patch, robot, self.origin, z_size, texture.shape, self.width,
                                                      self.height, fovy_deg))
        tex = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TEXTURE, "relief")
        m.tex_data[m.tex_adr[tex]:m.tex_adr[tex] + texture.size] = texture.ravel()
        m.hfield_data[:] = (heights / z_size).ravel()
        for p in collision_primitives(robot):
            gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, p.name)
            m.geom_rgba[gid] = (FLIPPER_RGBA if p.body in {f.name for f in robot.flippers}
                                else CHASSIS_RGBA if p.body == "chassis" and p.name == "chassis" else TRACK_RGBA)
        self.model = m
        self.data = mujoco.MjData(m)
        self.context = mujoco.MjrContext(m, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.context)
        self.scene = mujoco.MjvScene(m, maxgeom=m.ngeom + 2000)
        self.option = mujoco.MjvOption()
        self._free = m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, FREEJOINT)]
        self._flippers = [m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, flipper_joint(f.name))]
                          for f in robot.flippers]
        self._bogies = [m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, bogie_joint(t.name))]
                        for t in robot.bogie_tracks]

    def pose(self, state) -> None:
        """Put the robot at ``state`` (anything with x, y, z, roll, pitch, yaw, bogie_angles, flipper_angles)."""
        d = self.data
        a = self._free
        d.qpos[a:a + 3] = np.array([state.x, state.y, state.z]) - self.origin
        d.qpos[a + 3:a + 7] = quat_from_matrix(matrix_from_rpy(state.roll, state.pitch, state.yaw))
        d.qpos[self._bogies] = state.bogie_angles
        d.qpos[self._flippers] = state.flipper_angles
        mujoco.mj_kinematics(self.model, d)

    def render(self, state, camera: Camera, overlays: Overlays | None = None) -> np.ndarray:
        """RGB image (height, width, 3) uint8 of the robot at ``state`` seen by ``camera``."""
        self.pose(state)
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = np.asarray(camera.target) - self.origin
        cam.distance = camera.distance
        # MuJoCo's azimuth is the direction the camera looks along; elevation < 0 looks down
        cam.azimuth = math.degrees(camera.bearing) + 180.0
        cam.elevation = -math.degrees(camera.elevation)
        self.model.vis.global_.fovy = camera.fovy_deg
        mujoco.mjv_updateScene(self.model, self.data, self.option, None, cam, mujoco.mjtCatBit.mjCAT_ALL, self.scene)
        if overlays is not None:
            self._add_overlays(overlays)
        _gl_context(self.width, self.height)
        rect = mujoco.MjrRect(0, 0, self.width, self.height)
        mujoco.mjr_render(rect, self.scene, self.context)
        image = np.empty((self.height, self.width, 3), dtype=np.uint8)
        mujoco.mjr_readPixels(image, None, rect, self.context)
        return image[::-1].copy()  # OpenGL's row 0 is the bottom

    def _add_overlays(self, overlays: Overlays) -> None:
        scn = self.scene
        eye = np.eye(3).ravel()
        for s in overlays.spheres:
            if scn.ngeom >= scn.maxgeom:
                return
            mujoco.mjv_initGeom(scn.geoms[scn.ngeom], mujoco.mjtGeom.mjGEOM_SPHERE, np.array([s.radius, 0, 0]),
                                np.asarray(s.centre, dtype=float) - self.origin, eye, np.array(s.rgba, dtype=np.float32))
            scn.geoms[scn.ngeom].emission = MARK_EMISSION
            scn.ngeom += 1
        for seg in overlays.segments:
            if scn.ngeom >= scn.maxgeom:
                return
            geom = scn.geoms[scn.ngeom]
            mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), eye,
                                np.array(seg.rgba, dtype=np.float32))
            kind = mujoco.mjtGeom.mjGEOM_ARROW if seg.arrow else mujoco.mjtGeom.mjGEOM_CAPSULE
            mujoco.mjv_connector(geom, kind, seg.width, np.asarray(seg.start, dtype=float) - self.origin,
                                 np.asarray(seg.end, dtype=float) - self.origin)
            geom.emission = MARK_EMISSION
            scn.ngeom += 1

    def close(self) -> None:
        self.context.free()

