"""Cost maps over (x, y, yaw): every map cell centre at a stride, every heading, one batch at a time.

`cost_map` assesses the robot at the centre of every map cell (see `maps.grid`) and every yaw in
``np.arange(yaws) * 2 pi / yaws``, through `tracktrav.assess_many`, in chunks of map rows (the
unit of progress and of checkpointing). The result, `CostMap`, holds layers of shape
(n_yaw, rows, cols) sharing one geometry, NaN where a state is invalid, and the per-cell summaries
over yaw a planner wants (`aggregate`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from .._deprecated import renamed_field
from .._typing import ArrayLike, PathLike, Triple
from .._checks import check_memory, check_method
from ..errors import InputError
from ..options import AssessOptions, check_options
from ..pipeline import assess_many, schedule  # (it imports a stabiliser only when one is called)
from ..progress import ProgressBar
from ..robot.model import RobotModel, check_robot
from ..status import Status
from ..terrain.dem import Terrain, check_terrain
from .checkpoint import Checkpoint, run_fingerprint
from .grid import check_count, check_known_ground, map_grid, yaw_headings
from .scoring import CostScales, check_cost_scales, combined_cost

POSE_LAYERS = ("z", "roll", "pitch")
COST_LAYERS = ("G", "O", "A")
REASON_VALID = ""
REASON_NO_FIT = "the robot does not fit here: too near the terrain edge"


def flipper_layer(name: str) -> str:
    """Layer name of a flipper's angle: ``flipper_<name>``."""
    return f"flipper_{name}"


def layer_names(flipper_names) -> tuple[str, ...]:
    """The per-yaw float layers of a map, in order: pose, costs, then one per flipper (by name)."""
    return POSE_LAYERS + COST_LAYERS + tuple(flipper_layer(n) for n in flipper_names)


def aggregate(layers: dict[str, np.ndarray], valid: np.ndarray, yaws: np.ndarray,
              scales: CostScales) -> dict[str, np.ndarray]:
    """Per-cell summaries over yaw.

    Parameters
    ----------
    layers : {"G", "O", "A": ndarray (n_yaw, rows, cols)}, NaN where invalid.
    valid : ndarray (n_yaw, rows, cols), bool.
    yaws : ndarray (n_yaw,), radians.
    scales : the combined cost's scales.

    Returns
    -------
    dict of ndarray (rows, cols):
        ``worst_G``, ``worst_O``, ``worst_A``, ``worst_C``: maximum over the valid yaws (NaN where
        none is valid: only a rest is valid); ``best_C``: minimum combined cost over the valid yaws; ``best_yaw``:
        radians, the yaw achieving it (the first on ties; NaN where no yaw is valid);
        ``valid_fraction``: fraction of the yaws that are valid; ``unstable_fraction``: fraction
        of the yaws whose robot tips (A > 1, status ``tipped_over``).
    """
    out = {}
    any_valid = valid.any(axis=0)
    combined = combined_cost(layers["G"], layers["O"], layers["A"], scales)
    for name, values in (("G", layers["G"]), ("O", layers["O"]), ("A", layers["A"]), ("C", combined)):
        worst = np.where(valid, values, -np.inf).max(axis=0)
        out[f"worst_{name}"] = np.where(any_valid, worst, np.nan)
    masked = np.where(valid, combined, np.inf)
    best = masked.argmin(axis=0)
    out["best_C"] = np.where(any_valid, np.take_along_axis(masked, best[None], axis=0)[0], np.nan)
    out["best_yaw"] = np.where(any_valid, yaws[best], np.nan)
    n_yaw = max(len(yaws), 1)
    out["valid_fraction"] = valid.sum(axis=0) / n_yaw
    out["unstable_fraction"] = (np.nan_to_num(layers["A"], nan=0.0) > 1.0).sum(axis=0) / n_yaw
    return out


