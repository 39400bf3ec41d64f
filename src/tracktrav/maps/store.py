"""A site map on disk: a zarr store with one chunked array per layer, one chunk per tile.

Layout of ``OUT.zarr`` (zarr format 3, readable by any zarr 3 reader; no pickle):

* every per-yaw layer of `CostMap` (``z``, ``roll``, ``pitch``, ``G``, ``O``, ``A``,
  ``flipper_<name>``), float64 (n_yaw, rows, cols), NaN until solved, chunks (n_yaw, tile, tile);
* ``valid`` bool and ``reason_code`` int16 (n_yaw, rows, cols), same chunks; ``reason_code``
  indexes the JSON list in the group attribute ``reasons`` (0 = valid);
* ``fits`` bool and the summaries over yaw (``worst_G``, ``best_yaw``, ...; see `aggregate`)
  (rows, cols), chunks (tile, tile);
* ``tiles_done`` int32 (tile rows, tile columns), one chunk per tile: how many times the tile was
  written (1 when complete: 0 = missing, 2 = solved twice);
* group attributes: ``format``, the map's geometry, ``fingerprint`` (what makes two runs the same).

zarr writes each chunk to a temporary file and renames it, so a tile is recorded by writing its
chunks, then its ``tiles_done`` chunk: a driver killed at any point leaves every tile either
recorded whole or missing.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np

from .._typing import PathLike
from ..errors import InputError, require
from .costmap import REASON_NO_FIT, REASON_VALID, CostMap, YawLayers, aggregate
from .scoring import CostScales

FORMAT = "tracktrav-sitemap-1"
SUMMARIES = ("worst_G", "worst_O", "worst_A", "worst_C", "best_C", "best_yaw", "valid_fraction",
             "unstable_fraction")


def _zarr():
    return require("zarr", "site")


def is_store(path: PathLike) -> bool:
    """Whether ``path`` names a site-map store (a ``.zarr`` folder or name: `maps.io.SITE_MAP`)."""
    from .io import SITE_MAP

    return Path(path).suffix.lower() in SITE_MAP.suffixes


def _read_attrs(path: Path) -> dict:
    try:
        meta = json.loads((path / "zarr.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        raise InputError(f"{path} is not a tracktrav site map (no readable zarr.json); delete it or choose "
                         "another output") from None
    attrs = meta.get("attributes", {})
    if attrs.get("format") != FORMAT:
        raise InputError(f"{path} is not a tracktrav site map (format {attrs.get('format')!r}, expected "
                         f"{FORMAT!r}); delete it or choose another output")
    return attrs


class SiteStore:
    """The store of one map run (the driver's writer). Open with `SiteStore.open_for_run`."""

    def __init__(self, path: Path, group, attrs: dict):
        self.path, self.group, self.attrs = path, group, attrs
        self.reasons = list(attrs["reasons"])
        self._reason_index = {r: i for i, r in enumerate(self.reasons)}
        self.yaws = np.asarray(attrs["yaws"], dtype=float)
        self.cost_scales = CostScales(*attrs["cost_scales"])

    @classmethod
    def open_for_run(cls, path: PathLike, meta: dict, fingerprint: dict, restart: bool = False) -> "SiteStore":
        """Create the store, or reopen the one an earlier run of the same map left (to resume).

        Parameters
        ----------
        meta : the map's geometry: ``shape``, ``yaws``, ``tile``, ``layout``, ``layers``, ``resolution``,
            ``origin``, ``stride``, ``method``, ``robot``, ``flipper_names``, ``cost_scales``.
        fingerprint : {item: str} of the run's inputs (`checkpoint.run_fingerprint` items).
        restart : delete an existing store first.

        Raises
        ------
        InputError
            If ``path`` exists and is not a site map, holds a map of another shape, or was made with
            other inputs (each naming the fix).
        """
        zarr = _zarr()
        path = Path(path)
        if path.exists():
            attrs = _read_attrs(path)
            if restart:
                shutil.rmtree(path)
            else:
                mine = (tuple(meta["shape"]), len(meta["yaws"]), int(meta["tile"]))
                theirs = (tuple(attrs["shape"]), len(attrs["yaws"]), int(attrs["tile"]))
                if mine != theirs:
                    raise InputError(
                        f"output store {path} holds a map of {theirs[0][0]} x {theirs[0][1]} cells x {theirs[1]} yaws "
                        f"in tiles of {theirs[2]}; this run makes {mine[0][0]} x {mine[0][1]} x {mine[1]} in tiles "
                        f"of {mine[2]}: delete it, choose another output, or pass --restart")
                saved = attrs.get("fingerprint", {})
                diffs = [f"{k} {saved.get(k, '(none)')} there, {v} now" for k, v in fingerprint.items()
                         if saved.get(k) != v]
                if diffs:
                    raise InputError(f"output store {path} was made with different inputs ({'; '.join(diffs)}): "
                                     "rerun with the same inputs to resume, or pass --restart to start over")
                return cls(path, zarr.open_group(path, mode="r+"), attrs)
        if not path.parent.is_dir():
            raise InputError(f"output folder {path.parent} does not exist")
        attrs = dict(meta, format=FORMAT, fingerprint=fingerprint, reasons=[REASON_VALID, REASON_NO_FIT])
        # built beside, then renamed into place: a run killed while creating it leaves no half store
        for stale in path.parent.glob(f".{path.name}.creating-*"):  # left by a run killed while creating
            shutil.rmtree(stale, ignore_errors=True)
        tmp = path.with_name(f".{path.name}.creating-{os.getpid()}")
        group = zarr.open_group(tmp, mode="w")
        n_yaw, (rows, cols), tile = len(meta["yaws"]), meta["shape"], int(meta["tile"])
        cube, plane = (n_yaw, rows, cols), (rows, cols)
        chunks3, chunks2 = (n_yaw, tile, tile), (tile, tile)
        for name in meta["layers"]:
            group.create_array(name, shape=cube, chunks=chunks3, dtype="f8", fill_value=np.nan)
        group.create_array("valid", shape=cube, chunks=chunks3, dtype="bool", fill_value=False)
        group.create_array("reason_code", shape=cube, chunks=chunks3, dtype="i2", fill_value=1)
        group.create_array("fits", shape=plane, chunks=chunks2, dtype="bool", fill_value=False)
        for name in SUMMARIES:
            group.create_array(name, shape=plane, chunks=chunks2, dtype="f8", fill_value=np.nan)
        group.create_array("tiles_done", shape=tuple(meta["layout"]), chunks=(1, 1), dtype="i4", fill_value=0)
        group.attrs.update(attrs)
        os.replace(tmp, path)
        return cls(path, zarr.open_group(path, mode="r+"), attrs)

    def done(self) -> np.ndarray:
        """(tile rows, tile columns) int: times each tile was written (0 = still to solve)."""
        return np.asarray(self.group["tiles_done"][...])

    def write_tile(self, tile, result: dict) -> None:
        """Write one solved tile (its chunks, then its record); see the module docstring."""
        codes = np.asarray(result["reason_code"])
        remap = np.zeros(len(result["reasons"]), np.int16)
        added = False
        for i, text in enumerate(result["reasons"]):
            if text not in self._reason_index:
                self._reason_index[text] = len(self.reasons)
                self.reasons.append(text)
                added = True
            remap[i] = self._reason_index[text]
        if added:  # before the chunks that use them (an attribute update is one atomic file write)
            self.group.attrs["reasons"] = list(self.reasons)
        (r0, r1), (c0, c1) = tile.rows, tile.cols
        layers = result["layers"]
        for name, values in layers.items():
            self.group[name][:, r0:r1, c0:c1] = values
        self.group["valid"][:, r0:r1, c0:c1] = result["valid"]
        self.group["reason_code"][:, r0:r1, c0:c1] = remap[codes]
        self.group["fits"][r0:r1, c0:c1] = result["fits"]
        summary = aggregate(layers, result["valid"], self.yaws, self.cost_scales)
        for name in SUMMARIES:
            self.group[name][r0:r1, c0:c1] = summary[name]
        a, b = tile.index
        done = self.group["tiles_done"]
        done[a, b] = int(done[a, b]) + 1


class SiteMap(YawLayers):
    """A site map on disk, read lazily: `read` loads a window of cells as a `CostMap`.

    Attributes
    ----------
    shape : (rows, cols). yaws : (n_yaw,) rad. resolution : m. origin : (2,) m. stride, method,
    robot, flipper_names, cost_scales, tile : as `CostMap`, and the tile side in map cells.
    """

    def __init__(self, path: PathLike):
        path = Path(path)
        if not path.is_dir():
            raise InputError(f"site map {path} does not exist (expected a .zarr folder written by tracktrav map)")
        self.path = path
        self.attrs = _read_attrs(path)
        self.group = _zarr().open_group(path, mode="r")
        a = self.attrs
        self.shape = tuple(a["shape"])
        self.yaws = np.asarray(a["yaws"], dtype=float)
        self.resolution = float(a["resolution"])
        self.origin = np.asarray(a["origin"], dtype=float)
        self.stride, self.method, self.robot = int(a["stride"]), str(a["method"]), str(a["robot"])
        self.flipper_names = tuple(a["flipper_names"])
        self.cost_scales = CostScales(*a["cost_scales"])
        self.tile = int(a["tile"])
        self.reasons = tuple(a["reasons"])

    @property
    def tiles_done(self) -> np.ndarray:
        """(tile rows, tile columns) int: times each tile was written."""
        return np.asarray(self.group["tiles_done"][...])

    def _span(self, span, n, what):
        if span is None:
            return 0, n
        lo, hi = (int(v) for v in span)
        if not 0 <= lo < hi <= n:
            raise InputError(f"{what} window ({lo}, {hi}) must satisfy 0 <= start < stop <= {n}")
        return lo, hi

    def read(self, rows=None, cols=None) -> CostMap:
        """Map rows [r0, r1) x columns [c0, c1) (default: all) as a `CostMap` whose origin is the window's.

        Only the chunks of the window are read; the summaries are the map's own (they are per cell).
        """
        from .._checks import check_memory

        (r0, r1), (c0, c1) = self._span(rows, self.shape[0], "row"), self._span(cols, self.shape[1], "column")
        n = self.n_yaw * (r1 - r0) * (c1 - c0)
        check_memory(n * (len(self.layer_names) + 4) * 8 * 2, f"a {r1 - r0} x {c1 - c0} window x {self.n_yaw} yaws",
                     "read a smaller window (rows=, cols=)")
        g = self.group
        layers = {name: np.asarray(g[name][:, r0:r1, c0:c1]) for name in self.layer_names}
        return CostMap(yaws=self.yaws, resolution=self.resolution,
                       origin=self.origin + self.resolution * np.array([c0, r0], dtype=float), stride=self.stride,
                       method=self.method, robot=self.robot, flipper_names=self.flipper_names, layers=layers,
                       rest=np.asarray(g["valid"][:, r0:r1, c0:c1]),
                       reason_code=np.asarray(g["reason_code"][:, r0:r1, c0:c1]), reasons=self.reasons,
                       fits=np.asarray(g["fits"][r0:r1, c0:c1]), cost_scales=self.cost_scales)

    def summary(self, name: str, step: int = 1) -> np.ndarray:
        """A summary over yaw (``worst_C``, ...) every ``step`` cells, (ceil(rows / step), ceil(cols / step))."""
        if name not in SUMMARIES:
            raise InputError(f"site map has no summary {name!r}; known: {', '.join(SUMMARIES)}")
        step = max(1, int(step))
        return np.asarray(self.group[name][::step, ::step])

    def overview(self, max_cells: int = 1024) -> CostMap:
        """A `CostMap` of every ``step``-th cell (nearest, no averaging), at most ``max_cells`` a side."""
        rows, cols = self.shape
        step = max(1, -(-max(rows, cols) // int(max_cells)))
        g = self.group
        sel = (slice(None), slice(None, None, step), slice(None, None, step))
        layers = {name: np.asarray(g[name][sel]) for name in self.layer_names}
        return CostMap(yaws=self.yaws, resolution=self.resolution * step, origin=self.origin,
                       stride=self.stride * step, method=self.method, robot=self.robot,
                       flipper_names=self.flipper_names, layers=layers, rest=np.asarray(g["valid"][sel]),
                       reason_code=np.asarray(g["reason_code"][sel]), reasons=self.reasons,
                       fits=np.asarray(g["fits"][sel[1:]]), cost_scales=self.cost_scales)


def open_site_map(path: PathLike) -> SiteMap:
    """Open a site map store for lazy reading (`SiteMap.read` for a window)."""
    return SiteMap(path)
