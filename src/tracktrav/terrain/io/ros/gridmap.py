"""grid_map_msgs/GridMap <-> DEM-oriented layers, honouring every convention of the message.

grid_map stores each layer as an Eigen matrix ``M[i, j]`` of size (n_x, n_y) = (length_x,
length_y) / resolution, where index i runs along the map's x axis and j along its y axis, and
index (0, 0) is the cell at the map's +x/+y corner: indices grow towards -x/-y. The matrix is a
circular buffer: the stored index b corresponds to the unwrapped index (b - start) mod n, with
``outer_start_index`` the start along i and ``inner_start_index`` along j. The centre of the
unwrapped cell (i, j), in the map's own axes, is::

    x = length_x / 2 - resolution / 2 - i * resolution
    y = length_y / 2 - resolution / 2 - j * resolution

relative to ``info.pose`` (the map centre, in ``header.frame_id``). Each layer travels as a
``std_msgs/Float32MultiArray`` whose layout says its storage order: ``column_index`` first is
Eigen's column-major order (what grid_map writes), ``row_index`` first is row-major. NaN is an
unknown cell.

A tracktrav DEM has row r along +y and column c along +x with cell (0, 0) at the lowest x and y,
so ``heights = unwrapped[::-1, ::-1].T``. A map pose rotated about z by a multiple of 90 degrees
is turned into the frame's axes exactly; any other yaw is resampled (nearest cell centre, values
copied, never blended) onto an axis-aligned grid of the same resolution. A map tilted in roll or
pitch is not a height map of its frame and is refused.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ....errors import InputError
from ...dem import Terrain
from .types import GRIDMAP

COLUMN_INDEX = "column_index"
ROW_INDEX = "row_index"
#: largest roll/pitch of the map pose (rad) still taken as level
LEVEL_TOLERANCE = 1e-6
#: largest distance of the yaw from a multiple of 90 degrees (rad) still taken as exact quarter turns
QUARTER_TOLERANCE = 1e-9


@dataclass(frozen=True, eq=False)
class GridMapLayers:
    """The layers of one GridMap message on a DEM's grid.

    Attributes
    ----------
    layers : {name: ndarray of shape (rows, cols), float64}
        Row r along +y and column c along +x of ``frame_id``; NaN = unknown.
    resolution : float, metres per cell.
    origin : ndarray of shape (2,), metres: (x, y) of the centre of cell (0, 0) in ``frame_id``.
    frame_id : str. stamp : float, seconds.
    basic_layers : tuple of str: the layers that must be known for a cell to be valid.
    z_offset : float, metres: the map pose's z, added to the height layer by `terrain`.
    resampled : bool: the map's yaw was not a multiple of 90 degrees and the layers were resampled.
    """

    layers: dict
    resolution: float
    origin: np.ndarray
    frame_id: str = ""
    stamp: float = 0.0
    basic_layers: tuple = ()
    z_offset: float = 0.0
    resampled: bool = False

    @property
    def shape(self) -> tuple[int, int]:
        return next(iter(self.layers.values())).shape

    def terrain(self, layer: str = "elevation") -> Terrain:
        """The DEM of ``layer`` (heights in ``frame_id``: the layer's values plus the pose's z)."""
        if layer not in self.layers:
            raise InputError(f"the GridMap has no layer {layer!r}; its layers: {', '.join(self.layers)}")
        heights = self.layers[layer] + self.z_offset if self.z_offset else self.layers[layer]
        return Terrain(heights, self.resolution, self.origin)


def _yaw_from_pose(pose) -> float:
    q = pose.orientation
    x, y, z, w = float(q.x), float(q.y), float(q.z), float(q.w)
    norm = np.sqrt(x * x + y * y + z * z + w * w)
    if not np.isfinite(norm) or norm < 1e-9:
        raise InputError(f"the GridMap pose has an invalid orientation quaternion ({x}, {y}, {z}, {w})")
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    if abs(roll) > LEVEL_TOLERANCE or abs(pitch) > LEVEL_TOLERANCE:
        raise InputError(f"the GridMap pose is tilted (roll {np.degrees(roll):.3g} deg, pitch "
                         f"{np.degrees(pitch):.3g} deg): only maps level in their frame are height maps")
    return float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def matrix_from_multiarray(array, name: str) -> np.ndarray:
    """A layer's ``Float32MultiArray`` as grid_map's matrix ``M[i, j]``, shape (n_x, n_y), float64.

    Raises
    ------
    InputError
        A layout that is not two dimensions labelled ``column_index``/``row_index``, or a data
        array shorter than the layout says.
    """
    dims = list(array.layout.dim)
    labels = tuple(d.label for d in dims)
    if labels not in ((COLUMN_INDEX, ROW_INDEX), (ROW_INDEX, COLUMN_INDEX)):
        raise InputError(f"GridMap layer {name!r}: layout labels {list(labels)}; expected "
                         f"[{COLUMN_INDEX!r}, {ROW_INDEX!r}] (column-major) or [{ROW_INDEX!r}, {COLUMN_INDEX!r}]")
    n_outer, n_inner = int(dims[0].size), int(dims[1].size)
    inner_stride = int(dims[1].stride) or n_inner
    offset = int(array.layout.data_offset)
    data = np.asarray(array.data, dtype=np.float32)
    needed = offset + (n_outer - 1) * inner_stride + n_inner if n_outer and n_inner else offset
    if inner_stride < n_inner or data.size < needed:
        raise InputError(f"GridMap layer {name!r}: {data.size} values, but its layout ({n_outer} x {n_inner}, "
                         f"stride {inner_stride}, offset {offset}) needs {needed}")
    rows = np.lib.stride_tricks.as_strided(data[offset:], shape=(n_outer, n_inner),
                                           strides=(inner_stride * data.itemsize, data.itemsize))
    grid = np.array(rows, dtype=np.float64)  # copy: as_strided views must not escape
    return grid.T if labels[0] == COLUMN_INDEX else grid


def layers_from_gridmap(message) -> GridMapLayers:
    """Decode a GridMap message (ROS 1 or ROS 2, as rosbags gives it) into `GridMapLayers`.

    Raises
    ------
    InputError
        Layers and data of different counts, a layer whose size disagrees with length / resolution
        or with the other layers, start indices outside the map, a tilted pose, no layers.
    """
    from .bags import header_of, stamp_seconds

    info = message.info
    res = float(info.resolution)
    if not np.isfinite(res) or res <= 0:
        raise InputError(f"the GridMap resolution must be > 0 m, got {res}")
    length = np.array([float(info.length_x), float(info.length_y)])
    size = np.rint(length / res).astype(int)
    if (size < 1).any():
        raise InputError(f"the GridMap is empty: length {length[0]:g} x {length[1]:g} m at {res:g} m")
    names = [str(n) for n in message.layers]
    if not names:
        raise InputError("the GridMap holds no layers")
    if len(message.data) != len(names):
        raise InputError(f"the GridMap names {len(names)} layers ({', '.join(names)}) but carries "
                         f"{len(message.data)} data arrays")
    start = np.array([int(message.outer_start_index), int(message.inner_start_index)])
    if (start >= size).any():
        raise InputError(f"the GridMap start index ({start[0]}, {start[1]}) lies outside its size "
                         f"{size[0]} x {size[1]}")
    yaw = _yaw_from_pose(info.pose)
    p = info.pose.position
    centre = np.array([float(p.x), float(p.y)])
    local = {}
    for name, array in zip(names, message.data):
        m = matrix_from_multiarray(array, name)
        if m.shape != tuple(size):
            raise InputError(f"GridMap layer {name!r} holds {m.shape[0]} x {m.shape[1]} cells but the map is "
                             f"{size[0]} x {size[1]} ({length[0]:g} x {length[1]:g} m at {res:g} m)")
        unwrapped = np.roll(m, (-start[0], -start[1]), axis=(0, 1))
        local[name] = np.ascontiguousarray(unwrapped[::-1, ::-1].T)
    # centre of the local DEM's cell (0, 0) relative to the map centre, in the map's own axes
    first = res / 2 - length / 2
    layers, origin, resampled = _to_frame(local, first, res, yaw, centre)
    header = header_of(message)
    return GridMapLayers(layers, res, origin, frame_id=str(header.frame_id) if header is not None else "",
                         stamp=stamp_seconds(header) if header is not None else 0.0,
                         basic_layers=tuple(str(n) for n in message.basic_layers), z_offset=float(p.z),
                         resampled=resampled)


def _to_frame(local: dict, first: np.ndarray, res: float, yaw: float, centre: np.ndarray):
    """Layers on the map's own grid -> layers on an axis-aligned grid of the header frame."""
    quarter = np.rint(yaw / (np.pi / 2))
    if abs(yaw - quarter * np.pi / 2) <= QUARTER_TOLERANCE and int(quarter) % 4 == 0:
        return local, centre + first, False
    rows, cols = next(iter(local.values())).shape
    c, s = np.cos(yaw), np.sin(yaw)
    if abs(yaw - quarter * np.pi / 2) <= QUARTER_TOLERANCE:
        c, s = np.rint(c), np.rint(s)  # exact quarter turns: no rounding noise in the indices
    # frame-axis bounding box of the local cell centres
    corners = np.array([[first[0], first[1]], [first[0] + (cols - 1) * res, first[1]],
                        [first[0], first[1] + (rows - 1) * res], [first[0] + (cols - 1) * res, first[1] + (rows - 1) * res]])
    world = corners @ np.array([[c, s], [-s, c]])
    lo, hi = world.min(axis=0), world.max(axis=0)
    n = np.rint((hi - lo) / res).astype(int) + 1
    gx, gy = np.meshgrid(lo[0] + res * np.arange(n[0]), lo[1] + res * np.arange(n[1]))
    # back into the map's axes, then to the nearest local cell
    lx, ly = c * gx + s * gy, -s * gx + c * gy
    jc = np.rint((lx - first[0]) / res).astype(int)
    ir = np.rint((ly - first[1]) / res).astype(int)
    inside = (jc >= 0) & (jc < cols) & (ir >= 0) & (ir < rows)
    out = {}
    for name, values in local.items():
        grid = np.full(gx.shape, np.nan)
        grid[inside] = values[ir[inside], jc[inside]]
        out[name] = grid
    exact = abs(yaw - quarter * np.pi / 2) <= QUARTER_TOLERANCE
    return out, centre + lo, not exact


