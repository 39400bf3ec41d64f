"""Site maps: a cost map cut into tiles, one task per tile, on this machine or a Ray cluster.

`site_map` plans the tiles (`maps.tiles`), opens the output store (`maps.store`) and solves every
tile the store does not hold yet:

* ``engine="local"``: the tiles one after another in this process (the quasi-static kernel uses
  every core of the machine; physics, ``workers`` processes);
* ``engine="ray"``: one Ray task per tile (1 CPU each, at most two per CPU in flight), on the
  cluster at ``address`` or on a local instance started for the run. A task whose worker dies is
  retried by Ray (``max_retries``); a task that raises is not.

A task reads only its tile's window of the DEM plus the halo (`maps.sources`), solves the tile's
states with the same `assess_many` call the single-process map makes, and returns the tile's
layers; the driver writes them to the store and records the tile (`SiteStore.write_tile`). A
driver killed at any point and run again solves only the tiles not recorded.

Numbers: the states of a tile are the single-process map's own (same x, y, yaw floats), and the
window keeps the DEM's origin and its (row, col) offset (`Terrain.in_frame`), so every terrain lookup
computes the whole DEM's floats: a tiled map equals the map in one piece bit for bit (docs/site-maps.md).
"""

from __future__ import annotations

import dataclasses
import os
import resource
import tempfile
import time
from dataclasses import dataclass, field

import numpy as np

from .._checks import check_method
from .._deprecated import renamed_field
from ..errors import InputError, require
from ..options import AssessOptions, check_options
from ..progress import ProgressBar
from ..robot.model import RobotModel, check_robot
from ..pipeline import assess_many  # (it imports a stabiliser only when one is called)
from .checkpoint import robot_digest
from .costmap import REASON_NO_FIT, REASON_VALID, _store, layer_names
from .grid import MapGrid, check_count, map_grid, yaw_headings
from .scoring import check_cost_scales
from .sources import DemGeometry, open_source, window_terrain
from .store import SiteMap, SiteStore
from .tiles import Tile, TilePlan, plan_tiles

ENGINES = ("local", "ray")
#: map cells per tile side when none is given (see docs/site-maps.md: the overhead per tile stays
#: a few per cent of its compute above about 32 x 32 cells x 16 yaws)
DEFAULT_TILE = 64
#: Ray task retries after its worker died (a task that raises is not retried)
MAX_RETRIES = 3


@dataclass(frozen=True, eq=False)
class TileTask:
    """What every tile task of one map shares (sent to each Ray worker once)."""

    geometry: DemGeometry
    robot: RobotModel
    grid: MapGrid
    yaws: np.ndarray
    method: str
    options: AssessOptions
    workers: int | None = None

    @property
    def names(self) -> tuple[str, ...]:
        return layer_names(f.name for f in self.robot.flippers)


def tile_states(grid: MapGrid, tile: Tile, yaws: np.ndarray) -> np.ndarray:
    """The (x, y, yaw) states of a tile's fitting cells, ordered row, column, yaw (as `MapGrid.states`)."""
    (r0, r1), (c0, c1) = tile.fit_rows, tile.fit_cols
    yy, xx, kk = np.meshgrid(grid.ys()[r0:r1], grid.xs()[c0:c1], yaws, indexing="ij")
    return np.column_stack([xx.ravel(), yy.ravel(), kk.ravel()])


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: kilobytes


