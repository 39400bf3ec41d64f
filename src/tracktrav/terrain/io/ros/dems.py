"""DEMs and point clouds in and out of bags: the calls `terrain import`/`export`/`show` make."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ....errors import InputError
from ...clouds import DemLayers
from ...dem import Terrain
from .bags import BagMessage, OutMessage, read_message, write_bag, output_ros
from .gridmap import GridMapLayers, gridmap_message, layers_from_gridmap
from .pointcloud2 import points_from_pointcloud2
from .types import GRIDMAP, POINTCLOUD2, typestore

#: keys of a terrain `.npz` that are not free for extra layers
RESERVED_KEYS = ("heights", "resolution", "origin", "counts", "filled")
DEFAULT_TOPIC = "/grid_map"
DEFAULT_LAYER = "elevation"


@dataclass(frozen=True, eq=False)
class BagDem:
    """A DEM read from a GridMap message.

    Attributes
    ----------
    dem : `DemLayers` (counts 1 on known cells, nothing filled).
    extra : {name: ndarray (rows, cols)}: the message's other layers, keyed as a terrain `.npz`
        stores them (a name that clashes with a reserved key gets a ``layer_`` prefix).
    gridmap : the decoded `GridMapLayers`. source : the `BagMessage` it came from. layer : the height layer.
    """

    dem: DemLayers
    extra: dict
    gridmap: GridMapLayers
    source: BagMessage
    layer: str


def extra_layer_key(name: str) -> str:
    return f"layer_{name}" if name in RESERVED_KEYS else name


def read_bag_message(path, topic: str, *, stamp=None, index=None) -> BagMessage:
    """The GridMap or PointCloud2 message of ``topic`` picked by ``stamp`` or ``index`` (default: last)."""
    return read_message(path, topic, (GRIDMAP, POINTCLOUD2), stamp=stamp, index=index)


def dem_from_gridmap(picked: BagMessage, layer: str = DEFAULT_LAYER) -> BagDem:
    """The DEM of ``layer`` in a picked GridMap message, with its other layers beside it."""
    if picked.msgtype != GRIDMAP:
        raise InputError(f"topic {picked.topic} holds {picked.msgtype} messages, not {GRIDMAP}")
    try:
        grid = layers_from_gridmap(picked.message)
    except InputError as exc:
        raise InputError(f"{picked.topic} message {picked.index}: {exc}") from None
    if layer not in grid.layers:
        raise InputError(f"{picked.topic}: the GridMap has no layer {layer!r}; its layers: {', '.join(grid.layers)} "
                         "(choose one with --layer)")
    if not np.isfinite(grid.layers[layer]).any():
        raise InputError(f"{picked.topic} message {picked.index}: layer {layer!r} is unknown (NaN) everywhere")
    terrain = grid.terrain(layer)
    # layers named counts/filled (a tracktrav DEM written to a bag) are the DEM's own again
    counts = grid.layers.get("counts")
    counts = np.isfinite(terrain.heights).astype(np.int32) if counts is None or layer == "counts" \
        else np.nan_to_num(counts).astype(np.int32)
    filled = grid.layers.get("filled")
    filled = np.zeros(terrain.shape, bool) if filled is None or layer == "filled" else np.nan_to_num(filled) > 0.5
    dem = DemLayers(terrain, counts, filled)
    extra = {extra_layer_key(n): v for n, v in grid.layers.items() if n not in (layer, "counts", "filled")}
    return BagDem(dem, extra, grid, picked, layer)


def points_from_bag_message(picked: BagMessage) -> np.ndarray:
    """The (N, 3) finite points of a picked PointCloud2 message, metres, in its frame."""
    if picked.msgtype != POINTCLOUD2:
        raise InputError(f"topic {picked.topic} holds {picked.msgtype} messages, not {POINTCLOUD2}")
    try:
        return points_from_pointcloud2(picked.message)
    except InputError as exc:
        raise InputError(f"{picked.topic} message {picked.index}: {exc}") from None


def write_dem_bag(path, terrain: Terrain, layers: dict | None = None, *, topic: str = DEFAULT_TOPIC,
                  layer: str = DEFAULT_LAYER, frame_id: str = "map", stamp: float = 0.0, ros: int | None = None):
    """Write a DEM as one GridMap message: ``layer`` (the heights) and ``layers`` beside it.

    Parameters
    ----------
    path : ``.bag`` (ROS 1), ``.mcap`` or a folder name (ROS 2). terrain : `Terrain`.
    layers : {name: ndarray (rows, cols)}, optional: more layers (booleans become 0/1).
    topic, layer, frame_id, stamp (seconds), ros (1 or 2, checked against the name).
    """
    ros = output_ros(path, ros)
    grid = {layer: terrain.heights}
    for name, values in (layers or {}).items():
        values = np.asarray(values, dtype=float)
        if values.shape != terrain.shape:
            raise InputError(f"layer {name!r} has shape {values.shape}; the DEM is {terrain.shape}")
        if name == layer:
            raise InputError(f"a layer is named {name!r}, like the height layer: rename one of them")
        grid[name] = values
    store = typestore(ros)
    message = gridmap_message(store, ros, grid, terrain.resolution, terrain.origin, frame_id=frame_id,
                              stamp=stamp, basic_layers=(layer,))
    return write_bag(path, [OutMessage(topic, GRIDMAP, message, int(round(stamp * 1e9)))], ros)