class YawLayers:
    """The yaw count and the layer names of a map, for a class with ``yaws`` (n_yaw,) rad and
    ``flipper_names``: `CostMap`, and the site map on disk (`maps.store.SiteMap`)."""

    @property
    def n_yaw(self) -> int:
        return len(self.yaws)

    @property
    def layer_names(self) -> tuple[str, ...]:
        """The per-yaw float layers, in order."""
        return layer_names(self.flipper_names)


@dataclass(frozen=True, eq=False)
class CostMap(YawLayers):
    """Layers over (yaw, row, col) sharing one geometry, and their summaries over yaw.

    Map cell (r, c) has its centre at world ``(origin[0] + c * resolution, origin[1] + r * resolution)``
    (row along +y, column along +x, as the terrain); layer ``[k, r, c]`` is the state at that
    centre with yaw ``yaws[k]``.

    Attributes
    ----------
    yaws : ndarray (n_yaw,), radians.
    resolution : map cell size, metres. origin : ndarray (2,), metres. stride : terrain cells per map cell.
    method : the stabiliser. robot : the robot's name. flipper_names : tuple of n names.
    layers : {name: ndarray (n_yaw, rows, cols), float64}: ``z`` (m), ``roll``, ``pitch`` (rad),
        ``G`` (m), ``O``, ``A``, and ``flipper_<name>`` (rad) for each flipper; NaN where invalid.
    rest : ndarray (n_yaw, rows, cols), bool: the state's values count, the robot came to rest there
        (a learnt map: the model could predict the state). Files and ROS layers keep the key
        ``valid`` for it; the attribute ``valid`` is a deprecated alias.
    reason_code : ndarray (n_yaw, rows, cols), int16, index into ``reasons`` (0 = at rest).
    reasons : tuple of str: why states are invalid (``reasons[0] == ""``).
    fits : ndarray (rows, cols), bool: the robot fits on the cell (elsewhere nothing was assessed).
    cost_scales : scales of the combined cost C (`maps.scoring`).
    summary : {name: ndarray (rows, cols)}, see `aggregate` (computed on construction).
    """

    yaws: np.ndarray
    resolution: float
    origin: np.ndarray
    stride: int
    method: str
    robot: str
    flipper_names: tuple[str, ...]
    layers: dict[str, np.ndarray]
    rest: np.ndarray
    reason_code: np.ndarray
    reasons: tuple[str, ...]
    fits: np.ndarray
    cost_scales: CostScales = field(default_factory=CostScales)
    summary: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "yaws", np.asarray(self.yaws, dtype=float))
        object.__setattr__(self, "origin", np.asarray(self.origin, dtype=float).reshape(2))
        object.__setattr__(self, "flipper_names", tuple(self.flipper_names))
        object.__setattr__(self, "reasons", tuple(self.reasons))
        object.__setattr__(self, "cost_scales", check_cost_scales(self.cost_scales))
        shape = (len(self.yaws),) + tuple(np.shape(self.fits))
        for name, values in list(self.layers.items()) + [("rest", self.rest), ("reason_code", self.reason_code)]:
            if np.shape(values) != shape:
                raise InputError(f"cost map layer {name} must have shape {shape} (n_yaw, rows, cols), "
                                 f"got {np.shape(values)}")
        missing = [n for n in self.layer_names if n not in self.layers]
        if missing:
            raise InputError(f"cost map is missing layer(s) {', '.join(missing)}")
        object.__setattr__(self, "summary", aggregate(self.layers, self.rest, self.yaws, self.cost_scales))

    # ------------------------------------------------------------------ geometry
    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols) of the map."""
        return tuple(self.fits.shape)

    def xy_grid(self) -> tuple[np.ndarray, np.ndarray]:
        """World (x, y) of every map cell centre, each (rows, cols), metres."""
        rows, cols = self.shape
        return np.meshgrid(self.origin[0] + self.resolution * np.arange(cols),
                           self.origin[1] + self.resolution * np.arange(rows))

    def index(self, x: ArrayLike, y: ArrayLike, yaw: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(k, r, c) of the nearest yaw and map cell to world (x, y, yaw); -1 where off the map."""
        x, y, yaw = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x, y, yaw)))
        rows, cols = self.shape
        c = np.rint((x - self.origin[0]) / self.resolution)
        r = np.rint((y - self.origin[1]) / self.resolution)
        inside = (c >= 0) & (c < cols) & (r >= 0) & (r < rows)
        k = np.rint(np.mod(yaw, 2 * np.pi) / (2 * np.pi / self.n_yaw)).astype(np.int64) % self.n_yaw
        return (np.where(inside, k, -1), np.where(inside, r, -1).astype(np.int64),
                np.where(inside, c, -1).astype(np.int64))

    def __getitem__(self, name: str) -> np.ndarray:
        """A per-yaw layer (``"G"``, ``"flipper_front_left"``, ``"rest"`` or its file name ``"valid"``, ...)
        or a summary (``"worst_A"``)."""
        if name in self.layers:
            return self.layers[name]
        if name in ("rest", "valid"):
            return self.rest
        if name in self.summary:
            return self.summary[name]
        known = list(self.layers) + ["rest", "valid"] + list(self.summary)
        raise InputError(f"cost map has no layer {name!r}; known: {', '.join(known)}")

    # ------------------------------------------------------------------ files
    def save(self, path: PathLike) -> None:
        """Write the map: `.npz` (every layer), `.tif` (GeoTIFF bands, needs the io extra)."""
        from .io import save_costmap

        save_costmap(self, path)

    @classmethod
    def load(cls, path: PathLike, rows: tuple[int, int] | None = None,
             cols: tuple[int, int] | None = None) -> "CostMap":
        """Read a map written by `CostMap.save` (`.npz`), or map rows [r0, r1) x columns [c0, c1) of a
        `.zarr` site map (`maps.store.SiteMap.read`: only that window's chunks are read)."""
        from .io import load_costmap

        return load_costmap(path, rows, cols)


