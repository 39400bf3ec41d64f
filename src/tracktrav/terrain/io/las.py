"""LAS / LAZ point clouds through laspy (LAZ needs the lazrs backend); both are in the io extra."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import InputError, require


def read_las(path) -> np.ndarray:
    """Read (x, y, z) of a LAS/LAZ file (scaled to metres), shape (N, 3), float64."""
    laspy = require("laspy", "io")
    path = Path(path)
    if path.stat().st_size == 0:
        raise InputError(f"{path}: empty file; expected a LAS/LAZ point cloud")
    if path.suffix.lower() == ".laz":
        require("lazrs", "io")
    try:
        las = laspy.read(str(path))
    except Exception as exc:  # laspy raises its own LaspyException, ValueError, OSError...
        raise InputError(f"{path}: not a readable LAS/LAZ file ({str(exc).splitlines()[0][:120]})") from None
    return np.column_stack([np.asarray(las.x, dtype=np.float64), np.asarray(las.y, dtype=np.float64),
                            np.asarray(las.z, dtype=np.float64)])


def write_las(path, points, *, scale: float = 1e-4) -> None:
    """Write points of shape (N, 3), metres, as LAS 1.4 (point format 6; `.laz` compressed).

    Coordinates are stored as integers of ``scale`` metres (0.1 mm by default).
    """
    laspy = require("laspy", "io")
    path = Path(path)
    if path.suffix.lower() == ".laz":
        require("lazrs", "io")
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    header = laspy.LasHeader(point_format=6, version="1.4")
    header.scales = np.array([scale] * 3)
    header.offsets = np.floor(pts.min(axis=0)) if len(pts) else np.zeros(3)
    las = laspy.LasData(header)
    las.x, las.y, las.z = pts[:, 0], pts[:, 1], pts[:, 2]
    las.write(str(path))
