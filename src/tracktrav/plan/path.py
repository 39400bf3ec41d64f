"""`Path`: a planned path with the stable state and the flipper schedule at every waypoint, and its JSON.

JSON (`Path.to_dict`, `Path.save`): angles in degrees with ``_deg`` keys, metres otherwise; unknown
values are null. Keys: ``found``, ``reason``, ``method``, ``robot``, ``start`` and ``goal``
({x, y, yaw_deg}; the goal's yaw is null when any heading was accepted), ``length`` (m driven),
``cost``, ``weights``, ``lattice`` (its settings), ``stats`` (states evaluated, cache hits,
``timings_ms``: milliseconds per stage; ``seconds``, the same in seconds, is deprecated and goes in
the next release), ``flipper_names``, ``waypoints`` (one object per waypoint: ``s`` (m along
the path), ``path`` {x, y, yaw_deg} the prescribed state, ``pose`` {x, y, z, roll_deg,
pitch_deg, yaw_deg} the stable pose, ``flippers_deg`` (the flipper schedule, in
``flipper_names`` order), ``bogies_deg``, ``G``, ``O``, ``A``, ``status``, ``reverse``, ``move``),
``explored`` ([[x, y], ...] of the expanded nodes) and, after `tracktrav.plan.verify`, ``verify``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from .._files import write_text_atomic
from ..errors import InputError
from ..result import json_ready
from ..status import Status


@dataclass(eq=False)
class Path:
    """A plan's result.

    Attributes
    ----------
    found : a path was found; reason : why not ("" when found).
    method, robot : the stabiliser and the robot's name.
    start : ndarray (3,) x, y (m), yaw (rad). goal : ndarray (3,), yaw NaN when any heading is accepted.
    states : ndarray (W, 3): the prescribed (x, y, yaw) of each waypoint (W = 0 when not found).
    pose : ndarray (W, 6): stable x, y, z, roll, pitch, yaw (m, rad).
    flipper_names : tuple of n names. flipper_angles : ndarray (W, n), rad (Algorithm 2's angles).
    bogie_angles : ndarray (W, n_bogies), rad. G, O, A : ndarray (W,). status : list of W `Status`.
    x, y, z, roll, pitch, yaw, rest : properties, the columns of ``pose`` and the waypoints at rest,
        by the names of `tracktrav.result.Assessment` and `BatchAssessment`.
    s : ndarray (W,) metres driven from the start. reverse : ndarray (W,) bool, driving backward.
    moves : list of W str, the kind of move that reached the waypoint ("start" first).
    cost : the path's cost (`tracktrav.plan.weights`). weights, lattice, stats : dicts.
    explored : ndarray (E, 2): world (x, y) of the expanded nodes.
    verify : dict or None: `tracktrav.plan.verify.verify_path`'s report.
    """

    found: bool
    reason: str
    method: str
    robot: str
    start: np.ndarray
    goal: np.ndarray
    states: np.ndarray
    pose: np.ndarray
    flipper_names: tuple
    flipper_angles: np.ndarray
    bogie_angles: np.ndarray
    G: np.ndarray
    O: np.ndarray  # noqa: E741
    A: np.ndarray
    status: list
    s: np.ndarray
    reverse: np.ndarray
    moves: list
    cost: float
    weights: dict
    lattice: dict
    stats: dict = field(default_factory=dict)
    explored: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    verify: dict | None = None

    def __len__(self) -> int:
        return len(self.states)

    # the pose's columns by the names every other result uses (`tracktrav.result.Assessment`)
    x = property(lambda self: self.pose[:, 0], doc="ndarray (W,): stable x of each waypoint, m.")
    y = property(lambda self: self.pose[:, 1], doc="ndarray (W,): stable y, m.")
    z = property(lambda self: self.pose[:, 2], doc="ndarray (W,): stable z, m.")
    roll = property(lambda self: self.pose[:, 3], doc="ndarray (W,): stable roll, rad.")
    pitch = property(lambda self: self.pose[:, 4], doc="ndarray (W,): stable pitch, rad.")
    yaw = property(lambda self: self.pose[:, 5], doc="ndarray (W,): stable yaw, rad.")

    @property
    def rest(self) -> np.ndarray:
        """(W,) bool: the waypoint is a rest (`Status.REST`)."""
        return np.array([s == Status.REST for s in self.status], bool)

    @property
    def length(self) -> float:
        """Metres driven along the path (0 when not found)."""
        return float(self.s[-1]) if len(self.s) else 0.0

    def to_dict(self) -> dict:
        """The JSON object (see the module docstring)."""
        deg = math.degrees

        def xyyaw(v):
            return {"x": float(v[0]), "y": float(v[1]), "yaw_deg": deg(v[2]) if math.isfinite(v[2]) else None}

        waypoints = []
        for w in range(len(self.states)):
            p = self.pose[w]
            waypoints.append({
                "s": float(self.s[w]), "path": xyyaw(self.states[w]),
                "pose": {"x": float(p[0]), "y": float(p[1]), "z": float(p[2]), "roll_deg": deg(p[3]),
                         "pitch_deg": deg(p[4]), "yaw_deg": deg(p[5])},
                "flippers_deg": [deg(a) for a in self.flipper_angles[w]],
                "bogies_deg": [deg(a) for a in self.bogie_angles[w]],
                "G": float(self.G[w]), "O": float(self.O[w]), "A": float(self.A[w]), "status": self.status[w],
                "reverse": bool(self.reverse[w]), "move": self.moves[w]})
        return json_ready({
            "found": bool(self.found), "reason": self.reason, "method": self.method, "robot": self.robot,
            "start": xyyaw(self.start), "goal": xyyaw(self.goal), "length": self.length, "cost": float(self.cost),
            "weights": dict(self.weights), "lattice": dict(self.lattice), "stats": dict(self.stats),
            "flipper_names": list(self.flipper_names), "waypoints": waypoints,
            "explored": [[float(x), float(y)] for x, y in self.explored],
            **({"verify": self.verify} if self.verify is not None else {}),
        })

    @classmethod
    def from_dict(cls, d: dict) -> "Path":
        """The `Path` of a `to_dict` object."""
        try:
            rad = lambda v: math.radians(v) if v is not None else float("nan")  # noqa: E731
            num = lambda v: float(v) if v is not None else float("nan")  # noqa: E731
            wps = d["waypoints"]
            nf = len(d["flipper_names"])
            return cls(
                found=bool(d["found"]), reason=str(d["reason"]), method=d["method"], robot=d["robot"],
                start=np.array([d["start"]["x"], d["start"]["y"], rad(d["start"]["yaw_deg"])]),
                goal=np.array([d["goal"]["x"], d["goal"]["y"], rad(d["goal"]["yaw_deg"])]),
                states=np.array([[w["path"]["x"], w["path"]["y"], rad(w["path"]["yaw_deg"])] for w in wps]).reshape(-1, 3),
                pose=np.array([[num(w["pose"][k]) for k in ("x", "y", "z")]
                               + [rad(w["pose"][k]) for k in ("roll_deg", "pitch_deg", "yaw_deg")]
                               for w in wps]).reshape(-1, 6),
                flipper_names=tuple(d["flipper_names"]),
                flipper_angles=np.array([[rad(a) for a in w["flippers_deg"]] for w in wps]).reshape(-1, nf),
                bogie_angles=np.array([[rad(a) for a in w["bogies_deg"]] for w in wps]).reshape(len(wps), -1),
                G=np.array([num(w["G"]) for w in wps]), O=np.array([num(w["O"]) for w in wps]),
                A=np.array([num(w["A"]) for w in wps]), status=[w["status"] for w in wps],
                s=np.array([w["s"] for w in wps], float), reverse=np.array([w["reverse"] for w in wps], bool),
                moves=[w["move"] for w in wps], cost=num(d["cost"]), weights=dict(d["weights"]),
                lattice=dict(d["lattice"]), stats=dict(d["stats"]),
                explored=np.array(d["explored"], float).reshape(-1, 2), verify=d.get("verify"))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"not a tracktrav path: {type(exc).__name__} {exc}") from None

    def save(self, path) -> None:
        """Write the JSON object to ``path`` (atomically)."""
        write_text_atomic(path, json.dumps(self.to_dict(), indent=1) + "\n", "path")

    @classmethod
    def load(cls, path) -> "Path":
        """Read a path written by `save`."""
        try:
            with open(path, encoding="utf-8") as f:
                d = json.load(f)
        except (OSError, ValueError) as exc:
            raise InputError(f"cannot read path file {path}: {exc}") from None
        return cls.from_dict(d)
