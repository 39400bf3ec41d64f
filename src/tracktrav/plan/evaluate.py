"""The planner's state evaluator: stable states on demand, in batches, each state evaluated once.

A state (x, y, yaw) is keyed by its position on a micrometre grid and its yaw on a grid of
1/1000 of the lattice's heading spacing (lattice headings fall exactly on it), so the end of one
move, the start of the next and a sample shared by two moves are one entry. `StateEvaluator.rows`
takes a batch of states, looks each up and hands the missing ones (duplicates once) to the
stabiliser in one call of `tracktrav.assess_many` (either method: `tracktrav.pipeline.stable_states`
picks the stabiliser; the quasi-static one fuses the costs in its kernel).

A state is **traversable** when its status is ``rest`` (by name: every other status, the ones the
stabilisers add included, is refused), its base does not lie where a rise taller than the robot's
step limit is under it (`tracktrav.plan.geometry.tall_cells`), A < 1 (or a lower ``a_limit``),
G > 0 and the chassis does not touch the ground: no contact point lies on the bottom face of the
chassis box (within `CHASSIS_TOLERANCE`, inside its footprint).
"""

from __future__ import annotations

import math
import time

import numpy as np

from .._deprecated import renamed_field
from ..options import AssessOptions
from ..robot.model import RobotModel
from ..status import Status
from ..terrain.dem import Terrain
from .weights import PlanWeights

#: metres: a contact point this near the plane of the chassis's bottom face, inside its footprint,
#: is the chassis touching the terrain
CHASSIS_TOLERANCE = 0.005
#: micrometres of the position keys
_QUANTUM = 1e-6
_YAW_SUB = 1000

REASON_CHASSIS = "the chassis touches the terrain (a contact on its bottom face, or G <= 0)"


def _rotations(roll, pitch, yaw) -> np.ndarray:
    """(N, 3, 3) base2world matrices R = Rz(yaw) Ry(pitch) Rx(roll) (docs/conventions.md)."""
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    return np.stack([
        np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], -1),
        np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], -1),
        np.stack([-sp, cp * sr, cp * cr], -1)], -2)


def chassis_contacts(robot: RobotModel, contacts: list, pose: np.ndarray) -> np.ndarray:
    """(N,) bool: some contact point of state n lies on the chassis's bottom face.

    Parameters
    ----------
    robot : RobotModel. contacts : N arrays (K_n, 3), world, metres.
    pose : ndarray (N, 6): x, y, z, roll, pitch, yaw of the base, metres and radians.
    """
    n = len(contacts)
    out = np.zeros(n, bool)
    counts = np.array([len(c) for c in contacts], int)
    if n == 0 or counts.sum() == 0:
        return out
    owner = np.repeat(np.arange(n), counts)
    points = np.concatenate([c for c in contacts if len(c)])
    R = _rotations(pose[:, 3], pose[:, 4], pose[:, 5])[owner]
    local = np.einsum("nji,nj->ni", R, points - pose[owner, :3])  # R^T (p - t)
    c = robot.chassis
    half = np.asarray(c.size, float) / 2
    centre = np.asarray(c.center, float)
    on_bottom = ((np.abs(local[:, 0] - centre[0]) <= half[0]) & (np.abs(local[:, 1] - centre[1]) <= half[1])
                 & (np.abs(local[:, 2] - (centre[2] - half[2])) <= CHASSIS_TOLERANCE))
    np.logical_or.at(out, owner, on_bottom)
    return out


