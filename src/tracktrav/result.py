"""Result types of the pipeline: `Assessment` (one state) and `BatchAssessment` (many)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .status import WITH_VALUES, Status


def _deg(a) -> float:
    return float(np.degrees(a))


def json_ready(value):
    """``value`` with every non-finite float (NaN, inf) replaced by None, recursively: strict JSON."""
    if isinstance(value, float):
        return value if np.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, list):
        return [json_ready(v) for v in value]
    return value


#: a roll or pitch past this (rad) is a robot that turned over, for both stabilisers.
TIP_ANGLE = math.radians(75.0)

_DESCRIPTIONS = {
    Status.REST: "the robot came to rest",
    Status.NOT_CONVERGED: "the stabiliser reached its step cap before the robot was at rest",
    Status.TIPPED_OVER: "the robot turned past 75 deg of roll or pitch, or its centre of mass left the support polygon",
    Status.LEFT_TERRAIN: "a part of the robot left the known terrain during the solve",
    Status.SLIDES: ("quasi-static: the contacts cannot hold the robot at the prescribed (x, y, yaw) with the robot's "
                    "friction; it would slide or turn (the reason gives the force and moment the pin would have had "
                    "to supply, and the friction)"),
}
#: what became of a prescribed state (`Assessment.status`), one entry per `Status` but `Status.INVALID`
#: (a row that was never assessed); anything but "rest" is not traversable.
STATUSES = {s: _DESCRIPTIONS[s] for s in Status if s is not Status.INVALID}


@dataclass
class Pose:
    """A pose of the base frame in the world: x, y, z metres; roll, pitch, yaw radians (`transforms`)."""

    x: float
    y: float
    z: float
    roll: float
    pitch: float
    yaw: float


@dataclass
class StableState(Pose):
    """The stable state in world coordinates, before costs: what both stabilisers return.

    Attributes
    ----------
    x, y, z, roll, pitch, yaw : final pose of the base frame, metres and radians.
    dx, dy, dyaw : drift from the prescribed state, metres and radians (0 without dynamics).
    bogie_angles : ndarray (n_bogies,), radians. flipper_angles : ndarray (n,), radians;
    flipper_in_contact, flipper_at_limit : ndarray (n,), bool.
    contacts : ndarray (K, 3), world, metres. com : ndarray (3,), world, metres.
    underside : ndarray (P, 3), world samples of the base's terrain-facing surfaces (for G).
    vicinity : the Terrain that G measures against.
    status, reason : one of `STATUSES`, and a one-line reason when it is not "rest".
    converged : the stabiliser met its own tolerance; steps : its steps (simulation steps or
        support-solve iterations).
    speed_history : ndarray (steps, 2); timings : milliseconds per stage; stages : snapshots
        (physics only).
    """

    dx: float
    dy: float
    dyaw: float
    bogie_angles: np.ndarray
    flipper_angles: np.ndarray
    flipper_in_contact: np.ndarray
    flipper_at_limit: np.ndarray
    contacts: np.ndarray
    com: np.ndarray
    underside: np.ndarray
    vicinity: object
    converged: bool
    steps: int
    status: Status = Status.REST
    reason: str = ""
    speed_history: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    timings: dict = field(default_factory=dict)
    stages: tuple = ()


@dataclass
class PoseRows:
    """The columns every batch of N rows starts with: the method, the prescribed (N, 3) states
    (x, y, yaw), and per row the final pose (metres, radians) and its drift from the prescribed state."""

    method: str
    states: np.ndarray
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    yaw: np.ndarray
    dx: np.ndarray
    dy: np.ndarray
    dyaw: np.ndarray


@dataclass
class StableStates(PoseRows):
    """Stable states of N prescribed states, one row each: what every stabiliser's
    ``stable_states(terrain, robot, states, options)`` returns (a single state is a batch of one).

    Attributes
    ----------
    method : the stabiliser (``"physics"`` or ``"quasistatic"``).
    states : ndarray (N, 3), the prescribed (x, y, yaw), metres and radians.
    x, y, z, roll, pitch, yaw : ndarray (N,), the final pose of the base frame, metres and radians.
    dx, dy, dyaw : ndarray (N,), drift from the prescribed state (0 without dynamics).
    bogie_angles : ndarray (N, n_bogies), radians. flipper_angles : ndarray (N, n), radians;
    flipper_in_contact, flipper_at_limit : ndarray (N, n), bool. com : ndarray (N, 3), metres.
    G, O, A : ndarray (N,), the costs where the stabiliser computes them with the state (the
        quasi-static kernel fuses them), else NaN; ``fused_costs`` says which.
    converged : ndarray (N,), bool. steps : ndarray (N,), int.
    status : list of N `Status` (`Status.INVALID`: the state could not be assessed); reason : list
        of N one-line reasons ("" for a rest).
    contacts : list of N arrays (K_i, 3), world, metres, or None when not kept.
    timings : dict stage -> ndarray (N,), milliseconds per row.
    underside, vicinity : per row, G's underside samples (P, 3) and the `Terrain` G measures against
        (None: `row` computes them); speed_history, stages : per row (physics), or None.
    Values are NaN (angles, pose) where ``valid`` is False, except that a physics row that left the
    terrain keeps the pose it ended in.
    """

    bogie_angles: np.ndarray
    flipper_angles: np.ndarray
    flipper_in_contact: np.ndarray
    flipper_at_limit: np.ndarray
    com: np.ndarray
    G: np.ndarray
    O: np.ndarray
    A: np.ndarray
    converged: np.ndarray
    steps: np.ndarray
    status: list
    reason: list
    contacts: list | None
    timings: dict = field(default_factory=dict)
    fused_costs: bool = False
    underside: list | None = None
    vicinity: list | None = None
    speed_history: list | None = None
    stages: list | None = None

    def __len__(self) -> int:
        return len(self.states)

    @property
    def valid(self) -> np.ndarray:
        """(N,) bool: the row holds a stable state with values (any status but ``left_terrain``
        and ``invalid``), the one meaning of ``valid`` in every result."""
        return np.fromiter((s in WITH_VALUES for s in self.status), bool, len(self.status))

    @property
    def rest(self) -> np.ndarray:
        """(N,) bool: the robot came to rest (`Status.REST`): the only traversable status."""
        return np.fromiter((s == Status.REST for s in self.status), bool, len(self.status))

    def _underside(self, i: int):
        """(underside (P, 3), vicinity) of row ``i`` for G; a stabiliser that does not keep them overrides this."""
        return self.underside[i], self.vicinity[i]

    def row(self, i: int) -> StableState:
        """Row ``i`` as a `StableState` (for `tracktrav.pipeline.assessment_from_state`)."""
        underside, vicinity = self._underside(i)
        return StableState(
            x=float(self.x[i]), y=float(self.y[i]), z=float(self.z[i]), roll=float(self.roll[i]),
            pitch=float(self.pitch[i]), yaw=float(self.yaw[i]), dx=float(self.dx[i]), dy=float(self.dy[i]),
            dyaw=float(self.dyaw[i]), bogie_angles=self.bogie_angles[i].copy(),
            flipper_angles=self.flipper_angles[i].copy(), flipper_in_contact=self.flipper_in_contact[i].copy(),
            flipper_at_limit=self.flipper_at_limit[i].copy(),
            contacts=self.contacts[i] if self.contacts is not None else np.zeros((0, 3)), com=self.com[i].copy(),
            underside=underside, vicinity=vicinity, converged=bool(self.converged[i]), steps=int(self.steps[i]),
            status=self.status[i], reason=self.reason[i],
            speed_history=self.speed_history[i] if self.speed_history is not None else np.zeros((0, 2)),
            timings={k: float(v[i]) for k, v in self.timings.items()},
            stages=self.stages[i] if self.stages is not None else ())

    @classmethod
    def from_rows(cls, method: str, states: np.ndarray, rows: Sequence, n_bogies: int, n_flippers: int,
                  timings: Sequence[str] = ()) -> "StableStates":
        """A batch from N per-state results: a `StableState`, or a str (why that state could not be
        assessed: an invalid row of NaN)."""
        n = len(states)
        nan = lambda *shape: np.full(shape, np.nan)  # noqa: E731
        out = cls(method=method, states=np.asarray(states, float), **{k: nan(n) for k in _POSE_FIELDS},
                  bogie_angles=nan(n, n_bogies), flipper_angles=nan(n, n_flippers),
                  flipper_in_contact=np.zeros((n, n_flippers), bool), flipper_at_limit=np.zeros((n, n_flippers), bool),
                  com=nan(n, 3), G=nan(n), O=nan(n), A=nan(n), converged=np.zeros(n, bool),
                  steps=np.zeros(n, np.int64), status=[Status.INVALID] * n, reason=["not computed"] * n,
                  contacts=[np.zeros((0, 3)) for _ in range(n)], timings={k: nan(n) for k in timings},
                  underside=[np.zeros((0, 3))] * n, vicinity=[None] * n, speed_history=[np.zeros((0, 2))] * n,
                  stages=[()] * n)
        for i, s in enumerate(rows):
            if isinstance(s, str):
                out.reason[i] = s
                continue
            for k in _POSE_FIELDS:
                getattr(out, k)[i] = getattr(s, k)
            for k in ("bogie_angles", "flipper_angles", "flipper_in_contact", "flipper_at_limit", "com"):
                getattr(out, k)[i] = getattr(s, k)
            out.converged[i], out.steps[i] = s.converged, s.steps
            out.status[i], out.reason[i] = s.status, s.reason
            out.contacts[i], out.underside[i], out.vicinity[i] = s.contacts, s.underside, s.vicinity
            out.speed_history[i], out.stages[i] = s.speed_history, s.stages
            for stage, ms in s.timings.items():
                out.timings.setdefault(stage, nan(n))[i] = ms
        return out


_POSE_FIELDS = ("x", "y", "z", "roll", "pitch", "yaw", "dx", "dy", "dyaw")


def _list3(points) -> list[list[float]]:
    return [[float(v) for v in p] for p in np.asarray(points, dtype=float).reshape(-1, 3)]


@dataclass
class Assessment(Pose):
    """The stable state of the robot at one prescribed (x, y, yaw) and its costs.

    Attributes
    ----------
    method : ``"physics"`` or ``"quasistatic"``.
    x, y, z, roll, pitch, yaw : final pose of the base frame in the world, metres and radians.
    x_path, y_path, yaw_path : the prescribed state s_path.
    dx, dy, dyaw : drift of the final pose from s_path, metres and radians.
    bogie_angles : ndarray (n_bogies,), radians.
    flipper_names : names in robot order; flipper_angles : ndarray (n,), radians;
    flipper_in_contact, flipper_at_limit : ndarray (n,), bool.
    contacts : ndarray (K, 3), world, metres: robot-terrain contact points after articulation.
    support_polygon : ndarray (M, 3): contact points on the support polygon, ordered
        counter-clockwise seen from above. tipover_angles : ndarray (M,), radians, one per axis
        (support_polygon[i] -> support_polygon[i+1]).
    com : ndarray (3,), world, metres.
    G, O, A : the costs (eq. 1-3).
    converged : Algorithm 1 reached rest before its step cap; steps : steps taken.
    drift_modelled : whether the method models drift (quasistatic: False, drift is 0 by construction).
    timings : milliseconds of each stage (stabilize, articulate, G, O, A, total).
    speed_history : ndarray (steps, 2) of the chassis's linear (m/s) and angular (rad/s) speed.
    stages : snapshots of Algorithms 1 and 2 (`tracktrav.physics.Snapshot`, the paper's Fig. 4);
        empty for the quasi-static method. Not part of the JSON.
    status, reason : one of `STATUSES` and, when it is not "rest", a one-line reason.
    spread : largest roll or pitch difference (rad) between this rest and those from changed starts
        (`AssessOptions.perturb`; NaN when not measured).
    handed_over : the quasi-static method found a pose that slides and handed it to the physics
        (`AssessOptions.slides = "physics"`): this is the physics' answer from that pose.
    """

    method: str
    x_path: float
    y_path: float
    yaw_path: float
    dx: float
    dy: float
    dyaw: float
    bogie_angles: np.ndarray
    flipper_names: tuple[str, ...]
    flipper_angles: np.ndarray
    flipper_in_contact: np.ndarray
    flipper_at_limit: np.ndarray
    contacts: np.ndarray
    support_polygon: np.ndarray
    tipover_angles: np.ndarray
    com: np.ndarray
    G: float
    O: float
    A: float
    converged: bool
    steps: int
    drift_modelled: bool
    timings: dict[str, float] = field(default_factory=dict)
    speed_history: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    stages: tuple = ()
    status: Status = Status.REST
    reason: str = ""
    spread: float = float("nan")
    handed_over: bool = False

    @property
    def valid(self) -> bool:
        """The state has values (any status but ``left_terrain``): the batch's ``valid`` for one row."""
        return self.status in WITH_VALUES

    @property
    def rest(self) -> bool:
        """The robot came to rest (`Status.REST`), the only traversable status."""
        return self.status == Status.REST

    def to_dict(self) -> dict:
        """The public JSON contract of `tracktrav assess --json` (add keys, never rename).

        Unknown values (NaN, for example A without support) are None, so the result is strict JSON.
        """
        return json_ready({
            "method": self.method,
            "status": self.status,
            "reason": self.reason,
            "spread_deg": _deg(self.spread),
            "converged": bool(self.converged),
            "steps": int(self.steps),
            "drift_modelled": bool(self.drift_modelled),
            "handed_over": bool(self.handed_over),
            "pose": {"x": float(self.x), "y": float(self.y), "z": float(self.z), "roll_deg": _deg(self.roll),
                     "pitch_deg": _deg(self.pitch), "yaw_deg": _deg(self.yaw)},
            "path": {"x": float(self.x_path), "y": float(self.y_path), "yaw_deg": _deg(self.yaw_path)},
            "drift": {"dx": float(self.dx), "dy": float(self.dy), "dyaw_deg": _deg(self.dyaw)},
            "bogies_deg": [_deg(a) for a in self.bogie_angles],
            "flippers": [{"name": n, "angle_deg": _deg(a), "in_contact": bool(c), "at_limit": bool(lim)}
                         for n, a, c, lim in zip(self.flipper_names, self.flipper_angles,
                                                 self.flipper_in_contact, self.flipper_at_limit)],
            "com": [float(v) for v in self.com],
            "contacts": _list3(self.contacts),
            "support_polygon": _list3(self.support_polygon),
            "tipover_angles_deg": [_deg(a) for a in self.tipover_angles],
            "costs": {"G": float(self.G), "O": float(self.O), "A": float(self.A)},
            "timings_ms": {k: float(v) for k, v in self.timings.items()},
        })


BATCH_FIELDS = ("x", "y", "z", "roll", "pitch", "yaw", "dx", "dy", "dyaw", "G", "O", "A")


@dataclass
class BatchAssessment(PoseRows):
    """Many assessments as arrays of length N (NaN where ``valid`` is False).

    Attributes
    ----------
    method : the stabiliser used.
    states : ndarray (N, 3), the prescribed (x, y, yaw).
    x, y, z, roll, pitch, yaw, dx, dy, dyaw, G, O, A : ndarray (N,).
    flipper_names : tuple of n names; flipper_angles : ndarray (N, n), radians;
    flipper_in_contact, flipper_at_limit : ndarray (N, n), bool.
    bogie_angles : ndarray (N, n_bogies), radians. com : ndarray (N, 3).
    converged : ndarray (N,), bool. steps : ndarray (N,), int.
    valid : ndarray (N,), bool: the row holds a stable state with values (any status but
        ``left_terrain`` and ``invalid``); ``rest`` (a property) says which rows came to rest.
    reason : list of N strings ("" for a rest). status : list of N `Status`.
    contacts : list of N arrays (K_i, 3).
    drift_modelled : bool.
    timings : dict stage -> ndarray (N,), milliseconds (physics), or totals for the batch.
    handed_over : ndarray (N,), bool: rows the quasi-static method handed to the physics
        (`AssessOptions.slides = "physics"`).
    spread : ndarray (N,), rad: `Assessment.spread` per row (NaN unless ``AssessOptions.perturb``).
    support_polygon, tipover_angles : lists of N arrays (M_i, 3) and (M_i,) as in `Assessment`;
        None for a row whose polygon was not computed (quasi-static rows: the kernel keeps only A;
        `tracktrav.pipeline.add_support_polygons` computes them, about 40 us per row).
    """

    G: np.ndarray
    O: np.ndarray
    A: np.ndarray
    flipper_names: tuple[str, ...]
    flipper_angles: np.ndarray
    flipper_in_contact: np.ndarray
    flipper_at_limit: np.ndarray
    bogie_angles: np.ndarray
    com: np.ndarray
    converged: np.ndarray
    steps: np.ndarray
    valid: np.ndarray
    reason: list[str]
    contacts: list[np.ndarray]
    drift_modelled: bool
    timings: dict[str, np.ndarray] = field(default_factory=dict)
    status: list[str] = field(default_factory=list)
    handed_over: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    spread: np.ndarray = field(default_factory=lambda: np.zeros(0))
    support_polygon: list = field(default_factory=list)
    tipover_angles: list = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.states)

    @property
    def rest(self) -> np.ndarray:
        """(N,) bool: the robot came to rest (`Status.REST`), the only traversable status."""
        return np.fromiter((s == Status.REST for s in self.status), bool, len(self.status))

    @classmethod
    def empty(cls, method: str, states: np.ndarray, flipper_names: Sequence[str], n_bogies: int,
              drift_modelled: bool) -> "BatchAssessment":
        """A batch of N invalid rows (NaN) to be filled in."""
        n, k = len(states), len(flipper_names)
        nan = lambda *shape: np.full(shape, np.nan)  # noqa: E731
        return cls(method=method, states=np.asarray(states, dtype=float),
                   **{name: nan(n) for name in BATCH_FIELDS},
                   flipper_names=tuple(flipper_names), flipper_angles=nan(n, k),
                   flipper_in_contact=np.zeros((n, k), bool), flipper_at_limit=np.zeros((n, k), bool),
                   bogie_angles=nan(n, n_bogies), com=nan(n, 3), converged=np.zeros(n, bool),
                   steps=np.zeros(n, np.int64), valid=np.zeros(n, bool), reason=["not computed"] * n,
                   contacts=[np.zeros((0, 3)) for _ in range(n)], drift_modelled=drift_modelled,
                   status=[Status.INVALID] * n, handed_over=np.zeros(n, bool), spread=nan(n),
                   support_polygon=[np.zeros((0, 3)) for _ in range(n)], tipover_angles=[np.zeros(0) for _ in range(n)])

    def set_row(self, i: int, a: Assessment) -> None:
        """Store one `Assessment` as row ``i``."""
        for name in BATCH_FIELDS:
            getattr(self, name)[i] = getattr(a, name)
        self.flipper_angles[i] = a.flipper_angles
        self.flipper_in_contact[i] = a.flipper_in_contact
        self.flipper_at_limit[i] = a.flipper_at_limit
        self.bogie_angles[i] = a.bogie_angles
        self.com[i] = a.com
        self.converged[i] = a.converged
        self.steps[i] = a.steps
        self.valid[i] = a.status != Status.LEFT_TERRAIN  # a robot off the terrain has no costs to trust
        self.reason[i] = a.reason
        self.status[i] = a.status
        self.handed_over[i] = a.handed_over
        self.contacts[i] = a.contacts
        self.spread[i] = a.spread
        self.support_polygon[i], self.tipover_angles[i] = a.support_polygon, a.tipover_angles
        for stage, ms in a.timings.items():
            self.timings.setdefault(stage, np.full(len(self), np.nan))[i] = ms
