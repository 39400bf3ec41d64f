"""Candidate arcs: the fan of constant-curvature paths a planner proposes in front of the robot.

Arc i has curvature ``k_i`` (1/m, positive turns left, counter-clockwise like yaw); the curvatures
are ``np.linspace(kmin, kmax, n_arcs)`` (the middle of the range for one arc). From the start
(x0, y0, yaw0), the state at arc length s is::

    yaw(s) = yaw0 + k s
    x(s)   = x0 + s sinc(k s / 2) cos(yaw0 + k s / 2)
    y(s)   = y0 + s sinc(k s / 2) sin(yaw0 + k s / 2)          (sinc(u) = sin(u) / u)

so the heading is tangent to the arc (and k = 0 is the straight line). Each arc is sampled at
``m = ceil(length / step)`` equally spaced s in (0, length] (spacing <= step; the start itself, which
every arc shares, is left out). All states of all arcs go to `assess_many` in one batch.

Ranking (`ArcFan.order`): arcs with an invalid state come last, then arcs with an unstable state
(A > 1), and within each group arcs are sorted by ``score``, the worst combined cost C along the
arc (`maps.scoring`), then by the mean C, then by |curvature| (straighter first).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._deprecated import renamed_field
from .._typing import ArrayLike, Triple
from .._checks import check_finite_float, check_memory, check_method, check_positive
from ..errors import InputError
from ..options import AssessOptions, check_options
from ..pipeline import assess_many  # (it imports a stabiliser only when one is called)
from ..robot.model import RobotModel, check_robot
from ..status import Status
from ..terrain.dem import Terrain, check_terrain
from .grid import check_count, margin_cells
from .scoring import CostScales, check_cost_scales, combined_cost

# Caps on the user's counts (each state is one assessment: a planner's fan has tens of arcs)
MAX_ARCS = 10_000
MAX_ARC_STATES = 100_000
# a `BatchAssessment` row is about 230 bytes with four flippers (measured); the fan's own arrays,
# the poses and the solver's scratch multiply it
BYTES_PER_STATE = 2048


def arc_curvatures(n_arcs: int, curvature: tuple[float, float]) -> np.ndarray:
    """``np.linspace(kmin, kmax, n_arcs)`` (the middle of [kmin, kmax] for one arc), 1/m."""
    n = check_count(n_arcs, "number of arcs")
    if n > MAX_ARCS:
        raise InputError(f"number of arcs must be at most {MAX_ARCS}, got {n}")
    try:
        kmin, kmax = curvature
    except (TypeError, ValueError):
        raise InputError(f"curvature must be a range (kmin, kmax) in 1/m, got {curvature!r}") from None
    kmin = check_finite_float(kmin, "curvature kmin")
    kmax = check_finite_float(kmax, "curvature kmax")
    if kmin > kmax:
        raise InputError(f"curvature range must have kmin <= kmax, got ({kmin:g}, {kmax:g}) 1/m")
    if n == 1:
        return np.array([(kmin + kmax) / 2])
    return np.linspace(kmin, kmax, n)


def arc_lengths(length: float, step: float) -> np.ndarray:
    """The sample arc lengths ``length * (1..m) / m`` with m = ceil(length / step), metres."""
    length = check_positive(length, "arc length")
    step = check_positive(step, "arc step")
    samples = length / step
    if not samples <= MAX_ARC_STATES:
        raise InputError(f"arc step {step:g} m on a {length:g} m arc gives {samples:.3g} states per arc; at most "
                         f"{MAX_ARC_STATES} are allowed: use a larger --step")
    m = max(1, math.ceil(samples - 1e-9))
    return length * np.arange(1, m + 1) / m


def arc_states(x0: float, y0: float, yaw0: float, curvatures: ArrayLike, s: ArrayLike) -> np.ndarray:
    """States along constant-curvature arcs.

    Parameters
    ----------
    x0, y0 : start, metres. yaw0 : start heading, radians.
    curvatures : array_like (n,), 1/m. s : array_like (m,), arc lengths, metres.

    Returns
    -------
    ndarray of shape (n, m, 3): (x, y, yaw) with yaw tangent to the arc, metres and radians.
    """
    k = np.asarray(curvatures, dtype=float)[:, None]
    s = np.asarray(s, dtype=float)[None, :]
    half = k * s / 2
    chord = s * np.sinc(half / np.pi)
    heading = yaw0 + half
    x = x0 + chord * np.cos(heading)
    y = y0 + chord * np.sin(heading)
    yaw = np.broadcast_to(yaw0 + k * s, x.shape)
    return np.stack([x, y, yaw], axis=-1)


@dataclass(frozen=True, eq=False)
class ArcFan:
    """A fan of evaluated candidate arcs.

    Attributes
    ----------
    start : ndarray (3,), (x, y, yaw), metres and radians.
    curvatures : ndarray (n,), 1/m. s : ndarray (m,), sample arc lengths, metres.
    states : ndarray (n, m, 3), the prescribed (x, y, yaw) along each arc.
    G, O, A, C : ndarray (n, m): the costs and the combined cost (NaN where invalid).
    rest : ndarray (n, m), bool: the robot came to rest at the state (its values count; the JSON
        keeps the key ``valid``, and the attribute ``valid`` is a deprecated alias).
    reasons : list of n lists of m str ("" at rest).
    method, robot : the stabiliser and the robot's name. cost_scales : of C.
    """

    start: np.ndarray
    curvatures: np.ndarray
    s: np.ndarray
    states: np.ndarray
    G: np.ndarray
    O: np.ndarray  # noqa: E741
    A: np.ndarray
    C: np.ndarray
    rest: np.ndarray
    reasons: list
    method: str
    robot: str
    cost_scales: CostScales

    @property
    def n_arcs(self) -> int:
        return len(self.curvatures)

    def _stat(self, values, fn) -> np.ndarray:
        out = np.full(self.n_arcs, np.nan)
        for i in range(self.n_arcs):
            v = values[i][self.rest[i]]
            if v.size:
                out[i] = fn(v)
        return out

    def max(self, cost: str) -> np.ndarray:
        """(n,) maximum of ``cost`` ("G", "O", "A", "C") over each arc's states at rest (NaN if none)."""
        return self._stat(getattr(self, cost), np.max)

    def mean(self, cost: str) -> np.ndarray:
        """(n,) mean of ``cost`` over each arc's states at rest (NaN if none)."""
        return self._stat(getattr(self, cost), np.mean)

    @property
    def any_invalid(self) -> np.ndarray:
        """(n,) bool: some state of the arc is invalid."""
        return ~self.rest.all(axis=1)

    @property
    def any_unstable(self) -> np.ndarray:
        """(n,) bool: the robot tips at some state of the arc (A > 1; such a state is also invalid)."""
        return (np.nan_to_num(self.A, nan=0.0) > 1.0).any(axis=1)

    @property
    def score(self) -> np.ndarray:
        """(n,) the worst combined cost C along the arc; inf if any state is invalid."""
        return np.where(self.any_invalid, np.inf, self.max("C"))

    @property
    def order(self) -> np.ndarray:
        """(n,) arc indices from best to worst (see the module docstring)."""
        mean_c = np.nan_to_num(self.mean("C"), nan=np.inf)
        keys = (np.abs(self.curvatures), mean_c, self.score, self.any_unstable, self.any_invalid)
        return np.lexsort(keys)

    @property
    def rank(self) -> np.ndarray:
        """(n,) rank of each arc, 1 = best."""
        out = np.empty(self.n_arcs, np.int64)
        out[self.order] = np.arange(1, self.n_arcs + 1)
        return out

    def to_dict(self) -> dict:
        """JSON-ready summary: the start, the settings and every arc in rank order (NaN/inf -> null)."""
        def num(v):
            v = float(v)
            return v if math.isfinite(v) else None

        stats = {f"{c}_{kind}": getattr(self, kind)(c) for c in ("G", "O", "A", "C") for kind in ("max", "mean")}
        score, rank = self.score, self.rank
        arcs = []
        for i in self.order:
            end = self.states[i, -1]
            arcs.append({
                "rank": int(rank[i]), "index": int(i), "curvature": float(self.curvatures[i]),
                "radius": num(1 / self.curvatures[i]) if self.curvatures[i] != 0 else None,
                "n_states": int(len(self.s)), "n_valid": int(self.rest[i].sum()),
                "any_invalid": bool(self.any_invalid[i]), "any_unstable": bool(self.any_unstable[i]),
                "score": num(score[i]), **{k: num(v[i]) for k, v in stats.items()},
                "end": {"x": float(end[0]), "y": float(end[1]), "yaw_deg": float(np.degrees(end[2]))},
                "invalid_reasons": sorted({r for r in self.reasons[i] if r}),
                "states": [{"s": float(self.s[j]), "x": float(self.states[i, j, 0]), "y": float(self.states[i, j, 1]),
                            "yaw_deg": float(np.degrees(self.states[i, j, 2])), "valid": bool(self.rest[i, j]),
                            "G": num(self.G[i, j]), "O": num(self.O[i, j]), "A": num(self.A[i, j]),
                            "C": num(self.C[i, j])} for j in range(len(self.s))],
            })
        return {
            "method": self.method, "robot": self.robot,
            "start": {"x": float(self.start[0]), "y": float(self.start[1]), "yaw_deg": float(np.degrees(self.start[2]))},
            "length": float(self.s[-1]), "step": float(self.s[0]), "n_arcs": self.n_arcs,
            "cost_scales": dict(zip(("G", "O", "A"), self.cost_scales.as_tuple())),
            "score": "worst combined cost C = max(G/G_scale, O/O_scale, A/A_scale) along the arc; "
                     "invalid arcs last, then unstable ones (A > 1)",
            "best": int(self.order[0]),
            "arcs": arcs,
        }