def header_message(store, ros: int, frame_id: str, stamp: float):
    """A ``std_msgs/Header`` of ``store`` (ROS 1 has a ``seq``) at ``stamp`` seconds (>= 0)."""
    if not np.isfinite(stamp) or stamp < 0:
        raise InputError(f"the stamp must be a time >= 0 s, got {stamp}")
    T = store.types
    ns = int(round(float(stamp) * 1e9))
    time = T["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
    if ros == 1:
        return T["std_msgs/msg/Header"](seq=0, stamp=time, frame_id=frame_id)
    return T["std_msgs/msg/Header"](stamp=time, frame_id=frame_id)


def multiarray_fields(values: np.ndarray) -> tuple[list[tuple[str, int, int]], np.ndarray]:
    """Column-major layout and data of one DEM-oriented layer, as grid_map writes them.

    Parameters
    ----------
    values : ndarray of shape (rows, cols): row along +y, column along +x.

    Returns
    -------
    dims : [(label, size, stride)] for ``column_index`` (n_y) and ``row_index`` (n_x).
    data : ndarray of shape (rows * cols,), float32: ``M`` in column-major order.
    """
    rows, cols = values.shape
    # M[i, j] = values[rows-1-j, cols-1-i]; column-major M is values flipped both ways, raveled
    data = np.ascontiguousarray(np.asarray(values, dtype=np.float32)[::-1, ::-1]).ravel()
    return [(COLUMN_INDEX, rows, rows * cols), (ROW_INDEX, cols, cols)], data


def gridmap_message(store, ros: int, layers: dict, resolution: float, origin, *, frame_id: str = "map",
                    stamp: float = 0.0, basic_layers=()):
    """A GridMap message (rosbags object of ``store``) holding ``layers`` on a DEM's grid.

    Parameters
    ----------
    store : rosbags Typestore with grid_map_msgs (`types.typestore`). ros : 1 or 2.
    layers : {name: ndarray of shape (rows, cols)}: row along +y, column along +x, NaN = unknown.
    resolution : float, metres. origin : (x, y) of the centre of cell (0, 0), metres.
    frame_id : the header frame. stamp : header time, seconds (>= 0).
    basic_layers : names of the layers that must be known for a cell to be valid.
    """
    if not layers:
        raise InputError("a GridMap needs at least one layer")
    shapes = {np.shape(v) for v in layers.values()}
    if len(shapes) != 1 or len(next(iter(shapes))) != 2:
        raise InputError(f"every GridMap layer must have the same 2D shape, got {sorted(shapes)}")
    rows, cols = next(iter(shapes))
    T = store.types
    origin = np.asarray(origin, dtype=float)
    length = np.array([cols * resolution, rows * resolution])
    centre = origin + length / 2 - resolution / 2
    header = header_message(store, ros, frame_id, stamp)
    pose = T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=float(centre[0]), y=float(centre[1]), z=0.0),
        orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
    info_fields = dict(resolution=float(resolution), length_x=float(length[0]), length_y=float(length[1]), pose=pose)
    if ros == 1:
        info_fields["header"] = header
    info = T["grid_map_msgs/msg/GridMapInfo"](**info_fields)
    arrays = []
    for values in layers.values():
        dims, data = multiarray_fields(np.asarray(values, dtype=float))
        layout = T["std_msgs/msg/MultiArrayLayout"](
            dim=[T["std_msgs/msg/MultiArrayDimension"](label=lab, size=size, stride=stride) for lab, size, stride in dims],
            data_offset=0)
        arrays.append(T["std_msgs/msg/Float32MultiArray"](layout=layout, data=data))
    fields = dict(info=info, layers=[str(n) for n in layers], basic_layers=[str(n) for n in basic_layers],
                  data=arrays, outer_start_index=0, inner_start_index=0)
    if ros == 2:
        fields["header"] = header
    return T[GRIDMAP](**fields)
