"""rosbags type stores that know grid_map_msgs, for ROS 1 and ROS 2.

rosbags ships the standard message types (std_msgs, geometry_msgs, sensor_msgs, nav_msgs) but not
grid_map_msgs. ROS 1 bags carry the definitions of their messages; ROS 2 sqlite3 bags often do
not, and writing either needs them, so the definitions of grid_map_msgs are shipped in ``msgs/``
(ANYbotics/grid_map, BSD-3-Clause). The two ROS versions differ: ROS 1 keeps the header in
``GridMapInfo``, ROS 2 in ``GridMap``.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from ....errors import require

MSG_FOLDER = Path(__file__).with_name("msgs")
GRIDMAP = "grid_map_msgs/msg/GridMap"
POINTCLOUD2 = "sensor_msgs/msg/PointCloud2"
OCCUPANCY_GRID = "nav_msgs/msg/OccupancyGrid"


def gridmap_definitions(ros: int) -> dict[str, str]:
    """The `.msg` texts of grid_map_msgs for ROS ``ros`` (1 or 2), by full type name."""
    folder = MSG_FOLDER / f"ros{ros}" / "grid_map_msgs"
    return {f"grid_map_msgs/msg/{p.stem}": p.read_text() for p in sorted(folder.glob("*.msg"))}


@lru_cache(maxsize=2)
def typestore(ros: int):
    """A rosbags ``Typestore`` (ROS 1 Noetic or ROS 2 Humble) with grid_map_msgs registered.

    Raises
    ------
    MissingExtraError
        If rosbags is not installed (the io extra).
    """
    require("rosbags", "io")
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC if ros == 1 else Stores.ROS2_HUMBLE)
    types = {}
    for name, text in gridmap_definitions(ros).items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store
