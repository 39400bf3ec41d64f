"""Read and write point clouds by suffix; drop no-return points.

Suffixes: `.pcd` (PCD v0.7 ascii/binary), `.ply` (ascii/binary; a PLY with faces is a mesh),
`.las`/`.laz`, `.xyz`/`.txt`/`.csv`/`.pts` (text), `.npz` (structured array ``cloud``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import InputError
from .cloud_npz import read_npz_cloud, write_npz_cloud
from .las import read_las, write_las
from .pcd import read_pcd, write_pcd
from .ply import read_ply, write_ply
from .text import read_text_points, write_text_points

CLOUD_SUFFIXES = (".pcd", ".ply", ".las", ".laz", ".xyz", ".txt", ".csv", ".pts", ".npz")


def no_return_mask(points) -> np.ndarray:
    """True for rows that are not real returns: all three coordinates NaN, or exactly (0, 0, 0)
    (lidar drivers write both for beams that saw nothing). Shape (N,)."""
    pts = np.asarray(points, dtype=np.float64)
    return np.isnan(pts).all(axis=1) | (pts == 0).all(axis=1)


def check_cloud_values(points, path) -> None:
    """Raise `InputError` for rows that are neither a return nor a no-return: some coordinates NaN
    and others not, or any coordinate +/-inf."""
    pts = np.asarray(points, dtype=np.float64)
    nan = np.isnan(pts)
    bad = (nan.any(axis=1) & ~nan.all(axis=1)) | np.isinf(pts).any(axis=1)
    if bad.any():
        raise InputError(f"{path}: {int(bad.sum())} point(s) have NaN in some coordinates only, or inf (first at "
                         f"point {int(np.argmax(bad))}); a no-return point must be NaN (or 0) in x, y and z")


def load_points(path, *, drop_no_return: bool = True) -> np.ndarray:
    """Read a point cloud file, shape (N, 3), float64 metres, in the file's own frame.

    Parameters
    ----------
    path : str or Path
    drop_no_return : bool
        Drop all-NaN and all-zero rows (no return), as organised lidar clouds keep them. Rows with
        NaN in only some coordinates, or with inf, are malformed: `InputError`.

    Raises
    ------
    InputError
        If the file is missing, its format unknown or malformed, or no point is left.
    """
    path = Path(path)
    if not path.exists():
        raise InputError(f"point cloud file {path} does not exist")
    if path.is_dir():
        raise InputError(f"point cloud path {path} is a folder; give a file")
    suffix = path.suffix.lower()
    readers = {".pcd": read_pcd, ".ply": read_ply, ".las": read_las, ".laz": read_las, ".npz": read_npz_cloud}
    reader = readers.get(suffix, read_text_points if suffix in (".xyz", ".txt", ".csv", ".pts") else None)
    if reader is None:
        raise InputError(f"point cloud file {path}: unknown format {suffix or '(none)'}; expected one of "
                         f"{' '.join(CLOUD_SUFFIXES)}")
    points = reader(path)
    check_cloud_values(points, path)
    if drop_no_return:
        points = points[~no_return_mask(points)]
    if len(points) == 0:
        raise InputError(f"{path}: the point cloud has no valid points (all NaN/zero, or none at all)")
    return points


def save_points(path, points, *, binary: bool = True) -> None:
    """Write points of shape (N, 3), metres, by suffix (see `CLOUD_SUFFIXES`)."""
    from ..._files import atomic_output

    path = Path(path)
    suffix = path.suffix.lower()
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    writers = {".pcd": lambda p: write_pcd(p, pts, binary=binary), ".ply": lambda p: write_ply(p, pts, binary=binary),
               ".las": lambda p: write_las(p, pts), ".laz": lambda p: write_las(p, pts),
               ".npz": lambda p: write_npz_cloud(p, pts)}
    for text_suffix in (".xyz", ".txt", ".csv", ".pts"):
        writers[text_suffix] = lambda p: write_text_points(p, pts)
    if suffix not in writers:
        raise InputError(f"cannot write a point cloud to {path}: unknown format {suffix or '(none)'}; expected one "
                         f"of {' '.join(CLOUD_SUFFIXES)}")
    with atomic_output(path, "point cloud file") as tmp:
        writers[suffix](tmp)