def solve_tile(task: TileTask, source, tile: Tile) -> dict:
    """Solve one tile.

    Returns
    -------
    dict: ``layers`` {name: (n_yaw, tile rows, tile cols)}, ``valid``, ``reason_code`` (indices into
    ``reasons``, this tile's own list), ``fits`` (tile rows, tile cols), ``states``, and timings in ms:
    ``read_ms`` (window read), ``solve_ms`` (`assess_many` and the copy into layers), ``task_ms``;
    ``started`` (time.time() at the start), ``pid``, ``peak_rss_mb`` (the process's peak so far).
    """
    t0, started = time.perf_counter(), time.time()
    n_yaw = len(task.yaws)
    rows, cols = tile.shape
    fits = np.zeros((rows, cols), bool)
    (fr0, fr1), (fc0, fc1) = tile.fit_rows, tile.fit_cols
    (r0, _), (c0, _) = tile.rows, tile.cols
    fits[fr0 - r0:fr1 - r0, fc0 - c0:fc1 - c0] = True
    layers = {n: np.full((n_yaw, rows, cols), np.nan) for n in task.names}
    valid = np.zeros((n_yaw, rows, cols), bool)
    reason_code = np.where(fits, 0, 1)[None].repeat(n_yaw, axis=0).astype(np.int16)
    reasons = [REASON_VALID, REASON_NO_FIT]
    read_ms = solve_ms = 0.0
    n_states = 0
    if tile.n_fit:
        heights = source.read(tile.window)
        terrain = window_terrain(heights, task.geometry, tile.window)
        del heights
        t1 = time.perf_counter()
        read_ms = 1e3 * (t1 - t0)
        states = tile_states(task.grid, tile, task.yaws)
        n_states = len(states)
        batch = assess_many(terrain, task.robot, states, method=task.method, options=task.options,
                                 workers=task.workers)
        _store(batch, (fr0 - r0, fr1 - r0), (fc0 - c0, fc1 - c0), n_yaw, task.robot, layers, valid, reason_code,
               reasons, {r: i for i, r in enumerate(reasons)})
        solve_ms = 1e3 * (time.perf_counter() - t1)
    return {"index": tile.index, "layers": layers, "valid": valid, "reason_code": reason_code, "reasons": reasons,
            "fits": fits, "states": n_states, "read_ms": read_ms, "solve_ms": solve_ms,
            "task_ms": 1e3 * (time.perf_counter() - t0), "started": started, "pid": os.getpid(),
            "peak_rss_mb": _peak_rss_mb()}


def _ray_tile(task, source, tile):
    """A tile as a Ray task: the solver's threads limited to the CPUs Ray gave the task."""
    import numba
    import ray

    cpus = ray.get_runtime_context().get_assigned_resources().get("CPU", 1)
    n = max(1, min(int(round(cpus)) or 1, numba.config.NUMBA_NUM_THREADS))
    numba.set_num_threads(n)
    return solve_tile(dataclasses.replace(task, workers=n), source, tile)  # physics: n processes, not all cores


@dataclass
class SiteRun:
    """What one `site_map` call did.

    Attributes
    ----------
    path : the store. plan : the tiles. skipped : tiles already in the store at the start.
    tiles : one dict per tile solved by this run: ``index``, ``states``, ``read_ms``, ``solve_ms``,
        ``task_ms``, ``write_ms`` (driver), ``latency_ms`` (submit to task start), ``pid``,
        ``peak_rss_mb``; times in ms. wall_ms : wall time of the run, ms (``seconds``, the same in
        s, is a deprecated alias for one release). engine : its name. cpus : CPUs it used.
    """

    path: str
    plan: TilePlan
    engine: str
    cpus: int
    skipped: int = 0
    tiles: list = field(default_factory=list)
    wall_ms: float = 0.0

    @property
    def solved(self) -> int:
        return len(self.tiles)

    def open(self) -> SiteMap:
        return SiteMap(self.path)


renamed_field(SiteRun, "seconds", "wall_ms", "one time unit: milliseconds", scale=1e-3)


def check_engine(engine: str, address) -> str:
    """Validate the engine's name and that ``address`` goes with ``ray`` only."""
    if engine not in ENGINES:
        raise InputError(f"unknown engine {engine!r}; expected one of {', '.join(ENGINES)}")
    if engine == "local" and address:
        raise InputError("--address applies to the ray engine only; drop it or use --engine ray")
    return engine


def _fingerprint(source, robot, n_yaw, stride, method, options, tile) -> dict[str, str]:
    import hashlib

    return {"robot": f"{robot.name} ({robot_digest(robot)})", "terrain": source.digest(), "yaws": str(n_yaw),
            "stride": str(stride), "method": method,
            "options": hashlib.sha256(repr(options).encode()).hexdigest()[:16], "tile": str(tile)}


