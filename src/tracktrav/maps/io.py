"""Cost map files: `.npz` (every layer; read back by `load_costmap`), GeoTIFF bands (io extra) and
the `.zarr` site map (read here, written tile by tile by `maps.store`), one table by suffix:
`COSTMAP_FORMATS`, rows of the terrain's `Format` looked up by the same `find_format`.

The `.npz` keys: ``format`` ("tracktrav-costmap-1"), ``yaws`` (n_yaw,) rad, ``resolution`` m,
``origin`` (2,) m, ``stride``, ``method``, ``robot``, ``flipper_names``, ``cost_scales`` (G, O, A),
``reasons`` (JSON list), every per-yaw layer by name (n_yaw, rows, cols) (``z``, ``roll``, ``pitch``,
``G``, ``O``, ``A``, ``flipper_<name>``), ``valid`` and ``reason_code`` (n_yaw, rows, cols),
``fits`` (rows, cols), and the summaries over yaw (``worst_G``, ``best_yaw``, ...) (rows, cols);
a learnt map (`tracktrav predict --map`) adds per-yaw layers (``G_lo``, ``G_hi``, ``in_range``, ...).
Row i of every array runs along +y, column j along +x, as in the terrain `.npz`.

The GeoTIFF has one float32 band per summary, then one per (layer, yaw) named ``G@yaw=22.5deg``,
north up (rows flipped), NaN as nodata, and no CRS (the DEM's frame is local).
"""

from __future__ import annotations

from typing import TYPE_CHECKING
import json
import zipfile
from pathlib import Path

import numpy as np

from .._typing import PathLike
from ..errors import InputError, require
from ..terrain.io.formats import Format, find_format

if TYPE_CHECKING:  # (names of the hints only; importing them here would be circular)
    from .costmap import CostMap

FORMAT = "tracktrav-costmap-1"


def save_costmap(costmap: "CostMap", path: PathLike) -> Path:
    """Write ``costmap`` to ``path`` by suffix (`COSTMAP_FORMATS`): `.npz` or `.tif`/`.tiff` (needs
    rasterio, the io extra); the file appears whole or not at all."""
    from .._files import atomic_output

    path = Path(path)
    fmt = find_format(path, COSTMAP, "a cost map", writing=True, formats=COSTMAP_FORMATS,
                      hint=" (a .zarr site map is written tile by tile: cost_map(..., store=path))")
    if fmt.extra is not None:
        require("rasterio", fmt.extra)  # before the temporary file
    with atomic_output(path, "cost map") as tmp:  # never overwrite the previous map in place
        fmt.write(tmp, costmap)
    return path


def write_npz(path: Path, costmap) -> None:
    """Write every layer, the geometry and the summaries to a compressed `.npz`."""
    arrays = {
        "format": np.asarray(FORMAT), "yaws": costmap.yaws, "resolution": np.float64(costmap.resolution),
        "origin": costmap.origin, "stride": np.int64(costmap.stride), "method": np.asarray(costmap.method),
        "robot": np.asarray(costmap.robot), "flipper_names": np.asarray(costmap.flipper_names, dtype=str),
        "cost_scales": np.asarray(costmap.cost_scales.as_tuple()), "reasons": np.asarray(json.dumps(costmap.reasons)),
        "valid": costmap.rest, "reason_code": costmap.reason_code, "fits": costmap.fits,
    }
    arrays.update(costmap.layers)
    arrays.update(costmap.summary)
    with open(path, "wb") as f:
        np.savez_compressed(f, **arrays)


def load_costmap(path: PathLike, rows: tuple[int, int] | None = None,
                 cols: tuple[int, int] | None = None) -> "CostMap":
    """Read a cost map by suffix (`COSTMAP_FORMATS`): a `.npz` written by `save_costmap` (whole), or
    map rows [r0, r1) x columns [c0, c1) of a `.zarr` site map (`maps.store.SiteMap.read`);
    problems are `InputError` naming the file."""
    path = Path(path)
    fmt = find_format(path, COSTMAP, "cost map file", formats=COSTMAP_FORMATS)
    return fmt.read(path, rows=rows, cols=cols)


