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
from .._checks import check_finite_float
from ..terrain.dem import Terrain
from ..terrain.surface import footprint_reason

TERRAIN_GEOM = "terrain"
_CACHE: dict = {}
_CACHE_SIZE = 8


@dataclass(frozen=True)
class ContactSettings:
    """MuJoCo's contact and solver settings of the scene (`CONTACT_MODES`: the ones in use).

    cone : ``"elliptic"`` or ``"pyramidal"`` friction cone.
    impratio : ratio of frictional to normal constraint impedance; > 1 makes friction harder
        (MuJoCo recommends it with elliptic cones).
    noslip_iterations : iterations of MuJoCo's no-slip post-pass (0 = off).
    condim : 3 (tangential friction only), 4 (+ torsional) or 6 (+ rolling).
    torsional, rolling : friction coefficients about the normal and for rolling, m.
    solref : (time constant s, damping ratio) of the robot's geoms.
    solimp : (d0, dwidth, width m) of the robot's geoms' impedance. A contact mixes the robot's
        and the terrain's (their mean).
    terrain_solref, terrain_solimp : the terrain's, or None for MuJoCo's defaults (0.02 1 and
        0.9 0.95 0.001).
    margin : m, contacts are detected this far before the geoms touch; they only push at
        ``margin - gap`` (the robot's geoms carry both; gap = margin keeps the rest height).
    memory_mb : MuJoCo's arena for contacts and constraints, MiB (None: MuJoCo's default).
    iterations, tolerance : the main solver's iteration cap and tolerance.
    """

    cone: str = "elliptic"
    impratio: float = 1.0
    noslip_iterations: int = 0
    condim: int = 3
    torsional: float = 0.005
    rolling: float = 0.0001
    solref: tuple[float, float] = (0.02, 1.0)
    solimp: tuple[float, float, float] = (0.95, 0.99, 0.001)
    terrain_solref: tuple[float, float] | None = None
    terrain_solimp: tuple[float, float, float] | None = None
    margin: float = 0.0
    memory_mb: int | None = None
    iterations: int = 100
    tolerance: float = 1e-8

    def option_xml(self) -> str:
        return (f'cone="{self.cone}" impratio="{self.impratio:.6g}" noslip_iterations="{self.noslip_iterations}" '
                f'iterations="{self.iterations}" tolerance="{self.tolerance:.6g}"')

    def geom_xml(self, friction: float, terrain: bool = False) -> str:
        """Attributes of the robot's geoms, or of the terrain's."""
        xml = f'condim="{self.condim}" friction="{friction:.6g} {self.torsional:.6g} {self.rolling:.6g}"'
        solref, solimp = (self.terrain_solref, self.terrain_solimp) if terrain else (self.solref, self.solimp)
        if solref is not None:
            xml += f' solref="{_join(solref)}"'
        if solimp is not None:
            xml += f' solimp="{_join(solimp)}"'
        if self.margin and not terrain:
            xml += f' margin="{self.margin:.6g}" gap="{self.margin:.6g}"'
        return xml


def _join(values) -> str:
    return " ".join(f"{v:.6g}" for v in values)


BASELINE_CONTACT = ContactSettings()  # the scene before issue 11: soft elliptic friction creeps

# The contact modes of `AssessOptions.contact` (issue 11; measured by bench/friction_hold.py,
# docs/physics-contact.md):
# - "noslip": friction that holds. Pyramidal cones with 50 iterations of MuJoCo's no-slip pass,
#   which solves friction without the regularisation that lets MuJoCo's soft friction creep (with
#   elliptic cones the pass moved the rest pose on planes; with pyramids it does not). The pass
#   works on the dense constraint matrix, so a step costs 3-4 x more on rough ground (more on
#   flat ground, whose height field makes the most contacts), and it needs a larger arena
#   (reserved, not touched: resident memory stays small).
# - "elliptic": elliptic cones with impratio 3 (friction 3 x harder than the baseline's): the
#   cheap mode, as fast per step as the baseline, converging on more states than it, but its
#   friction still creeps on some rough ground.
CONTACT_MODES = {
    "noslip": ContactSettings(cone="pyramidal", noslip_iterations=50, memory_mb=256),
    "elliptic": ContactSettings(impratio=3.0),
}
# A pyramid's edges are mu * tangent + normal: past mu of about 3 its contacts get soft along the
# normal (the robot sinks 1.3 mm at mu 5, 5 mm at mu 8) and at the paper's mu = 50 it falls
# through the ground, so larger frictions use the elliptic mode.
PYRAMIDAL_MAX_FRICTION = 3.0