def _check_inside(terrain: Terrain, robot: RobotModel, options: AssessOptions, start, states, curvatures, s):
    half = margin_cells(terrain, robot, options) * terrain.resolution
    x_min, x_max, y_min, y_max = terrain.bounds
    lo_x, hi_x, lo_y, hi_y = x_min + half, x_max - half, y_min + half, y_max - half
    where = (f"the robot fits only where x is in [{lo_x:.2f}, {hi_x:.2f}] m and y in [{lo_y:.2f}, {hi_y:.2f}] m "
             f"({half:.2f} m from the terrain edge)")
    if lo_x > hi_x or lo_y > hi_y:
        raise InputError(f"terrain of {terrain.size[0]:.2f} x {terrain.size[1]:.2f} m is too small for robot "
                         f"{robot.name!r}: it needs {half:.2f} m of terrain on every side")

    def inside(x, y):
        return (x >= lo_x) & (x <= hi_x) & (y >= lo_y) & (y <= hi_y)

    if not inside(start[0], start[1]):
        raise InputError(f"arc start (x={start[0]:.2f}, y={start[1]:.2f}) is off the map: {where}")
    ok = inside(states[..., 0], states[..., 1])
    if ok.all():
        return
    i = int(np.flatnonzero(~ok.all(axis=1))[0])
    j = int(np.flatnonzero(~ok[i])[0])
    length = float(s[-1])
    diagonal = math.hypot(hi_x - lo_x, hi_y - lo_y)
    longer = (f"an arc of {length:g} m is longer than the map ({hi_x - lo_x:.2f} x {hi_y - lo_y:.2f} m where "
              f"the robot fits, diagonal {diagonal:.2f} m); " if length > diagonal else "")
    raise InputError(
        f"{longer}arc {i} of {len(curvatures)} (curvature {curvatures[i]:g} 1/m) leaves the map at s = "
        f"{s[j]:.2f} m, (x={states[i, j, 0]:.2f}, y={states[i, j, 1]:.2f}): {where}; shorten the length, "
        f"move the start or narrow the curvature range")


