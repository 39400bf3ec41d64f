"""Terrain file formats. Every reader returns a `Terrain` (or `DemLayers`); formats live only here.

DEM files: `.npz` (DESIGN.md: ``heights``, ``resolution``, ``origin``; optional extra layers
``counts`` and ``filled``), `.tif`/`.tiff` (GeoTIFF, io extra), `.png` (greyscale heightmap, io
extra). Point clouds and meshes are turned into DEMs by `import_terrain`; `load_terrain` accepts
them too (at ``resolution``, default 0.05 m, binned with the defaults).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import InputError
from ..clouds import DemLayers
from ..dem import Terrain
from .npz import read_npz, write_npz

__all__ = ["load_terrain", "save_terrain", "load_dem_layers", "import_terrain", "load_points", "save_points",
           "load_mesh", "DEM_SUFFIXES"]

DEM_SUFFIXES = (".npz", ".tif", ".tiff", ".png")
DEFAULT_RESOLUTION = 0.05


def load_dem_layers(path, *, resolution=None, height_range=None) -> DemLayers:
    """Load a DEM file with its ``counts`` and ``filled`` layers (zeros/False where the file has none;
    then counts is 1 on every known cell).

    Parameters
    ----------
    path : `.npz`, `.tif`/`.tiff` or `.png`
    resolution, height_range
        PNG heightmaps only: metres per pixel and (z_min, z_max), unless stored in the image.
    """
    path = Path(path)
    if not path.exists():
        raise InputError(f"terrain file {path} does not exist")
    if path.is_dir():
        raise InputError(f"terrain path {path} is a folder; give a DEM file (.npz, .tif, .png)")
    suffix = path.suffix.lower()
    extra: dict = {}
    if suffix == ".npz":
        terrain = read_npz(path)
        with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as data:
            extra = {k: np.asarray(data[k]) for k in ("counts", "filled") if k in data.files}
    elif suffix in (".tif", ".tiff"):
        from .geotiff import read_geotiff

        terrain, extra = read_geotiff(path)
    elif suffix == ".png":
        from .image import read_heightmap

        terrain = read_heightmap(path, height_range=height_range, resolution=resolution)
    else:
        raise InputError(f"terrain file {path}: unsupported DEM format {suffix or '(none)'}; expected one of "
                         f"{' '.join(DEM_SUFFIXES)} (or import a cloud or mesh with import_terrain)")
    known = np.isfinite(terrain.heights)
    counts = extra.get("counts")
    filled = extra.get("filled")
    if counts is None or np.shape(counts) != terrain.shape:
        counts = known.astype(np.int32)
    if filled is None or np.shape(filled) != terrain.shape:
        filled = np.zeros(terrain.shape, dtype=bool)
    counts = np.nan_to_num(np.asarray(counts, dtype=float)).astype(np.int32)
    filled = np.nan_to_num(np.asarray(filled, dtype=float)).astype(bool)
    return DemLayers(terrain, counts, filled)


def load_terrain(path, **options) -> Terrain:
    """Load a DEM from ``path`` by suffix (`.npz`, `.tif`/`.tiff`, `.png`).

    A point cloud or mesh file is imported on the fly with `import_terrain` (``options`` are its
    keyword arguments; ``resolution`` defaults to 0.05 m).
    """
    path = Path(path)
    if not path.exists():
        raise InputError(f"terrain file {path} does not exist")
    if path.is_dir():
        raise InputError(f"terrain path {path} is a folder; give a DEM file (.npz)")
    suffix = path.suffix.lower()
    if suffix == ".npz" and not options:
        from .cloud_npz import npz_is_cloud

        if not npz_is_cloud(path):
            return read_npz(path)
    if suffix in (".tif", ".tiff", ".png") or suffix == ".npz":
        from .importer import source_kind

        if source_kind(path) == "dem":
            return load_dem_layers(path, resolution=options.get("resolution"),
                                   height_range=options.get("height_range")).terrain
    from .importer import import_terrain

    options.setdefault("resolution", DEFAULT_RESOLUTION)
    return import_terrain(path, **options).terrain


def save_terrain(terrain: Terrain, path, *, layers: dict | None = None) -> None:
    """Write ``terrain`` to ``path`` by suffix (`.npz`, `.tif`/`.tiff`, `.png`).

    ``layers`` (for example ``DemLayers.layers()``: counts, filled) are stored beside the heights:
    as extra keys in `.npz`, as named extra bands in GeoTIFF; a PNG keeps the heights only.
    """
    from ..._files import atomic_output, check_output_path

    path = check_output_path(path, "terrain file")
    suffix = path.suffix.lower()
    if suffix == ".npz":
        with atomic_output(path, "terrain file") as tmp:
            write_npz(terrain, tmp, **(layers or {}))
        return
    if suffix in (".tif", ".tiff"):
        from .geotiff import write_geotiff

        with atomic_output(path, "terrain file") as tmp:
            write_geotiff(tmp, terrain, layers=layers)
        return
    if suffix == ".png":
        from .image import write_heightmap

        with atomic_output(path, "terrain file") as tmp:
            write_heightmap(tmp, terrain)
        return
    raise InputError(f"cannot write terrain to {path}: unsupported format {suffix or '(none)'}; expected one of "
                     f"{' '.join(DEM_SUFFIXES)}")


def import_terrain(source, resolution=None, **options) -> DemLayers:
    """Any terrain source to a DEM; see `terrain.io.importer.import_terrain`."""
    from .importer import import_terrain as _import

    return _import(source, resolution, **options)


def load_points(path, **options):
    """Read a point cloud file, shape (N, 3); see `terrain.io.points.load_points`."""
    from .points import load_points as _load

    return _load(path, **options)


def save_points(path, points, **options) -> None:
    """Write a point cloud file by suffix; see `terrain.io.points.save_points`."""
    from .points import save_points as _save

    _save(path, points, **options)


def load_mesh(path):
    """Read a mesh file into (vertices, faces); see `terrain.io.meshes.load_mesh`."""
    from .meshes import load_mesh as _load

    return _load(path)