def contact_for(mode: str, friction: float) -> ContactSettings:
    """The contact settings of a scene in contact ``mode`` with Coulomb coefficient ``friction``."""
    if mode not in CONTACT_MODES:
        raise InputError(f"unknown contact mode {mode!r}; expected one of {', '.join(CONTACT_MODES)}")
    settings = CONTACT_MODES[mode]
    if settings.cone == "pyramidal" and friction > PYRAMIDAL_MAX_FRICTION:
        return CONTACT_MODES["elliptic"]
    return settings


@dataclass(frozen=True)
class PatchFrame:
    """Where a simulated patch sits in the world: patch-local = world - offset."""

    offset: np.ndarray  # (3,) world x, y of the patch centre and the patch's base height

    def to_world(self, points) -> np.ndarray:
        return np.asarray(points, dtype=float) + self.offset


def patch_half_size(robot: RobotModel, margin: float) -> float:
    """Half side of the simulated square patch, metres."""
    return robot.reach + margin


def _elevation_scale(height_range: float) -> float:
    """Height field z scale: a power of two >= the range (>= 1 m), so few scenes are compiled."""
    return float(2.0 ** max(0, int(np.ceil(np.log2(max(height_range, 1e-9))))))


class Scene:
    """A compiled MuJoCo model of ``robot`` on an n x n height field, with its data and lookups."""

    def __init__(self, robot: RobotModel, n: int, resolution: float, z_scale: float, timestep: float,
                 friction: float, contact: ContactSettings = BASELINE_CONTACT):
        self.robot = robot
        self.reach = float(robot.reach)  # the property recomputes it (10 us): read every step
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
{f'<size memory="{contact.memory_mb}M"/>' if contact.memory_mb else ""}
<option timestep="{timestep:.6g}" integrator="implicitfast" {contact.option_xml()} gravity="0 0 -9.81">
  <flag energy="disable"/>
</option>
<default>
  <default class="robot"><geom contype="1" conaffinity="0" {contact.geom_xml(friction)}/></default>
</default>
<asset>
<hfield name="{TERRAIN_GEOM}" nrow="{n}" ncol="{n}" size="{half:.9g} {half:.9g} {z_scale:.9g} {max(0.1, z_scale / 4):.6g}"/>
{parts.assets}
</asset>
<worldbody>
<geom name="{TERRAIN_GEOM}" type="hfield" hfield="{TERRAIN_GEOM}" contype="0" conaffinity="1"
  {contact.geom_xml(friction, terrain=True)}/>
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
        self.contype = m.geom_contype.copy()  # as compiled (Algorithm 2 masks it for a while)
        # only the flippers move in Algorithm 2: it tests only their geoms against the terrain
        self.contype_flippers = np.where((self.geom_flipper < 0) & (np.arange(m.ngeom) != self.terrain_geom), 0,
                                         self.contype).astype(self.contype.dtype)
        self.body_ids = {name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
                         for name in {p.body for p in collision_primitives(robot)}}

    def load_patch(self, heights_local: np.ndarray) -> None:
        """Write patch heights (n, n), metres above the patch base, into the height field."""
        self.model.hfield_data[:] = (heights_local / self.z_scale).ravel()


