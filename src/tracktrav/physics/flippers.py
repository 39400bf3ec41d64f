"""Algorithm 2 by geometry: every flipper's first-contact angle with the chassis and bogies held
where Algorithm 1 left them, from the compiled robot and the DEM's surface (no MuJoCo query).

With the chassis fixed, lowering a flipper until it touches the terrain is pure geometry: the
flipper's hull (the same vertices MuJoCo collides) turns about its hinge until it meets the DEM's
triangulated surface (the same triangles MuJoCo's height field has). The quasi-static solver's
exact first-contact kernels (`tracktrav.geometry.flippers.first_contacts`, with its grazing
rule: in contact within `GRAZE` of the surface, vertically) answers it; this module only feeds it
the pose the physics settle ended with.
"""

from __future__ import annotations

import math

import numpy as np

from ..geometry.flippers import first_contacts
from ..robot.compiled import compile_robot
from ..robot.model import RobotModel
from ..terrain.surface import FOOTPRINT_OK, footprint_code, grid_of

_ROBOTS: dict = {}


def _robot_arrays(robot: RobotModel):
    """(`RobotArrays`, reach m) of ``robot``, cached by identity: `compile_robot`'s cache hashes the
    whole model and `RobotModel.reach` recomputes it (tens of microseconds a query)."""
    hit = _ROBOTS.get(id(robot))
    if hit is None or hit[0] is not robot:
        if len(_ROBOTS) > 32:
            _ROBOTS.clear()
        hit = _ROBOTS[id(robot)] = (robot, compile_robot(robot).arrays, float(robot.reach))
    return hit[1], hit[2]


def flipper_contacts(terrain, robot: RobotModel, R: np.ndarray, T: np.ndarray, bogie_angles: np.ndarray,
                     tolerance: float | None, overshoot: float, patch_centre: np.ndarray | None = None,
                     patch_half: float = math.inf):
    """Each flipper's first-contact angle on ``terrain`` with the base at (R, T) in the world.

    Parameters
    ----------
    terrain : Terrain (world frame); robot : RobotModel.
    R : ndarray (3, 3), T : ndarray (3,): base2world, m. bogie_angles : ndarray (nb,), rad.
    tolerance : rad, or None for the paper's plain increments; overshoot : rad (`first_contacts`).
    patch_centre : (2,) world x, y and ``patch_half`` m: the square the simulation holds. The
        answer must come from terrain the simulation had, so a reach that leaves it gives None.

    Returns
    -------
    (angles (nf,) rad, flags (nf,) int8 CONTACT 1 / AT_LIMIT 2), or None where geometry
    cannot answer: the robot's reach (plus a cell and a half) at the final pose leaves the map,
    the known terrain or the simulated patch.
    """
    grid = grid_of(terrain)
    x, y = float(T[0]), float(T[1])
    arrays, reach = _robot_arrays(robot)
    code, slope = footprint_code(grid, x, y, reach)
    if code != FOOTPRINT_OK:
        return None
    if patch_centre is not None:
        far = max(abs(x - patch_centre[0]), abs(y - patch_centre[1])) + reach + 1.5 * terrain.resolution
        if far > patch_half:
            return None
    nf = robot.n_flippers
    angles = np.empty(nf)
    flags = np.zeros(nf, np.int8)
    ok = first_contacts(arrays, grid, np.ascontiguousarray(R, dtype=float), np.ascontiguousarray(T, dtype=float),
                        np.ascontiguousarray(bogie_angles, dtype=float), float(slope),
                        -1.0 if tolerance is None else float(tolerance), float(overshoot), angles, flags)
    return (angles, flags) if ok else None
