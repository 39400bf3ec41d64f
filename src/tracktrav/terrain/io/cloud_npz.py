"""Point clouds in `.npz`: a structured array with fields x, y, z (as monoforce stores lidar scans,
key ``cloud``), or a plain (N, 3) float array."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from ...errors import InputError

CLOUD_KEYS = ("cloud", "points", "xyz")


def npz_is_cloud(path) -> bool:
    """Whether an `.npz` holds a point cloud (one of `CLOUD_KEYS`) rather than a DEM."""
    try:  # open the file here: np.load leaks its handle on a broken zip
        with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as data:
            return "heights" not in data.files and any(k in data.files for k in CLOUD_KEYS)
    except (zipfile.BadZipFile, ValueError, OSError, EOFError):
        return False


def read_npz_cloud(path) -> np.ndarray:
    """Read (x, y, z) of an `.npz` cloud, shape (N, 3), float64 metres (no-return rows kept)."""
    path = Path(path)
    try:
        with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as data:
            key = next((k for k in CLOUD_KEYS if k in data.files), None)
            if key is None:
                raise InputError(f"{path}: no point cloud in this .npz: expected a key among "
                                 f"{', '.join(CLOUD_KEYS)}, found {', '.join(data.files) or 'none'}")
            arr = data[key]
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(f"{path}: not a readable .npz point cloud ({exc})") from None
    if arr.dtype.names:
        missing = [a for a in "xyz" if a not in arr.dtype.names]
        if missing:
            raise InputError(f"{path}: structured array {key!r} lacks field(s) {', '.join(missing)} "
                             f"(fields: {', '.join(arr.dtype.names)})")
        return np.column_stack([np.asarray(arr[a], dtype=np.float64).reshape(-1) for a in "xyz"])
    if arr.ndim != 2 or arr.shape[1] < 3 or not np.issubdtype(arr.dtype, np.number):
        raise InputError(f"{path}: {key!r} must be a structured array with x, y, z or a numeric (N, 3) array, "
                         f"got {arr.dtype} of shape {arr.shape}")
    return np.asarray(arr[:, :3], dtype=np.float64)


def write_npz_cloud(path, points) -> None:
    """Write points of shape (N, 3) as a structured array ``cloud`` with float32 x, y, z."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    cloud = np.empty(len(pts), dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4")])
    cloud["x"], cloud["y"], cloud["z"] = pts.T
    np.savez_compressed(path, cloud=cloud)
