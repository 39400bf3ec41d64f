"""grid_map's own index arithmetic, written out independently of tracktrav's reader, for the ROS tests.

grid_map_core's getPositionFromIndex: the centre of buffer index (i, j) is
``position + length / 2 - resolution / 2 - resolution * ((i, j) - start) mod size`` (in the map's
axes); a column-major ``Float32MultiArray`` holds ``M[i, j]`` at ``data[j * size_x + i]``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader

from tracktrav.terrain.io.ros.types import typestore


def messages_of(path: Path) -> list:
    """Every /grid_map message, decoded by rosbags directly."""
    with AnyReader([path], default_typestore=typestore(2)) as reader:
        return [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()]


def gridmap_cells(message, layer: str):
    """(x, y, value) of every known cell of ``layer`` by grid_map's own formulas, in the header frame."""
    info = message.info
    res = info.resolution
    nx, ny = round(info.length_x / res), round(info.length_y / res)
    array = message.data[list(message.layers).index(layer)]
    assert [d.label for d in array.layout.dim] == ["column_index", "row_index"]
    data = np.asarray(array.data, dtype=np.float64)
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    values = data[j * nx + i]
    ui = (i - message.outer_start_index) % nx
    uj = (j - message.inner_start_index) % ny
    x = info.pose.position.x + info.length_x / 2 - res / 2 - res * ui
    y = info.pose.position.y + info.length_y / 2 - res / 2 - res * uj
    known = np.isfinite(values)
    return x[known], y[known], values[known], (nx, ny)


def check_dem_against_message(terrain, message, layer="elevation"):
    x, y, values, (nx, ny) = gridmap_cells(message, layer)
    assert terrain.shape == (ny, nx)
    assert terrain.resolution == message.info.resolution
    c = (x - terrain.origin[0]) / terrain.resolution
    r = (y - terrain.origin[1]) / terrain.resolution
    np.testing.assert_allclose(c, np.rint(c), atol=1e-9)
    np.testing.assert_allclose(r, np.rint(r), atol=1e-9)
    c, r = np.rint(c).astype(int), np.rint(r).astype(int)
    np.testing.assert_array_equal(terrain.heights[r, c], values)
    # which cells are known: exactly the message's known cells
    assert np.isfinite(terrain.heights).sum() == len(values)
