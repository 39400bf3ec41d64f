"""Evaluating samples: build each patch, measure its features, assess the robot, make table rows.

`SampleTask` is the unit of work the engines ship to workers: a small frozen (hence picklable for
inter-process transport, never written to disk) description of the robot, method and options.
Calling it on a list of `SampleSpec` returns a column table (dict of equal-length numpy arrays).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, TracktravError
from ..options import AssessOptions
from ..robot.model import RobotModel
from .patches import SampleSpec, make_patch, patch_half_size
from .window import window_features, wrap_angle

METHODS = ("physics", "quasistatic")
EVALUATORS = ("assess", "synthetic")

#: Stages of `Assessment.timings` stored as ``t_<stage>`` columns (milliseconds).
STAGES = ("stabilize", "articulate", "G", "O", "A", "total")

POSE = ("x", "y", "z", "roll", "pitch", "yaw", "dx", "dy", "dyaw")


@dataclass(frozen=True)
class SampleTask:
    """What every sample of a run shares.

    Attributes
    ----------
    robot : RobotModel
    method : ``"physics"`` or ``"quasistatic"``, passed to `tracktrav.assess`.
    options : AssessOptions
    resolution : float, metres per cell of the patches.
    evaluator : ``"assess"`` (the pipeline) or ``"synthetic"`` (the closed-form stand-in of
        `tracktrav.learn.synthetic`, for tests and engine benchmarks).
    """

    robot: RobotModel
    method: str = "physics"
    options: AssessOptions = field(default_factory=AssessOptions)
    resolution: float = 0.05
    evaluator: str = "assess"

    def __post_init__(self):
        if self.method not in METHODS:
            raise InputError(f"unknown method {self.method!r}; expected one of {', '.join(METHODS)}")
        if self.evaluator not in EVALUATORS:
            raise InputError(f"unknown evaluator {self.evaluator!r}; expected one of {', '.join(EVALUATORS)}")

    @property
    def half_size(self) -> float:
        """Half side of each patch, metres: reach + the physics margin + one cell."""
        return patch_half_size(self.robot.reach, self.options.patch_margin, self.resolution)

    @property
    def columns(self) -> list[str]:
        """Names of the columns `__call__` returns, in order."""
        return column_names(self.robot)

    def __call__(self, specs: list[SampleSpec]) -> dict[str, np.ndarray]:
        """Evaluate ``specs`` in order; a sample that fails is a row with valid = False and its reason."""
        rows = [self.evaluate(spec) for spec in specs]
        return rows_to_columns(rows, self.columns)

    def evaluate(self, spec: SampleSpec) -> dict:
        """One sample -> one row (dict column -> value)."""
        terrain = make_patch(spec, self.half_size, self.resolution)
        yaw_path = float(wrap_angle(spec.aspect + spec.heading))
        feats = window_features(terrain, 0.0, 0.0, yaw_path, self.robot.reach)
        row = {"index": spec.index, "slope_target": spec.slope, "roughness_target": spec.roughness,
               "heading_target": spec.heading, "correlation_length": spec.correlation_length,
               "aspect_target": spec.aspect, "noise_seed": spec.noise_seed,
               "slope": float(feats.slope[0]), "aspect": float(feats.aspect[0]),
               "roughness": float(feats.roughness[0]), "heading": float(feats.heading[0]), "yaw_path": yaw_path}
        try:
            if self.evaluator == "synthetic":
                from .synthetic import synthetic_assess as assess
            else:
                from .. import assess  # the pipeline (tracktrav.assess)
            result = assess(terrain, self.robot, 0.0, 0.0, yaw_path, method=self.method, options=self.options)
        except TracktravError as exc:
            row.update(valid=False, reason=str(exc).splitlines()[0][:300], converged=False, steps=0)
            return row
        for name in POSE + ("G", "O", "A"):
            row[name] = float(getattr(result, name))
        for name, angle in zip(result.flipper_names, result.flipper_angles):
            row[f"flipper_{name}"] = float(angle)
        for k, angle in enumerate(np.asarray(result.bogie_angles, dtype=float).reshape(-1)):
            row[f"bogie_{k}"] = float(angle)
        row.update(valid=True, reason="", converged=bool(result.converged), steps=int(result.steps))
        for stage in STAGES:
            row[f"t_{stage}"] = float(result.timings.get(stage, math.nan))
        return row


def column_names(robot: RobotModel) -> list[str]:
    """Every column of a dataset for ``robot``, in order (angles radians, lengths metres, times ms)."""
    return (["index", "slope_target", "roughness_target", "heading_target", "correlation_length",
             "aspect_target", "noise_seed", "slope", "aspect", "roughness", "heading", "yaw_path"]
            + list(POSE) + ["G", "O", "A"] + [f"flipper_{f.name}" for f in robot.flippers]
            + [f"bogie_{k}" for k in range(len(robot.bogie_tracks))]
            + ["valid", "reason", "converged", "steps"] + [f"t_{s}" for s in STAGES])


_INT = ("index", "noise_seed", "steps")
_BOOL = ("valid", "converged")


def rows_to_columns(rows: list[dict], columns: list[str]) -> dict[str, np.ndarray]:
    """Rows (dicts) -> columns (numpy arrays); a column a row lacks is NaN / 0 / False / ""."""
    out = {}
    for name in columns:
        if name in _INT:
            out[name] = np.array([int(r.get(name, 0)) for r in rows], dtype=np.int64)
        elif name in _BOOL:
            out[name] = np.array([bool(r.get(name, False)) for r in rows], dtype=bool)
        elif name == "reason":
            out[name] = np.array([str(r.get(name, "")) for r in rows], dtype=object)
        else:
            out[name] = np.array([float(r.get(name, math.nan)) for r in rows], dtype=np.float64)
    return out


def concat_columns(parts: list[dict[str, np.ndarray]], columns: list[str]) -> dict[str, np.ndarray]:
    """Concatenate column tables in order."""
    if not parts:
        return rows_to_columns([], columns)
    return {name: np.concatenate([p[name] for p in parts]) for name in columns}
