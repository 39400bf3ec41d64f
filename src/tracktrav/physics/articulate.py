"""Algorithm 2 of the paper: lower each flipper by its increment until it touches the terrain or
reaches its limit, all flippers in one loop, with the chassis held where Algorithm 1 left it.

Both follow the grazing rule of `tracktrav.quasistatic.GRAZE` (a flipper is in contact where
its hull comes within `GRAZE` of the surface, vertically): they collide with the height field
raised by GRAZE (`grazing_field`). Two implementations give the same angles (within the bisection
tolerance; the tests hold them to it on planes, steps, stairs and rough patches):

- `articulate_by_collision`: the paper's loop on MuJoCo's own collision detection
  (``mj_kinematics`` + ``mj_collision`` per increment, then bisection: about 36 queries, 2-3 ms).
- `articulate` (the default): the chassis does not move in this stage, so each flipper's first
  contact is geometry (`tracktrav.physics.flippers`, numba: the exact first contact of the
  flipper's hull with the DEM's triangles, the shapes MuJoCo collides). One MuJoCo collision of
  the whole robot at the angles found gives the result's contacts, as the loop's last query does;
  a touch that MuJoCo's single-precision shapes do not see there is lowered further with MuJoCo,
  as the loop would. Where geometry cannot answer (the reach at rest leaves the known terrain or
  the simulated patch) it runs `articulate_by_collision`.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass

import mujoco
import numpy as np

from ..errors import InputError
from ..geometry.flippers import GRAZE
from .flippers import flipper_contacts
from .scene import PatchFrame, Scene

#: a flipper found in contact is reported this far (rad) past its exact first contact (at most half
#: the tolerance), so that MuJoCo's collision sees it penetrate and reports its contacts, as the
#: bisection's colliding end did.
CONTACT_OVERSHOOT = 1e-4


@dataclass
class ArticulationResult:
    angles: np.ndarray      # (n,) radians
    in_contact: np.ndarray  # (n,) bool
    at_limit: np.ndarray    # (n,) bool
    iterations: int         # the paper's loop: increments and bisection steps
    angle_history: np.ndarray  # (iterations + 1, n) radians: the start angles, then each iteration's
    contacts: np.ndarray    # (K, 3) patch-local contact points of the whole robot at the result, m
    queries: int = 0        # MuJoCo collision queries made


@contextmanager
def grazing_field(scene: Scene):
    """The scene's height field raised by `GRAZE` while Algorithm 2 collides with it: penetrating
    it is coming within GRAZE of the surface, vertically (the grazing rule). Restored after."""
    saved = scene.model.hfield_data.copy()
    scene.model.hfield_data[:] = saved + GRAZE / scene.z_scale
    try:
        yield
    finally:
        scene.model.hfield_data[:] = saved


def _flippers_only(scene: Scene, on: bool) -> None:
    """Test only the flipper geoms against the terrain (only they move in this stage), or all."""
    scene.model.geom_contype[:] = scene.contype_flippers if on else scene.contype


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


def _penetrating_contacts(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo's current contacts in penetration: points (K, 3) and the flipper of each (-1: none)."""
    d = scene.data
    if not d.ncon:
        return np.zeros((0, 3)), np.zeros(0, dtype=int)
    c = d.contact
    deep = c.dist < 0
    return c.pos[deep].reshape(-1, 3), scene.geom_flipper[c.geom[deep]].max(axis=1)


def articulate(scene: Scene, robot, tolerance: float | None, terrain, frame: PatchFrame) -> ArticulationResult:
    """Run Algorithm 2 on the scene's state at the end of Algorithm 1; leaves the flippers at the
    result and MuJoCo's contacts there in ``scene.data``.

    Parameters
    ----------
    terrain : Terrain, the world DEM the scene's patch was cut from; frame : that patch's frame.
    tolerance : radians, or None
        A flipper in contact ends within ``tolerance`` past its first contact (where MuJoCo sees it
        penetrate, as the bisection's colliding end), None = at the first of the paper's plain
        increments at or past it.

    The contacts are MuJoCo's, of the whole robot at the result.
    """
    d = scene.data
    chassis = scene.chassis_body
    T = frame.to_world(d.xpos[chassis])
    half = (scene.n - 1) / 2 * scene.resolution
    found = flipper_contacts(terrain, robot, d.xmat[chassis].reshape(3, 3), T, d.qpos[scene.bogie_qpos], tolerance,
                             CONTACT_OVERSHOOT if tolerance is None else min(CONTACT_OVERSHOOT, tolerance / 2),
                             frame.offset[:2], half)
    if found is None:
        return articulate_by_collision(scene, robot, tolerance)
    angles, flags = found
    start, step, upper = _flipper_arrays(robot)
    in_contact, at_limit = flags == 1, flags == 2
    with grazing_field(scene):
        # one collision of the whole robot at the final angles: the contacts of the result (as the
        # loop ends), and each flipper found in contact must be among them
        hit = flipper_collisions(scene, angles)
        queries = 1
        miss = in_contact & ~hit
        if miss.any():
            # a touch that MuJoCo's collision (its hull and heights in single precision) sees a
            # little later: go on lowering those flippers as the paper's loop does, from there
            _flippers_only(scene, True)
            try:
                angles, in_contact, at_limit, extra = _search_up(scene, robot, tolerance, angles, miss, in_contact,
                                                                 at_limit)
            finally:
                _flippers_only(scene, False)
            flipper_collisions(scene, angles)
            queries += extra + 1
        contacts = _penetrating_contacts(scene)[0]
    history = _sweep(start, step, angles)
    return ArticulationResult(angles, in_contact, at_limit, len(history) - 1, history, contacts, queries)