renamed_field(ArcFan, "valid", "rest", "valid means 'has values' in every other result")


def candidate_arcs(terrain: Terrain, robot: RobotModel, x: float, y: float, yaw: float, *, arcs: int = 9,
                   length: float = 2.0, curvature: tuple[float, float] = (-1.0, 1.0), step: float = 0.1,
                   method: str = "quasistatic", options: AssessOptions | dict | None = None,
                   workers: int | None = None, cost_scales: CostScales | Triple | None = None) -> ArcFan:
    """Evaluate a fan of constant-curvature arcs from (x, y, yaw) and rank them.

    Parameters
    ----------
    terrain : `Terrain`. robot : `RobotModel`.
    x, y : start, metres. yaw : start heading, radians.
    arcs : number of arcs (>= 1). length : arc length, metres. curvature : (kmin, kmax), 1/m.
    step : sampling step along each arc, metres.
    method : ``"quasistatic"`` or ``"physics"``. options : `AssessOptions`. workers : for `assess_many`.
    cost_scales : `CostScales` or (G, O, A) of the combined cost C.

    Returns
    -------
    ArcFan

    Raises
    ------
    InputError
        Bad counts, lengths or ranges; a start off the map; an arc that leaves the map (named).
    """
    check_terrain(terrain)
    check_robot(robot)
    start = np.array([check_finite_float(x, "x"), check_finite_float(y, "y"), check_finite_float(yaw, "yaw")])
    curvatures = arc_curvatures(arcs, curvature)
    s = arc_lengths(length, step)
    check_memory(len(curvatures) * len(s) * BYTES_PER_STATE, f"{len(curvatures)} arcs x {len(s)} states",
                 "use fewer --arcs or a larger --step")
    method = check_method(method)
    options = check_options(options)
    scales = check_cost_scales(cost_scales)
    workers = None if workers is None else check_count(workers, "workers")
    states = arc_states(start[0], start[1], start[2], curvatures, s)
    _check_inside(terrain, robot, options, start, states, curvatures, s)

    n, m = states.shape[:2]
    batch = assess_many(terrain, robot, states.reshape(-1, 3), method=method, options=options, workers=workers)
    has = np.asarray(batch.valid, bool).reshape(n, m)  # a stable state with values (any status)
    ok = has & np.array([s == Status.REST for s in batch.status], dtype=bool).reshape(n, m)  # traversable

    def grid(values):
        return np.where(has, np.asarray(values, dtype=float).reshape(n, m), np.nan)

    G, O, A = grid(batch.G), grid(batch.O), grid(batch.A)  # noqa: E741
    reasons = [list(batch.reason[i * m:(i + 1) * m]) for i in range(n)]
    return ArcFan(start=start, curvatures=curvatures, s=s, states=states, G=G, O=O, A=A,
                  C=combined_cost(G, O, A, scales), rest=ok, reasons=reasons, method=method, robot=robot.name,
                  cost_scales=scales)