def plan_site_map(dem, robot: RobotModel, *, yaws=16, stride=1, method="quasistatic", options=None, tile=None):
    """(source, task, plan) of a map: validates everything a run needs without solving anything."""
    check_robot(robot)
    yaw_list = yaw_headings(yaws)
    method = check_method(method)
    options = check_options(options)
    source = open_source(dem)
    geometry = source.geometry
    grid = map_grid(geometry, robot, stride, options)
    if tile is None:
        tile = DEFAULT_TILE
    plan = plan_tiles(grid, geometry.shape, geometry.resolution, robot.reach, options, tile)
    task = TileTask(geometry, robot, grid, yaw_list, method, options)
    return source, task, plan


def site_map(dem, robot: RobotModel, *, store, yaws: int = 16, stride: int = 1, method: str = "quasistatic",
             options: AssessOptions | dict | None = None, tile: int | None = None, engine: str = "local",
             address: str | None = None, workers: int | None = None, restart: bool = False,
             progress: bool = False, cost_scales=None, only=None) -> SiteRun:
    """Solve a cost map tile by tile into the store ``store`` (``.zarr``), resuming what it holds.

    Parameters
    ----------
    dem : `Terrain`, or the path of a DEM (a GeoTIFF is read by windows; other formats are loaded).
    robot, yaws, stride, method, options, cost_scales : as `cost_map`.
    store : path of the output store (a ``.zarr`` folder; created, or resumed if it holds this map).
    tile : map cells per tile side (default `DEFAULT_TILE`); its terrain cells must be >= the halo.
    engine : ``"local"`` or ``"ray"``. address : Ray cluster (``host:port`` or ``auto``; default: a
        local instance with ``workers`` CPUs, or the one already initialised in this process).
    workers : local: physics processes per tile; ray: CPUs of the local instance it starts.
    restart : delete the store first. progress : progress bar of tiles (stderr).
    only : (a, b) indices of the tiles to solve (a sub-area; default every tile); the store still
        spans the whole map (chunks never written take no space).

    Returns
    -------
    SiteRun (``.open()`` reads the map lazily).

    Raises
    ------
    InputError
        Bad arguments; a tile smaller than the halo; an unreachable Ray address; a store of another
        map (shape, yaws, tile or inputs).
    """
    check_engine(engine, address)
    workers = None if workers is None else check_count(workers, "workers")
    source, task, plan = plan_site_map(dem, robot, yaws=yaws, stride=stride, method=method, options=options,
                                       tile=tile)
    scales = check_cost_scales(cost_scales)
    grid = plan.grid
    meta = {"shape": list(grid.shape), "yaws": [float(v) for v in task.yaws], "tile": plan.tile,
            "layout": list(plan.layout), "layers": list(task.names), "resolution": float(grid.resolution),
            "origin": [float(v) for v in grid.origin], "stride": grid.stride, "method": task.method,
            "robot": robot.name, "flipper_names": [f.name for f in robot.flippers],
            "cost_scales": list(scales.as_tuple()), "halo": plan.halo}
    fingerprint = _fingerprint(source, robot, len(task.yaws), grid.stride, task.method, task.options, plan.tile)
    if engine == "ray" and address not in (None, "", "auto"):
        from ..learn.engines import check_ray_address

        check_ray_address(address)  # a TCP connection within 3 s, or one line: before anything is written
    out = SiteStore.open_for_run(store, meta, fingerprint, restart=restart)
    runner = _RayRunner(address, workers) if engine == "ray" else None
    try:
        done = out.done()
        wanted = plan.tiles if only is None else _select(plan, only)
        todo = [t for t in wanted if done[t.index] == 0]
        run = SiteRun(str(out.path), plan, engine, runner.cpus if runner else (os.cpu_count() or 1),
                      skipped=len(wanted) - len(todo))
        start = time.perf_counter()
        with ProgressBar(len(wanted), f"{task.method} map (tiles)", bool(progress)) as bar:
            bar.update(run.skipped)
            if runner is None:
                local = TileTask(task.geometry, task.robot, task.grid, task.yaws, task.method, task.options, workers)
                for t in todo:
                    submitted = time.time()
                    _record(run, out, t, solve_tile(local, source, t), submitted)
                    bar.update(1)
            else:
                # the largest tiles first: the small ones at the map's edges fill the last wave
                todo = sorted(todo, key=lambda t: -t.n_fit)
                for t, result, submitted in runner.run(task, source, todo):
                    _record(run, out, t, result, submitted)
                    bar.update(1)
        run.wall_ms = 1e3 * (time.perf_counter() - start)
        return run
    finally:
        if runner is not None:
            runner.close()