def _search_up(scene, robot, tolerance, angles, miss, in_contact, at_limit):
    """Lower the flippers ``miss`` (free for MuJoCo at ``angles``) until MuJoCo sees them touch:
    steps doubling from twice the tolerance (or the paper's increments), then bisection to the
    tolerance. Returns (angles, in_contact, at_limit, queries)."""
    start, step, upper = _flipper_arrays(robot)
    lo = angles.copy()
    hi = np.full(len(angles), np.nan)
    gap = step if tolerance is None else np.full(len(angles), 2 * tolerance)
    searching = miss.copy()
    queries = 0
    while searching.any():
        if tolerance is None:  # the next increment, then the limit
            k = np.floor((lo - start) / step + 1e-9) + 1
            trial = np.minimum(start + k * step, upper)
        else:
            trial = np.minimum(lo + gap, upper)
            gap = 2 * gap
        trial = np.where(searching, trial, angles)
        hit = flipper_collisions(scene, trial)
        queries += 1
        hi = np.where(searching & hit, trial, hi)
        lo = np.where(searching & ~hit, trial, lo)
        searching &= ~hit & (trial < upper)
    found = miss & np.isfinite(hi)
    if tolerance is not None:
        refine = found.copy()
        while refine.any() and (hi[refine] - lo[refine]).max() > tolerance:
            mid = np.where(refine, (lo + hi) / 2, angles)
            hit = flipper_collisions(scene, mid)
            queries += 1
            hi = np.where(refine & hit, mid, hi)
            lo = np.where(refine & ~hit, mid, lo)
            refine &= (hi - lo) > tolerance
    angles = np.where(found, hi, np.where(miss, upper, angles))
    return angles, (in_contact & ~miss) | found, (at_limit & ~miss) | (miss & ~found), queries


_FLIPPER_ARRAYS: dict = {}


def _flipper_arrays(robot):
    """(start, increment, upper limit) of the flippers, (n,) rad each, checked once per robot."""
    hit = _FLIPPER_ARRAYS.get(id(robot))
    if hit is None or hit[0] is not robot:
        start = np.array([f.start for f in robot.flippers])
        step = np.array([f.increment for f in robot.flippers])
        upper = np.array([f.limits[1] for f in robot.flippers])
        _check_step_count(robot, start, step, upper)
        if len(_FLIPPER_ARRAYS) > 32:
            _FLIPPER_ARRAYS.clear()
        hit = _FLIPPER_ARRAYS[id(robot)] = (robot, start, step, upper)
    return hit[1:]


def _sweep(start: np.ndarray, step: np.ndarray, final: np.ndarray) -> np.ndarray:
    """The angles the paper's loop passes through on its way to ``final``: (iterations + 1, n), each
    flipper advancing by its increment per iteration until it reaches its final angle."""
    n = int(np.max(np.ceil((final - start) / step - 1e-9), initial=0))
    k = np.arange(n + 1)[:, None]
    return np.minimum(start + k * step, final)


def articulate_by_collision(scene: Scene, robot, tolerance: float | None) -> ArticulationResult:
    """Run Algorithm 2 on the scene's current state with MuJoCo's collision detection; leaves the
    flippers at the result.

    Parameters
    ----------
    tolerance : radians, or None
        After a flipper's first colliding step, bisect between its last free angle and that step
        until the bracket is narrower than ``tolerance`` (None = the paper's plain steps).
    """
    with grazing_field(scene):
        _flippers_only(scene, True)
        try:
            result = _lower_flippers(scene, robot, tolerance)
        finally:
            _flippers_only(scene, False)
        flipper_collisions(scene, result.angles)  # all geoms again: the contacts of the whole robot
        result.contacts = _penetrating_contacts(scene)[0]
    result.queries = result.iterations + 1
    return result


def _lower_flippers(scene: Scene, robot, tolerance: float | None) -> ArticulationResult:
    n = robot.n_flippers
    start, step, upper = _flipper_arrays(robot)
    angles = start.copy()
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
    return ArticulationResult(angles, in_contact, at_limit, iterations, np.array(history), np.zeros((0, 3)))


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
