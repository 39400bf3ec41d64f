"""sensor_msgs/PointCloud2 -> (N, 3) points: decode ``fields``, ``point_step``, ``row_step`` and
``is_bigendian``; drop points with a NaN or infinite coordinate (no return)."""

from __future__ import annotations

import numpy as np

from ....errors import InputError

#: sensor_msgs/PointField datatypes -> numpy kind and size
POINTFIELD_TYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}


def points_from_pointcloud2(message) -> np.ndarray:
    """The x, y, z of every point of a PointCloud2 message with finite coordinates.

    Parameters
    ----------
    message : a rosbags ``sensor_msgs/msg/PointCloud2`` (ROS 1 or ROS 2).

    Returns
    -------
    ndarray of shape (N, 3), float64, in the message's ``header.frame_id``, metres.

    Raises
    ------
    InputError
        No x, y or z field, a field past the end of a point, data shorter than the layout says,
        or no point with finite coordinates.
    """
    fields = {str(f.name): f for f in message.fields}
    missing = [n for n in ("x", "y", "z") if n not in fields]
    if missing:
        raise InputError(f"the PointCloud2 has no field(s) {', '.join(missing)} (fields: {', '.join(fields) or 'none'})")
    step, width, height = int(message.point_step), int(message.width), int(message.height)
    row_step = int(message.row_step) or step * width
    order = ">" if message.is_bigendian else "<"
    names, formats, offsets = [], [], []
    for n in ("x", "y", "z"):
        f = fields[n]
        kind = POINTFIELD_TYPES.get(int(f.datatype))
        if kind is None:
            raise InputError(f"PointCloud2 field {n!r} has an unknown datatype {int(f.datatype)} (expected 1-8)")
        if int(f.offset) + np.dtype(kind).itemsize > step:
            raise InputError(f"PointCloud2 field {n!r} (offset {int(f.offset)}) ends past point_step {step}")
        names.append(n)
        formats.append(order + kind)
        offsets.append(int(f.offset))
    data = np.asarray(message.data, dtype=np.uint8)
    if row_step < step * width or data.size < row_step * (height - 1) + step * width:
        raise InputError(f"the PointCloud2 holds {data.size} bytes but its layout ({height} x {width} points of "
                         f"{step} bytes, rows of {row_step}) needs {row_step * height}")
    if height * width == 0:
        raise InputError("the PointCloud2 holds no points")
    dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": step})
    padded = np.zeros(row_step * height, dtype=np.uint8)
    padded[:min(data.size, padded.size)] = data[:padded.size]
    rows = padded.reshape(height, row_step)[:, :step * width]
    records = np.ascontiguousarray(rows).view(dtype).reshape(-1)
    points = np.column_stack([records[n].astype(np.float64) for n in ("x", "y", "z")])
    points = points[np.isfinite(points).all(axis=1)]
    if len(points) == 0:
        raise InputError("the PointCloud2 has no point with finite x, y, z")
    return points