def read_npz(path: Path, rows=None, cols=None) -> "CostMap":
    """The `CostMap` of a `.npz` written by `write_npz` (read whole: ``rows`` and ``cols`` are refused)."""
    from .costmap import CostMap, layer_names

    if rows is not None or cols is not None:
        raise InputError("rows= and cols= read a window of a .zarr site map; a .npz map is read whole")
    if not path.exists():
        raise InputError(f"cost map file {path} does not exist")
    if not path.is_file():
        raise InputError(f"cost map file {path} is a folder, not a file")
    try:
        with np.load(path, allow_pickle=False) as data:
            if "format" not in data.files or str(data["format"]) != FORMAT:
                raise InputError(f"{path} is not a tracktrav cost map (expected key format = {FORMAT!r})")
            flippers = tuple(str(n) for n in data["flipper_names"])
            names = layer_names(flippers)
            missing = [n for n in names + ("valid", "reason_code", "fits") if n not in data.files]
            if missing:
                raise InputError(f"{path}: cost map is missing key(s) {', '.join(missing)}")
            # further per-yaw layers (the band of a learnt map, `tracktrav predict --map`) come back too
            shape = data["valid"].shape
            names += tuple(n for n in data.files if n not in names and n not in ("valid", "reason_code")
                           and data[n].shape == shape and data[n].dtype.kind == "f")
            return CostMap(yaws=data["yaws"], resolution=float(data["resolution"]), origin=data["origin"],
                           stride=int(data["stride"]), method=str(data["method"]), robot=str(data["robot"]),
                           flipper_names=flippers, layers={n: np.array(data[n], dtype=float) for n in names},
                           rest=data["valid"].astype(bool), reason_code=data["reason_code"].astype(np.int16),
                           reasons=tuple(json.loads(str(data["reasons"]))), fits=data["fits"].astype(bool),
                           cost_scales=tuple(float(v) for v in data["cost_scales"]))
    except (zipfile.BadZipFile, ValueError, KeyError, OSError, EOFError) as exc:
        if isinstance(exc, InputError):
            raise
        from .._checks import npz_failure_reason

        raise InputError(f"{path} is not a readable cost map .npz ({npz_failure_reason(path, exc)})") from None


def geotiff_bands(costmap) -> list[tuple[str, np.ndarray]]:
    """(name, (rows, cols) array) of every GeoTIFF band, in band order."""
    bands = [(name, values) for name, values in costmap.summary.items()]
    for name in costmap.layer_names + ("valid",):
        values = costmap[name]
        for k, yaw in enumerate(costmap.yaws):
            bands.append((f"{name}@yaw={np.degrees(yaw):g}deg", values[k]))
    return bands


def write_geotiff(path: Path, costmap) -> None:
    """Write the summaries and per-yaw layers as float32 bands of one GeoTIFF (needs rasterio)."""
    rasterio = require("rasterio", "io")

    rows, cols = costmap.shape
    res = costmap.resolution
    west = costmap.origin[0] - res / 2
    north = costmap.origin[1] + (rows - 1) * res + res / 2
    bands = geotiff_bands(costmap)
    profile = dict(driver="GTiff", width=cols, height=rows, count=len(bands), dtype="float32",
                   transform=rasterio.Affine(res, 0.0, west, 0.0, -res, north), nodata=float("nan"), compress="deflate")
    with rasterio.open(path, "w", **profile) as dst:
        for i, (name, values) in enumerate(bands, start=1):
            dst.write(np.asarray(values, dtype=np.float32)[::-1], i)
            dst.set_band_description(i, name)
        dst.update_tags(method=costmap.method, robot=costmap.robot, stride=str(costmap.stride),
                        yaws_deg=",".join(f"{np.degrees(y):g}" for y in costmap.yaws),
                        cost_scales=",".join(f"{v:g}" for v in costmap.cost_scales.as_tuple()))


def read_site_map(path: Path, rows=None, cols=None) -> "CostMap":
    """A window (all of it by default) of a `.zarr` site map as a `CostMap` (`maps.store.SiteMap.read`)."""
    from .store import SiteMap

    return SiteMap(path).read(rows, cols)


#: the kind of the cost map rows of `Format` (the terrain's table has dem, cloud, mesh, scene)
COSTMAP = "cost map"
#: a site map: a folder written tile by tile (`cost_map(..., store=)`), read lazily by window
SITE_MAP = Format("site map (zarr)", COSTMAP, (".zarr",), read_site_map)
#: the cost map formats by suffix, for `CostMap.save`/`load`, `save_costmap`/`load_costmap` and the CLI's
#: outputs: the `.npz` holds every layer; the GeoTIFF's bands are a view (summaries and per-yaw layers)
COSTMAP_FORMATS = (
    Format("cost map NPZ", COSTMAP, (".npz",), read_npz, write_npz),
    Format("cost map GeoTIFF", COSTMAP, (".tif", ".tiff"), None, write_geotiff, extra="io", complete=False),
    SITE_MAP,
)


def map_output_format(path: PathLike, what: str = "output", *, whole: bool = False) -> Format:
    """The format of a map run's output ``path``: one that holds every layer (`.npz`, or with
    ``whole`` False a `.zarr` site map, which the run writes tile by tile); `InputError` naming the
    ones that would do otherwise."""
    if whole:
        return find_format(path, COSTMAP, what, writing=True, formats=COSTMAP_FORMATS,
                           accept=lambda f: f.complete)
    return find_format(path, COSTMAP, what, formats=COSTMAP_FORMATS, accept=lambda f: f.complete,
                       hint=" (OUT.tif and the PNGs are written beside a .npz)")
