"""Occupancy grids as navigation stacks read them: `nav_msgs/OccupancyGrid` and the map server's
``.pgm`` + ``.yaml`` pair.

Values are int8: 0 (free) to 100 (lethal), -1 unknown. ``OccupancyGrid.data`` is row-major with
row 0 at the lowest y and ``info.origin`` the pose of the lower-left *corner* of cell (0, 0), the
same orientation as a tracktrav DEM. The image has row 0 at the top (highest y); it is written in
the map server's ``mode: raw`` (ROS 1 map_server and Nav2's nav2_map_server both read it): the
pixel value is the occupancy, 0-100, and 255 is unknown, so what the server publishes equals the
grid written to the bag.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ....errors import InputError
from .gridmap import header_message
from .types import OCCUPANCY_GRID

UNKNOWN_PIXEL = 255


def check_occupancy(values) -> np.ndarray:
    """``values`` as an int8 (rows, cols) array of -1 or 0..100, or an `InputError`."""
    occ = np.asarray(values)
    if occ.ndim != 2:
        raise InputError(f"an occupancy grid must be 2D (rows, cols), got shape {occ.shape}")
    bad = ~((occ == -1) | ((occ >= 0) & (occ <= 100)))
    if bad.any():
        raise InputError(f"occupancy values must be -1 (unknown) or 0..100, got {occ[bad].ravel()[0]!r}")
    return occ.astype(np.int8)


def occupancy_message(store, ros: int, values, resolution: float, origin, *, frame_id: str = "map",
                      stamp: float = 0.0):
    """A ``nav_msgs/msg/OccupancyGrid`` (rosbags object of ``store``).

    Parameters
    ----------
    values : array_like of shape (rows, cols), int: -1 or 0..100; row along +y, column along +x.
    resolution : float, metres. origin : (x, y) of the centre of cell (0, 0), metres.
    """
    occ = check_occupancy(values)
    rows, cols = occ.shape
    T = store.types
    header = header_message(store, ros, frame_id, stamp)
    corner = np.asarray(origin, dtype=float) - resolution / 2
    pose = T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=float(corner[0]), y=float(corner[1]), z=0.0),
        orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
    info = T["nav_msgs/msg/MapMetaData"](map_load_time=header.stamp, resolution=float(resolution), width=cols,
                                         height=rows, origin=pose)
    return T[OCCUPANCY_GRID](header=header, info=info, data=np.ascontiguousarray(occ).ravel())


def write_map_server(path, values, resolution: float, origin) -> tuple[Path, Path]:
    """Write ``values`` as a map server pair: ``path`` (``.yaml``) and the ``.pgm`` beside it.

    Parameters
    ----------
    path : the YAML file to write (its image is the same name with ``.pgm``).
    values : array_like of shape (rows, cols): -1 or 0..100, row along +y.
    resolution : metres. origin : (x, y) of the centre of cell (0, 0), metres.

    Returns
    -------
    (yaml path, pgm path)
    """
    path = Path(path)
    if path.suffix.lower() not in (".yaml", ".yml"):
        raise InputError(f"the map server file must end in .yaml, got {path.name!r}")
    if not path.parent.is_dir():
        raise InputError(f"output folder {path.parent} does not exist")
    occ = check_occupancy(values)
    rows, cols = occ.shape
    pixels = np.where(occ < 0, UNKNOWN_PIXEL, occ).astype(np.uint8)[::-1]  # image row 0 = top = highest y
    pgm = path.with_suffix(".pgm")
    corner = np.asarray(origin, dtype=float) - resolution / 2
    text = (f"image: {pgm.name}\n"
            f"mode: raw\n"
            f"resolution: {float(resolution)!r}\n"
            f"origin: [{float(corner[0])!r}, {float(corner[1])!r}, 0.0]\n"
            "negate: 0\n"
            "occupied_thresh: 0.65\n"
            "free_thresh: 0.25\n")
    header = f"P5\n# tracktrav occupancy, mode raw: 0-100 occupancy, {UNKNOWN_PIXEL} unknown\n{cols} {rows}\n255\n"
    tmp_pgm, tmp_yaml = pgm.with_name(f".{pgm.name}.tmp"), path.with_name(f".{path.name}.tmp")
    try:
        tmp_pgm.write_bytes(header.encode("ascii") + pixels.tobytes())
        tmp_yaml.write_text(text)
        os.replace(tmp_pgm, pgm)
        os.replace(tmp_yaml, path)
    finally:
        for p in (tmp_pgm, tmp_yaml):
            p.unlink(missing_ok=True)
    return path, pgm