renamed_field(CostMap, "valid", "rest", "valid means 'has values' in every other result")


def _chunks(rows_fit: tuple[int, int], states_per_row: int, method: str, chunk_rows,
            workers) -> list[tuple[int, int]]:
    r0, r1 = rows_fit
    if chunk_rows is None:
        # states per `assess_many` call (at least one map row): the stabiliser's own schedule
        plan = schedule(method)
        target = plan.states_per_call
        if plan.processes:
            target *= (os.cpu_count() or 1) if workers is None else max(1, int(workers))
        chunk_rows = max(1, target // max(states_per_row, 1))
    else:
        chunk_rows = check_count(chunk_rows, "chunk_rows")
    return [(a, min(a + chunk_rows, r1 + 1)) for a in range(r0, r1 + 1, chunk_rows)]


def cost_map(terrain: Terrain, robot: RobotModel, yaws: int = 16, stride: int = 1, method: str = "quasistatic",
             options: AssessOptions | dict | None = None, progress: bool = False, *, workers: int | None = None,
             checkpoint: Checkpoint | None = None, chunk_rows: int | None = None,
             cost_scales: CostScales | Triple | None = None, engine: str = "local", tile: int | None = None,
             address: str | None = None, store: PathLike | None = None) -> CostMap:
    """Assess ``robot`` at every map cell centre and yaw of ``terrain``.

    Parameters
    ----------
    terrain : `Terrain`. robot : `RobotModel`.
    yaws : int >= 1
        Number of headings; the map's yaws are ``np.arange(yaws) * 2 pi / yaws`` radians.
    stride : int >= 1
        Terrain cells per map cell: map cell (r, c) is terrain cell (r * stride, c * stride).
    method : ``"quasistatic"`` or ``"physics"``.
    options : `AssessOptions` passed to `assess_many` (its ``patch_margin`` sets where the robot fits).
    progress : show a progress bar (rich, on stderr).
    workers : processes/threads for `assess_many` (None = all cores).
    checkpoint : `Checkpoint` or None
        Save each finished chunk there and, if it already holds finished rows of a run with the
        same inputs, reuse them (a run with different inputs raises `InputError`). The caller
        removes it once the map is saved.
    chunk_rows : map rows per `assess_many` call, the unit of progress and of checkpoints (default:
        about 1000 states per worker for physics, 16,384 states for quasistatic; at least one row).
    cost_scales : `CostScales` or (G, O, A) for the combined cost (default ``CostScales()``).
    engine : ``"local"`` (this process; with no ``tile`` nor ``store``, the map in one piece) or
        ``"ray"`` (one Ray task per tile, `maps.site`). address : the Ray cluster (default: a local
        instance, or the one this process already initialised).
    tile : map cells per tile side: solve the map tile by tile (`maps.site`; default 64 with ray).
    store : a ``.zarr`` path: write the map there tile by tile, resuming what it holds, and return
        its lazy `SiteMap` (`SiteMap.read` loads a window) instead of a `CostMap`.

    Returns
    -------
    CostMap
        Layers (n_yaw, rows, cols) with rows = (terrain rows - 1) // stride + 1 (cols alike),
        resolution = terrain resolution * stride, origin = terrain origin; NaN and invalid where
        the robot does not fit or the stabiliser flagged the state.

    Raises
    ------
    InputError
        Bad yaws, stride or method; a stride that skips every cell where the robot fits; a terrain
        with no cell of known ground under the robot; a checkpoint from a different run.
    """
    check_terrain(terrain)
    check_robot(robot)
    if engine != "local" or tile is not None or store is not None:
        from . import site

        site.check_engine(engine, address)
        if checkpoint is not None or chunk_rows is not None:
            raise InputError("checkpoint and chunk_rows apply to the map in one piece: a tiled map resumes from "
                             "its store (store=...)")
        return site.tiled_cost_map(terrain, robot, yaws=yaws, stride=stride, method=method, options=options,
                                   tile=tile, engine=engine, address=address, workers=workers, store=store,
                                   progress=progress, cost_scales=cost_scales)
    if address:
        raise InputError("--address applies to the ray engine only; drop it or use --engine ray")
    yaw_list = yaw_headings(yaws)
    method = check_method(method)
    options = check_options(options)
    scales = check_cost_scales(cost_scales)
    if checkpoint is not None and not isinstance(checkpoint, Checkpoint):
        raise InputError(f"checkpoint must be a tracktrav.maps.Checkpoint, got {type(checkpoint).__name__}")
    workers = None if workers is None else check_count(workers, "workers")
    grid = map_grid(terrain, robot, stride, options)
    check_known_ground(terrain, robot, grid)

    n_yaw = len(yaw_list)
    # (the inputs' digest only where a checkpoint keeps it)
    fingerprint = None if checkpoint is None else run_fingerprint(terrain, robot, n_yaw, grid.stride, method, options)
    layers, valid, reason_code, reasons, done = _empty_or_resumed(robot, grid, n_yaw, checkpoint, fingerprint)

    (c0, c1) = grid.cols_fit
    n_cols = c1 - c0 + 1
    chunks = [(a, b) for a, b in _chunks(grid.rows_fit, n_cols * n_yaw, method, chunk_rows, workers)
              if not done[a:b].all()]
    reason_index = {r: i for i, r in enumerate(reasons)}
    total = sum((b - a) * n_cols * n_yaw for a, b in chunks)
    with ProgressBar(total, f"{method} map (states)", bool(progress) and total > 0) as bar:
        for a, b in chunks:
            states = grid.states(a, b, yaw_list)
            batch = assess_many(terrain, robot, states, method=method, options=options, workers=workers)
            _store(batch, (a, b), (c0, c1 + 1), n_yaw, robot, layers, valid, reason_code, reasons, reason_index)
            done[a:b] = True
            if checkpoint is not None:
                checkpoint.save(fingerprint, done, layers, valid, reason_code, reasons)
            bar.update(len(states))
    return CostMap(yaws=yaw_list, resolution=grid.resolution, origin=grid.origin, stride=grid.stride,
                   method=method, robot=robot.name, flipper_names=tuple(f.name for f in robot.flippers),
                   layers=layers, rest=valid, reason_code=reason_code, reasons=tuple(reasons), fits=grid.fits,
                   cost_scales=scales)


def _empty_or_resumed(robot, grid, n_yaw, checkpoint, fingerprint):
    """The arrays a map fills: layers {name: (n_yaw, rows, cols) float}, valid (n_yaw, rows, cols),
    reason_code (int16, alike) with its reasons, and done (rows,) bool; empty (NaN, the cells where
    the robot does not fit so coded), or as far as ``checkpoint`` holds the run ``fingerprint``."""
    rows, cols = grid.shape
    names = layer_names(f.name for f in robot.flippers)
    # the layers, the masks and the batch of states of one chunk of rows, float64
    check_memory(n_yaw * rows * cols * (len(names) + 4) * 8 * 2, f"a {rows} x {cols} map x {n_yaw} yaws",
                 "use a larger --stride or fewer --yaws")
    layers = {n: np.full((n_yaw, rows, cols), np.nan) for n in names}
    valid = np.zeros((n_yaw, rows, cols), bool)
    reason_code = np.where(grid.fits, 0, 1)[None].repeat(n_yaw, axis=0).astype(np.int16)
    reasons = [REASON_VALID, REASON_NO_FIT]
    done = np.zeros(rows, bool)
    saved = checkpoint.load(fingerprint) if checkpoint is not None else None
    if saved is not None:
        done = saved["done"]
        reasons = saved["reasons"]
        valid[:, done] = saved["valid"][:, done]
        reason_code[:, done] = saved["reason_code"][:, done]
        for n in names:
            layers[n][:, done] = saved["layers"][n][:, done]
    return layers, valid, reason_code, reasons, done


def _store(batch, row_span, col_span, n_yaw, robot, layers, valid, reason_code, reasons, reason_index):
    """Copy one chunk's `BatchAssessment` (ordered row, column, yaw) into the (yaw, row, col) layers."""
    (a, b), (ca, cb) = row_span, col_span
    shape = (b - a, cb - ca, n_yaw)
    has = np.asarray(batch.valid, bool)  # a stable state with values (any status)
    # traversable: at rest; a robot that tipped or did not come to rest keeps its values (its A shows
    # why) but is not valid, and its reason names the status
    ok = has & np.array([s == Status.REST for s in batch.status], dtype=bool)

    def put(target, values):
        values = np.where(has, np.asarray(values, dtype=float), np.nan)
        target[:, a:b, ca:cb] = values.reshape(shape).transpose(2, 0, 1)

    for n in POSE_LAYERS + COST_LAYERS:
        put(layers[n], getattr(batch, n))
    angles = np.asarray(batch.flipper_angles, dtype=float).reshape(len(ok), -1)
    for i, f in enumerate(robot.flippers):
        put(layers[flipper_layer(f.name)], angles[:, i])
    valid[:, a:b, ca:cb] = ok.reshape(shape).transpose(2, 0, 1)
    codes = np.zeros(len(ok), np.int16)
    for i in np.flatnonzero(~ok):
        text = batch.reason[i] or "invalid"
        if text not in reason_index:
            reason_index[text] = len(reasons)
            reasons.append(text)
        codes[i] = reason_index[text]
    reason_code[:, a:b, ca:cb] = codes.reshape(shape).transpose(2, 0, 1)
