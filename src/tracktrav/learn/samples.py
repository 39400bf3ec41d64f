"""Evaluating samples: build each patch, measure its features, assess the robot, make table rows.

`SampleTask` is the unit of work the engines ship to workers: a small frozen (hence picklable for
inter-process transport, never written to disk) description of the robot, method and options.
Calling it on a list of `SampleSpec` returns a column table (dict of equal-length numpy arrays).
"""

from __future__ import annotations

import inspect
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .. import pipeline
from ..errors import InputError, TracktravError
from ..options import AssessOptions
from ..robot.model import RobotModel
from .patches import SampleSpec, make_patch, patch_half_size
from ..transforms import wrap_angle
from .window import WindowMeasurer, envelope_geometry, inner_half_size

METHODS = ("physics", "quasistatic")

#: What `SampleTask.evaluator` takes besides a callable: the pipeline itself.
ASSESS = "assess"

#: Stages of `Assessment.timings` stored as ``t_<stage>`` columns (milliseconds).
STAGES = ("stabilize", "articulate", "G", "O", "A", "total")

POSE = ("x", "y", "z", "roll", "pitch", "yaw", "dx", "dy", "dyaw")

#: Quasi-static samples are assessed in mosaics of MOSAIC_SIDE x MOSAIC_SIDE patches.
MOSAIC_SIDE = 8

#: Key of the per-stage times a `SampleTask` call adds to its columns (not a dataset column):
#: {"patch", "features", "solve", "rows": milliseconds spent by the worker}.
STAGE_MS = "_stage_ms"
STAGE_NAMES = ("patch", "features", "solve", "rows")