class StateEvaluator:
    """Cached stable states of one robot on one terrain.

    Parameters
    ----------
    terrain, robot : what the states are on. method : ``"quasistatic"`` or ``"physics"``.
    options : AssessOptions. weights : `PlanWeights` (the rates of the edge cost).
    origin : (2,) world (x, y) the position keys count from; yaw0, n_yaw : the lattice's headings.
    workers : processes of a physics batch (None: all cores).
    a_limit : a state with A at or above it is not traversable (1: tipping over; less keeps a margin).
    tall : (rows, cols) bool over the DEM's cells, or None: a state whose base lies on a True cell is not
        traversable (`tracktrav.plan.geometry.tall_cells`), whatever the stabiliser says.
    tall_reason : the reason given for such a state.

    Attributes
    ----------
    evaluated : states handed to the stabiliser. hits : lookups answered by the cache.
    batches : stabiliser calls. solver_ms : wall time inside the stabiliser, ms (``seconds``, the
    same in seconds, is a deprecated alias for one release).
    traversable, rate, G, O, A : per stored row (see `rows`); pose (x, y, z, roll, pitch, yaw),
    flipper_angles, bogie_angles, flipper_in_contact : the names of `tracktrav.result.BatchAssessment`.
    status, reason : lists per row.
    """

    def __init__(self, terrain: Terrain, robot: RobotModel, method: str, options: AssessOptions,
                 weights: PlanWeights, origin, yaw0: float, n_yaw: int, workers: int | None = None,
                 a_limit: float = 1.0, tall: np.ndarray | None = None, tall_reason: str = ""):
        self.terrain, self.robot, self.method, self.options = terrain, robot, method, options
        self.a_limit = float(a_limit)
        self.tall, self.tall_reason = tall, tall_reason
        self.weights, self.workers = weights, workers
        self.origin = np.asarray(origin, float)
        self.yaw0 = float(yaw0)
        self.yaw_quantum = 2 * math.pi / (n_yaw * _YAW_SUB)
        self.n_yaw_keys = n_yaw * _YAW_SUB
        self.cache: dict = {}
        self.evaluated = self.hits = self.batches = 0
        self.solver_ms = 0.0
        nf, nb = robot.n_flippers, len(robot.bogie_tracks)
        self._cap = 0
        self._n = 0
        self._fields = {"traversable": (bool, ()), "rate": (float, ()), "G": (float, ()), "O": (float, ()), "A": (float, ()),
                        "pose": (float, (6,)), "flipper_angles": (float, (nf,)),
                        "bogie_angles": (float, (nb,)), "flipper_in_contact": (bool, (nf,)), "states": (float, (3,))}
        for name, (dtype, shape) in self._fields.items():
            setattr(self, name, np.zeros((0,) + shape, dtype))
        self.status: list[str] = []
        self.reason: list[str] = []

    def __len__(self) -> int:
        return self._n

    def keys(self, states: np.ndarray) -> list[tuple[int, int, int]]:
        """Cache keys of (N, 3) states."""
        kx = np.rint((states[:, 0] - self.origin[0]) / _QUANTUM).astype(np.int64)
        ky = np.rint((states[:, 1] - self.origin[1]) / _QUANTUM).astype(np.int64)
        ka = np.rint(np.mod(states[:, 2] - self.yaw0, 2 * math.pi) / self.yaw_quantum).astype(np.int64)
        return list(zip(kx.tolist(), ky.tolist(), (ka % self.n_yaw_keys).tolist()))

    def _grow(self, need: int) -> None:
        if need <= self._cap:
            return
        cap = max(need, 2 * self._cap, 1024)
        for name, (dtype, shape) in self._fields.items():
            new = np.zeros((cap,) + shape, dtype)
            new[:self._n] = getattr(self, name)[:self._n]
            setattr(self, name, new)
        self._cap = cap

    def rows(self, states) -> np.ndarray:
        """Rows of the stored results of (N, 3) states, evaluating the ones not yet stored in one batch."""
        states = np.asarray(states, float).reshape(-1, 3)
        keys = self.keys(states)
        cache = self.cache
        out = np.fromiter((cache.get(k, -1) for k in keys), np.int64, len(keys))
        missing = np.flatnonzero(out < 0)
        self.hits += len(keys) - len(missing)
        if len(missing):
            new: dict = {}
            for i in missing.tolist():
                new.setdefault(keys[i], i)
            first = np.fromiter(new.values(), np.int64, len(new))
            self.hits += len(missing) - len(first)  # repeats within the batch are looked up, not solved
            base = self._n
            self._store(states[first])
            for r, k in enumerate(new):
                cache[k] = base + r
            out[missing] = np.fromiter((cache[keys[i]] for i in missing.tolist()), np.int64, len(missing))
        return out

    def _on_tall(self, states: np.ndarray) -> np.ndarray:
        """(N,) bool: the base of each state lies on a cell of ``tall``."""
        if self.tall is None:
            return np.zeros(len(states), bool)
        t = self.terrain
        ci = np.clip(np.rint((states[:, 1] - t.origin[1]) / t.resolution), 0, t.shape[0] - 1).astype(int)
        cj = np.clip(np.rint((states[:, 0] - t.origin[0]) / t.resolution), 0, t.shape[1] - 1).astype(int)
        return self.tall[ci, cj]

    def _store(self, states: np.ndarray) -> None:
        t0 = time.perf_counter()
        from ..pipeline import assess_many  # the one dispatcher over both stabilisers

        b = assess_many(self.terrain, self.robot, states, method=self.method, options=self.options, workers=self.workers)
        pose = np.column_stack([b.x, b.y, b.z, b.roll, b.pitch, b.yaw])
        flippers, bogies, in_contact = b.flipper_angles, b.bogie_angles, b.flipper_in_contact
        G, O, A, status, reason, contacts = b.G, b.O, b.A, b.status, b.reason, b.contacts  # noqa: E741
        self.solver_ms += 1e3 * (time.perf_counter() - t0)
        self.batches += 1
        self.evaluated += len(states)
        status, reason = list(status), list(reason)
        finite = np.isfinite(pose).all(axis=1)
        chassis = np.zeros(len(states), bool)
        if finite.any():
            chassis[finite] = chassis_contacts(self.robot, [contacts[i] for i in np.flatnonzero(finite)], pose[finite])
        rest = np.array([s == Status.REST for s in status], bool)
        with np.errstate(invalid="ignore"):
            touches = chassis | (G <= 0)
            tips = A >= 1.0
            near = ~tips & (A >= self.a_limit)
        for i in np.flatnonzero(rest & tips):
            status[i], reason[i] = Status.TIPPED_OVER, "tipped over: A >= 1"
        for i in np.flatnonzero(rest & near):
            reason[i] = f"A >= {self.a_limit:g}: too near tipping over (the plan's A limit)"
        for i in np.flatnonzero(rest & ~tips & touches):
            reason[i] = REASON_CHASSIS
        tall = self._on_tall(states)
        for i in np.flatnonzero(rest & ~tips & ~near & ~touches & tall):
            reason[i] = self.tall_reason
        # only a rest is traversable: any other status (today's or one added later) is refused by its name
        ok = rest & ~tips & ~near & ~touches & ~tall & np.isfinite(G) & np.isfinite(O) & np.isfinite(A)
        lo, n = self._n, len(states)
        self._grow(lo + n)
        sl = slice(lo, lo + n)
        self.traversable[sl], self.G[sl], self.O[sl], self.A[sl] = ok, G, O, A
        self.rate[sl] = np.where(ok, self.weights.rates(np.nan_to_num(G), np.nan_to_num(O), np.nan_to_num(A)), np.inf)
        self.pose[sl], self.flipper_angles[sl], self.bogie_angles[sl] = pose, flippers, bogies
        self.flipper_in_contact[sl], self.states[sl] = in_contact, states
        self.status.extend(status)
        self.reason.extend(reason)
        self._n = lo + n


renamed_field(StateEvaluator, "seconds", "solver_ms", "one time unit: milliseconds", scale=1e-3)