def _select(plan: TilePlan, only) -> list[Tile]:
    by_index = {t.index: t for t in plan.tiles}
    out = []
    for index in only:
        key = tuple(int(v) for v in index)
        if key not in by_index:
            a, b = plan.layout
            raise InputError(f"tile {key} is not on the map: tiles are (a, b) with 0 <= a < {a}, 0 <= b < {b}")
        out.append(by_index[key])
    return out


def _record(run: SiteRun, store: SiteStore, tile: Tile, result: dict, submitted: float) -> None:
    t0 = time.perf_counter()
    store.write_tile(tile, result)
    stats = {k: result[k] for k in ("index", "states", "read_ms", "solve_ms", "task_ms", "pid", "peak_rss_mb")}
    stats["write_ms"] = 1e3 * (time.perf_counter() - t0)
    stats["latency_ms"] = 1e3 * max(0.0, result["started"] - submitted)
    run.tiles.append(stats)


class _RayRunner:
    """Ray tasks of tiles (see the module docstring)."""

    def __init__(self, address, workers):
        self.ray = ray = require("ray", "ray")
        self._started = False
        if not ray.is_initialized():
            try:
                if address:
                    ray.init(address=address, log_to_driver=False)
                else:
                    ray.init(num_cpus=workers or (os.cpu_count() or 1), include_dashboard=False, log_to_driver=False)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                line = str(exc).strip().splitlines()[0] if str(exc).strip() else exc.__class__.__name__
                raise InputError(f"cannot start or join Ray at {address or 'a local instance'!r}: {line}") from None
            self._started = True
        self.cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))
        self._remote = ray.remote(num_cpus=1, max_retries=MAX_RETRIES)(_ray_tile).options(name="tracktrav_site_tile")

    def run(self, task, source, todo):
        """Yield (tile, result, submit time) as tasks finish, at most two per CPU in flight."""
        ray = self.ray
        task_ref, source_ref = ray.put(task), ray.put(source.for_tasks(ray))
        pending: dict = {}
        queue = iter(todo)

        def submit():
            for t in queue:
                pending[self._remote.remote(task_ref, source_ref, t)] = (t, time.time())
                if len(pending) >= 2 * self.cpus:
                    return

        submit()
        try:
            yield from self._drain(pending, submit)
        finally:  # interrupted or failed: the tiles still in flight are not wanted any more
            for ref in pending:
                ray.cancel(ref)

    def _drain(self, pending, submit):
        ray = self.ray
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                t, submitted = pending.pop(ref)
                try:
                    result = ray.get(ref)
                except ray.exceptions.RayTaskError as exc:
                    cause = getattr(exc, "cause", None)
                    if isinstance(cause, InputError):
                        raise cause from None
                    raise
                except ray.exceptions.WorkerCrashedError:
                    raise InputError(f"the Ray workers solving tile {t.key} died {MAX_RETRIES + 1} times: the "
                                     "finished tiles are saved, rerun the same command to resume") from None
                yield t, result, submitted
            submit()

    def close(self):
        if self._started and self.ray.is_initialized():
            self.ray.shutdown()
        self._started = False


def tiled_cost_map(terrain, robot, *, yaws, stride, method, options, tile, engine, address, workers, store,
                   progress, cost_scales):
    """`cost_map` by tiles: the map in memory (`CostMap`), or, with ``store``, the run's `SiteMap`."""
    if store is not None:
        return site_map(terrain, robot, store=store, yaws=yaws, stride=stride, method=method, options=options,
                        tile=tile, engine=engine, address=address, workers=workers, progress=progress,
                        cost_scales=cost_scales).open()
    with tempfile.TemporaryDirectory(prefix="tracktrav-site-") as tmp:
        run = site_map(terrain, robot, store=os.path.join(tmp, "map.zarr"), yaws=yaws, stride=stride, method=method,
                       options=options, tile=tile, engine=engine, address=address, workers=workers,
                       progress=progress, cost_scales=cost_scales)
        return run.open().read()