@dataclass(frozen=True)
class SampleTask:
    """What every sample of a run shares.

    Attributes
    ----------
    robot : RobotModel
    method : ``"physics"`` or ``"quasistatic"``, passed to `tracktrav.assess`.
    options : AssessOptions
    resolution : float, metres per cell of the patches.
    evaluator : ``"assess"`` (the pipeline, `tracktrav.assess`; quasi-static samples go through
        `tracktrav.assess_many` in mosaics) or a callable with `tracktrav.assess`'s signature,
        ``evaluator(terrain, robot, x, y, yaw, *, method=..., options=...) -> Assessment``, called
        once per sample (a stand-in for tests and benchmarks). Engines with several processes pickle
        it: a module-level function of a module the workers can import (see `check_evaluator`).
    """

    robot: RobotModel
    method: str = "physics"
    options: AssessOptions = field(default_factory=AssessOptions)
    resolution: float = 0.05
    evaluator: str | Callable = ASSESS

    def __post_init__(self):
        if self.method not in METHODS:
            raise InputError(f"unknown method {self.method!r}; expected one of {', '.join(METHODS)}")
        check_evaluator(self.evaluator)

    @property
    def half_size(self) -> float:
        """Half side of each patch, metres: reach + the physics margin + one cell."""
        return patch_half_size(self._reach, self.options.patch_margin, self.resolution)

    @property
    def columns(self) -> list[str]:
        """Names of the columns `__call__` returns, in order."""
        return column_names(self.robot)

    def __call__(self, specs: list[SampleSpec]) -> dict[str, np.ndarray]:
        """Evaluate ``specs`` in order; a sample that fails is a row with valid = False and its reason.

        The columns also hold `STAGE_MS`: the milliseconds this call spent per stage."""
        clock = dict.fromkeys(STAGE_NAMES, 0.0)
        if not pipeline.schedule(self.method).processes and self.evaluator == ASSESS:  # one threaded batch
            rows = self._quasistatic_rows(specs, clock)
        else:
            rows = [self.evaluate(spec, clock) for spec in specs]
        start = time.perf_counter()
        columns = rows_to_columns(rows, self.columns)
        clock["rows"] += 1e3 * (time.perf_counter() - start)
        columns[STAGE_MS] = clock
        return columns

    def _features_rows(self, specs: list[SampleSpec], terrain, x, y) -> list[dict]:
        """The feature part of the rows of ``specs``, measured on ``terrain`` at (x, y) (N,) metres."""
        yaw_path = wrap_angle(np.array([spec.aspect + spec.heading for spec in specs], dtype=float))
        # The windows `predict` measures, by the same code (`WindowMeasurer`).
        reach = self._reach
        measurer = WindowMeasurer(terrain, reach)
        feats = measurer.measure(x, y, yaw_path)
        inner = measurer.measure(x, y, yaw_path, inner_half_size(reach))
        env = measurer.envelope(x, y, yaw_path, *envelope_geometry(self.robot))
        values = {"slope": feats.slope, "aspect": feats.aspect, "roughness": feats.roughness, "heading": feats.heading,
                  "slope_inner": inner.slope, "aspect_inner": inner.aspect, "roughness_inner": inner.roughness,
                  "heading_inner": inner.heading, "env_pitch": env.pitch, "env_roll": env.roll,
                  "env_twist": env.twist, "env_bulge": env.bulge, "yaw_path": yaw_path}
        values = {k: v.tolist() for k, v in values.items()}
        return [{"index": spec.index, "slope_target": spec.slope, "roughness_target": spec.roughness,
                 "heading_target": spec.heading, "correlation_length": spec.correlation_length,
                 "aspect_target": spec.aspect, "noise_seed": spec.noise_seed,
                 **{k: v[i] for k, v in values.items()}} for i, spec in enumerate(specs)]

    def _features_row(self, spec: SampleSpec, terrain) -> dict:
        return self._features_rows([spec], terrain, 0.0, 0.0)[0]

    @property
    def _reach(self) -> float:
        cached = self.__dict__.get("_reach_value")
        if cached is None:
            cached = self.robot.reach
            object.__setattr__(self, "_reach_value", cached)
        return cached

    def _quasistatic_rows(self, specs: list[SampleSpec], clock: dict) -> list[dict]:
        """Quasi-static samples in batches: the patches of up to `MOSAIC_SIDE`^2 samples are made at
        once (`terrain.generators.rough_many`, equal to `make_patch` to rounding), tiled into one
        DEM, measured there and assessed by one `tracktrav.assess_many` call. Sample i always sits
        in tile i mod MOSAIC_SIDE^2, so its result does not depend on how the samples were split
        into chunks or workers; a tile is wider than the robot's reach plus margin, so neighbours
        never touch it or its windows."""
        from ..terrain.dem import Terrain
        from ..terrain.generators import rough_many

        tiles = MOSAIC_SIDE * MOSAIC_SIDE
        rows = {}
        groups: dict[int, list[SampleSpec]] = {}
        for spec in specs:
            groups.setdefault(spec.index // tiles, []).append(spec)
        for group in groups.values():
            start = time.perf_counter()
            patches = rough_many(2 * self.half_size, self.resolution,
                                 roughness=[s.roughness for s in group],
                                 correlation_length=[s.correlation_length for s in group],
                                 slope=[s.slope for s in group], aspect=[s.aspect for s in group],
                                 rngs=[s.noise_seed for s in group])
            n = patches.shape[1]
            half = (n - 1) // 2
            heights = np.zeros((MOSAIC_SIDE * n, MOSAIC_SIDE * n))
            tile_rc = np.array([divmod(spec.index % tiles, MOSAIC_SIDE) for spec in group]).reshape(-1, 2)
            for (r, c), patch in zip(tile_rc, patches):
                heights[r * n:(r + 1) * n, c * n:(c + 1) * n] = patch
            mosaic = Terrain(heights, self.resolution, (0.0, 0.0))
            x0 = (tile_rc[:, 1] * n + half) * self.resolution
            y0 = (tile_rc[:, 0] * n + half) * self.resolution
            now = time.perf_counter()
            clock["patch"] += 1e3 * (now - start)
            for spec, row in zip(group, self._features_rows(group, mosaic, x0, y0)):
                rows[spec.index] = row
            states = np.column_stack([x0, y0, [rows[spec.index]["yaw_path"] for spec in group]])
            start, now = now, time.perf_counter()
            clock["features"] += 1e3 * (now - start)
            batch = pipeline.assess_many(mosaic, self.robot, states, method="quasistatic", options=self.options)
            start, now = now, time.perf_counter()
            clock["solve"] += 1e3 * (now - start)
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
            clock["rows"] += 1e3 * (time.perf_counter() - now)
        return [rows[spec.index] for spec in specs]

    def evaluate(self, spec: SampleSpec, clock: dict | None = None) -> dict:
        """One sample -> one row (dict column -> value); adds its milliseconds per stage to ``clock``."""
        clock = dict.fromkeys(STAGE_NAMES, 0.0) if clock is None else clock
        start = time.perf_counter()
        terrain = make_patch(spec, self.half_size, self.resolution)
        now = time.perf_counter()
        clock["patch"] += 1e3 * (now - start)
        row = self._features_row(spec, terrain)
        yaw_path = row["yaw_path"]
        start, now = now, time.perf_counter()
        clock["features"] += 1e3 * (now - start)
        try:
            assess = pipeline.assess if self.evaluator == ASSESS else self.evaluator
            result = assess(terrain, self.robot, 0.0, 0.0, yaw_path, method=self.method, options=self.options)
        except TracktravError as exc:
            clock["solve"] += 1e3 * (time.perf_counter() - now)
            row.update(valid=False, reason=str(exc).splitlines()[0][:300], converged=False, steps=0)
            return row
        start, now = now, time.perf_counter()
        clock["solve"] += 1e3 * (now - start)
        for name in POSE + ("G", "O", "A"):
            row[name] = float(getattr(result, name))
        for name, angle in zip(result.flipper_names, result.flipper_angles):
            row[f"flipper_{name}"] = float(angle)
        for k, angle in enumerate(np.asarray(result.bogie_angles, dtype=float).reshape(-1)):
            row[f"bogie_{k}"] = float(angle)
        row.update(valid=True, reason="", converged=bool(result.converged), steps=int(result.steps))
        for stage in STAGES:
            row[f"t_{stage}"] = float(result.timings.get(stage, math.nan))
        clock["rows"] += 1e3 * (time.perf_counter() - now)
        return row


def check_evaluator(evaluator) -> None:
    """``evaluator`` is ``"assess"`` or a callable that takes `tracktrav.assess`'s arguments
    ``(terrain, robot, x, y, yaw, method=..., options=...)``; else a one-line `InputError`.

    A callable crosses to the workers of the ``local`` pool (spawn: the standard pickle, by
    reference, with this process's ``sys.path``) and of Ray (cloudpickle: by reference too, so the
    workers must import its module; a module they cannot import can be sent by value with
    ``ray.cloudpickle.register_pickle_by_value(module)``)."""
    if isinstance(evaluator, str):
        if evaluator == ASSESS:
            return
        hint = (" (the closed-form 'synthetic' stand-in left the library; the repository's "
                "tests/_synthetic.py holds it as a callable)" if evaluator == "synthetic" else "")
        raise InputError(f"unknown evaluator {evaluator!r}: pass 'assess' or a callable with tracktrav.assess's "
                         f"signature (terrain, robot, x, y, yaw, *, method, options) -> Assessment{hint}")
    if not callable(evaluator):
        raise InputError(f"evaluator must be 'assess' or a callable with tracktrav.assess's signature, got "
                         f"{type(evaluator).__name__}")
    try:
        signature = inspect.signature(evaluator)
    except (TypeError, ValueError):  # a builtin without a signature: trust it
        return
    try:
        signature.bind(None, None, 0.0, 0.0, 0.0, method="physics", options=None)
    except TypeError as exc:
        raise InputError(f"evaluator {evaluator_name(evaluator)} cannot be called as tracktrav.assess is "
                         f"(terrain, robot, x, y, yaw, *, method, options): {exc}") from None


def evaluator_name(evaluator) -> str:
    """What a dataset manifest records: ``"assess"``, or the callable's ``module.qualname``."""
    if isinstance(evaluator, str):
        return evaluator
    target = getattr(evaluator, "func", evaluator)  # functools.partial: its function
    qualname = getattr(target, "__qualname__", type(target).__qualname__)
    return f"{getattr(target, '__module__', '?')}.{qualname}"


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
    """Concatenate column tables in order; their `STAGE_MS`, where present, are summed."""
    if not parts:
        return rows_to_columns([], columns)
    out = {name: np.concatenate([p[name] for p in parts]) for name in columns}
    clocks = [p[STAGE_MS] for p in parts if STAGE_MS in p]
    if clocks:
        out[STAGE_MS] = {k: sum(c.get(k, 0.0) for c in clocks) for k in STAGE_NAMES}
    return out
