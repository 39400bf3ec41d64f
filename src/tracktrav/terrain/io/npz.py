"""The terrain `.npz` format of DESIGN.md: ``heights``, ``resolution``, ``origin``."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from ...errors import InputError
from ..dem import Terrain

REQUIRED_KEYS = ("heights", "resolution", "origin")


def read_npz(path: Path) -> Terrain:
    """Read a terrain `.npz`; every problem is an `InputError` naming the file."""
    try:  # open the file here: np.load leaks its handle on a broken zip
        with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as data:
            missing = [k for k in REQUIRED_KEYS if k not in data.files]
            if missing:
                raise InputError(
                    f"{path} is not a tracktrav DEM: missing key(s) {', '.join(missing)}; "
                    f"expected keys {', '.join(REQUIRED_KEYS)} (found {', '.join(data.files) or 'none'})")
            heights = np.asarray(data["heights"])
            resolution = np.asarray(data["resolution"])
            origin = np.asarray(data["origin"])
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(f"{path} is not a readable .npz DEM ({exc})") from None
    if heights.ndim != 2:
        raise InputError(f"{path}: 'heights' must be 2D (rows, cols), got shape {heights.shape}")
    if resolution.size != 1:
        raise InputError(f"{path}: 'resolution' must be one number, got shape {resolution.shape}")
    if origin.size != 2:
        raise InputError(f"{path}: 'origin' must be two numbers (x, y), got shape {origin.shape}")
    try:
        return Terrain(heights.astype(np.float64), float(resolution.reshape(())), origin.astype(np.float64))
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None


def write_npz(terrain: Terrain, path: Path, **extra_layers: np.ndarray) -> None:
    """Write a terrain `.npz`; ``extra_layers`` (for example point counts) are stored beside it."""
    np.savez_compressed(path, heights=terrain.heights, resolution=np.float64(terrain.resolution),
                        origin=np.asarray(terrain.origin, dtype=np.float64), **extra_layers)


def read_npz_layers(path: Path) -> dict[str, np.ndarray]:
    """Every extra layer of a terrain `.npz`: the 2D arrays of the heights' shape other than ``heights``
    (``counts``, ``filled``, and layers imported from a GridMap)."""
    terrain = read_npz(path)
    with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as data:
        return {k: np.asarray(data[k]) for k in data.files
                if k not in REQUIRED_KEYS and np.shape(data[k]) == terrain.shape}
