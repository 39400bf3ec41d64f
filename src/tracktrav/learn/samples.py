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
from ..transforms import wrap_angle
from .window import WindowMeasurer, envelope_geometry, inner_half_size

METHODS = ("physics", "quasistatic")
EVALUATORS = ("assess", "synthetic")

#: Stages of `Assessment.timings` stored as ``t_<stage>`` columns (milliseconds).
STAGES = ("stabilize", "articulate", "G", "O", "A", "total")

POSE = ("x", "y", "z", "roll", "pitch", "yaw", "dx", "dy", "dyaw")

#: Quasi-static samples are assessed in mosaics of MOSAIC_SIDE x MOSAIC_SIDE patches.
MOSAIC_SIDE = 8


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
        return patch_half_size(self._reach, self.options.patch_margin, self.resolution)

    @property
    def columns(self) -> list[str]:
        """Names of the columns `__call__` returns, in order."""
        return column_names(self.robot)

    def __call__(self, specs: list[SampleSpec]) -> dict[str, np.ndarray]:
        """Evaluate ``specs`` in order; a sample that fails is a row with valid = False and its reason."""
        if self.method == "quasistatic" and self.evaluator == "assess":
            rows = self._quasistatic_rows(specs)
        else:
            rows = [self.evaluate(spec) for spec in specs]
        return rows_to_columns(rows, self.columns)

    def _features_row(self, spec: SampleSpec, terrain) -> dict:
        yaw_path = float(wrap_angle(spec.aspect + spec.heading))
        # The windows `predict` measures, by the same code (`WindowMeasurer`).
        reach = self._reach
        measurer = WindowMeasurer(terrain, reach)
        feats = measurer.measure(0.0, 0.0, yaw_path)
        inner = measurer.measure(0.0, 0.0, yaw_path, inner_half_size(reach))
        env = measurer.envelope(0.0, 0.0, yaw_path, *envelope_geometry(self.robot))
        return {"index": spec.index, "slope_target": spec.slope, "roughness_target": spec.roughness,
                "heading_target": spec.heading, "correlation_length": spec.correlation_length,
                "aspect_target": spec.aspect, "noise_seed": spec.noise_seed,
                "slope": float(feats.slope[0]), "aspect": float(feats.aspect[0]),
                "roughness": float(feats.roughness[0]), "heading": float(feats.heading[0]),
                "slope_inner": float(inner.slope[0]), "aspect_inner": float(inner.aspect[0]),
                "roughness_inner": float(inner.roughness[0]), "heading_inner": float(inner.heading[0]),
                "env_pitch": float(env.pitch[0]), "env_roll": float(env.roll[0]), "env_twist": float(env.twist[0]),
                "env_bulge": float(env.bulge[0]), "yaw_path": yaw_path}

    @property
    def _reach(self) -> float:
        cached = self.__dict__.get("_reach_value")
        if cached is None:
            cached = self.robot.reach
            object.__setattr__(self, "_reach_value", cached)
        return cached

    def _quasistatic_rows(self, specs: list[SampleSpec]) -> list[dict]:
        """Quasi-static samples in batches: the patches of up to `MOSAIC_SIDE`^2 samples are tiled into
        one DEM and assessed by one `tracktrav.assess_many` call. Sample i always sits in tile
        i mod MOSAIC_SIDE^2, so its result does not depend on how the samples were split into
        chunks or workers; a tile is wider than the robot's reach plus margin, so neighbours never
        touch it."""
        from .. import assess_many
        from ..terrain.dem import Terrain

        tiles = MOSAIC_SIDE * MOSAIC_SIDE
        rows = {}
        groups: dict[int, list[SampleSpec]] = {}
        for spec in specs:
            groups.setdefault(spec.index // tiles, []).append(spec)
        for group in groups.values():
            patches = [make_patch(spec, self.half_size, self.resolution) for spec in group]
            n = patches[0].shape[0]
            heights = np.zeros((MOSAIC_SIDE * n, MOSAIC_SIDE * n))
            states = []
            for spec, patch in zip(group, patches):
                r, c = divmod(spec.index % tiles, MOSAIC_SIDE)
                heights[r * n:(r + 1) * n, c * n:(c + 1) * n] = patch.heights
                row = self._features_row(spec, patch)
                rows[spec.index] = row
                half = (n - 1) // 2
                states.append(((c * n + half) * self.resolution, (r * n + half) * self.resolution, row["yaw_path"]))
            mosaic = Terrain(heights, self.resolution, (0.0, 0.0))
            batch = assess_many(mosaic, self.robot, np.array(states), method="quasistatic", options=self.options)
            for k, spec in enumerate(group):
                row = rows[spec.index]
                if not batch.valid[k]:
                    row.update(valid=False, reason=str(batch.reason[k])[:300], converged=False, steps=0)
                    continue
                x0, y0 = states[k][0], states[k][1]
                for name in POSE + ("G", "O", "A"):
                    row[name] = float(getattr(batch, name)[k])
                row["x"] -= x0  # back to the patch frame, centred on the origin like the physics rows
                row["y"] -= y0
                for name, angle in zip(batch.flipper_names, batch.flipper_angles[k]):
                    row[f"flipper_{name}"] = float(angle)
                for j, angle in enumerate(batch.bogie_angles[k]):
                    row[f"bogie_{j}"] = float(angle)
                row.update(valid=True, reason="", converged=bool(batch.converged[k]), steps=int(batch.steps[k]))
                for stage in STAGES:
                    values = batch.timings.get(stage)
                    row[f"t_{stage}"] = float(values[k]) if values is not None else math.nan
        return [rows[spec.index] for spec in specs]

    def evaluate(self, spec: SampleSpec) -> dict:
        """One sample -> one row (dict column -> value)."""
        terrain = make_patch(spec, self.half_size, self.resolution)
        row = self._features_row(spec, terrain)
        yaw_path = row["yaw_path"]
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
             "aspect_target", "noise_seed", "slope", "aspect", "roughness", "heading", "slope_inner",
             "aspect_inner", "roughness_inner", "heading_inner", "env_pitch", "env_roll", "env_twist", "env_bulge",
             "yaw_path"]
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