def get_scene(robot: RobotModel, n: int, resolution: float, height_range: float, timestep: float,
              friction: float | None, contact_mode: str = "elliptic") -> Scene:
    """A cached `Scene` for this robot, patch size and options (compiled on first use); a friction
    of None is the robot's own (`RobotModel.friction`)."""
    friction = float(robot.friction if friction is None else friction)
    contact = contact_for(contact_mode, friction)
    key = (robot, n, round(resolution, 12), _elevation_scale(height_range), timestep, friction, contact)
    scene = _CACHE.get(key)
    if scene is None:
        if len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        scene = Scene(robot, n, resolution, key[3], timestep, friction, contact)
        _CACHE[key] = scene
    return scene


@dataclass(frozen=True)
class Patch:
    """The DEM patch simulated for one query."""

    terrain: Terrain          # the patch, in world coordinates
    heights_local: np.ndarray  # (n, n), metres above ``frame.offset[2]``
    frame: PatchFrame


UNKNOWN_DEPTH = 1.0  # m below the lowest known cell: where a simulated patch puts unknown cells


def off_patch_reason(scene: "Scene", h_range: float | None = None) -> str:
    """Why the chassis is off the simulated patch ("" when it is on it): it fell through the
    terrain (below its lowest cell by more than half the robot's reach), slid beyond its edge, or
    (given the patch's height range ``h_range``, m) flew above it. MuJoCo raises no warning for
    these; Algorithm 1 checks it every step and stops at once."""
    cx, cy, cz = scene.data.xpos[scene.chassis_body]
    reach = scene.reach
    half = (scene.n - 1) / 2 * scene.resolution
    if not (np.isfinite(cz) and cz >= -0.5 * reach):
        return f"the robot fell through the terrain (chassis {-cz:.3g} m below its lowest cell)"
    if max(abs(cx), abs(cy)) > half:
        return (f"the robot slid off the simulated patch ({max(abs(cx), abs(cy)):.3g} m from its centre, "
                f"half-size {half:.3g} m)")
    if h_range is not None and cz > h_range + 5 * reach:
        return f"the robot left the terrain upwards (chassis {cz - h_range:.3g} m above it)"
    return ""


def extract_patch(terrain: Terrain, robot: RobotModel, x: float, y: float, margin: float) -> Patch:
    """The square patch around (x, y) that the scene simulates; `InputError` when it is unusable.

    Which states a DEM can answer is the rule both stabilisers share
    (`tracktrav.terrain.surface.footprint_code`: the robot's reach plus a cell and a half on the map
    and known). Cells of the patch beyond that, unknown or beyond the map's edge, become a void
    ``UNKNOWN_DEPTH`` below the lowest known cell: the robot can rest on nothing it has not seen,
    and the DEM itself is left unchanged (its NaNs stay NaN for the costs).
    """
    x, y = check_finite_float(x, "x"), check_finite_float(y, "y")
    reason = footprint_reason(terrain, x, y, robot.reach)
    if reason:
        raise InputError(f"state (x={x:.3f}, y={y:.3f}) cannot be assessed: {reason}")
    res = terrain.resolution
    half = int(np.ceil(patch_half_size(robot, margin) / res))
    n = 2 * half + 1
    # the centre cell and the patch's origin in the terrain's frame (`Terrain.frame`): a window of a
    # DEM cuts the whole DEM's patch, same heights and same origin floats
    (ox, oy), (r0, c0) = terrain.frame
    jc = int(np.rint((x - ox) / res)) - c0
    ic = int(np.rint((y - oy) / res)) - r0
    h = np.full((n, n), np.nan)
    rows, cols = terrain.shape
    i0, j0 = ic - half, jc - half
    si, sj = max(i0, 0), max(j0, 0)
    ei, ej = min(i0 + n, rows), min(j0 + n, cols)
    h[si - i0:ei - i0, sj - j0:ej - j0] = terrain.heights[si:ei, sj:ej]
    patch = Terrain(h, res, (ox + (j0 + c0) * res, oy + (i0 + r0) * res))
    unknown = np.isnan(h)
    if unknown.any():
        h = np.where(unknown, np.nanmin(h) - UNKNOWN_DEPTH, h)
    base = float(h.min())
    n = h.shape[0]
    centre = patch.origin + (n - 1) / 2 * patch.resolution
    return Patch(patch, h - base, PatchFrame(np.array([centre[0], centre[1], base])))
