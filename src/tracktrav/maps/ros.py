"""Cost maps for ROS: one GridMap with every layer, and a navigation view of one layer.

The GridMap (grid_map_msgs/GridMap, written in grid_map's own layout by `terrain.io.ros`) holds
``elevation`` (the terrain under each map cell, when the terrain is given), every summary over
yaw (``worst_G``, ``worst_O``, ``worst_A``, ``worst_C``, ``best_C``, ``best_yaw`` rad,
``valid_fraction``, ``unstable_fraction``), ``valid`` (1 where at least one yaw is valid, else 0)
and ``fits`` (1 where the robot was assessed), and with ``per_yaw`` the layers ``G_yaw<deg>``,
``O_yaw<deg>``, ``A_yaw<deg>``, ``C_yaw<deg>`` and ``valid_yaw<deg>`` of every heading.

The navigation view (`occupancy_from_costmap`) maps one cost layer to occupancy values, as
Nav2/costmap_2d read them (0 free .. 100 lethal, -1 unknown):

- unknown (-1): the robot was not assessed on the cell (it does not fit there, near the edge) or
  the terrain under it is unknown;
- ``invalid`` (default lethal, 100): the robot fits but no heading gives a valid state (it tips
  over, leaves the terrain, the solver fails);
- otherwise, with v the layer's value and L the lethal level: 100 if v >= L, else
  ``min(99, floor(100 * max(v, 0) / L))``.

L defaults to the layer's own limit: 1 for the combined cost C (C >= 1: some cost is past its
limit, A >= 1 among them), and the cost map's scales for G (m), O and A.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..terrain.dem import Terrain, check_terrain
from .scoring import combined_cost

OCCUPANCY_LAYERS = ("worst_C", "best_C", "worst_G", "worst_O", "worst_A")
INVALID_CHOICES = ("lethal", "unknown")
LETHAL = 100
UNKNOWN = -1


@dataclass(frozen=True)
class OccupancyMapping:
    """How a cost layer becomes occupancy values (see the module docstring).

    Parameters
    ----------
    layer : one of `OCCUPANCY_LAYERS`.
    lethal : float > 0, optional: the layer's value at and above which a cell is lethal (default:
        the layer's limit, 1 for C, the cost map's scale for G, O, A).
    invalid : ``"lethal"`` or ``"unknown"``: cells where the robot fits but no state is valid.
    """

    layer: str = "worst_C"
    lethal: float | None = None
    invalid: str = "lethal"

    def __post_init__(self):
        if self.layer not in OCCUPANCY_LAYERS:
            raise InputError(f"the occupancy layer must be one of {', '.join(OCCUPANCY_LAYERS)}, got {self.layer!r}")
        if self.lethal is not None and not (np.isfinite(self.lethal) and self.lethal > 0):
            raise InputError(f"the lethal level must be a number > 0, got {self.lethal!r}")
        if self.invalid not in INVALID_CHOICES:
            raise InputError(f"invalid cells must become one of {', '.join(INVALID_CHOICES)}, got {self.invalid!r}")

    def lethal_level(self, costmap) -> float:
        """L for ``costmap``: ``lethal`` if given, else the layer's limit."""
        if self.lethal is not None:
            return float(self.lethal)
        cost = self.layer.split("_")[1]
        return 1.0 if cost == "C" else float(getattr(costmap.cost_scales, cost))


def elevation_under(costmap, terrain: Terrain) -> np.ndarray:
    """The terrain height at every map cell centre, (rows, cols), metres (map cell (r, c) is terrain
    cell (r * stride, c * stride))."""
    check_terrain(terrain)
    heights = terrain.heights[::costmap.stride, ::costmap.stride]
    if heights.shape != costmap.shape or not np.allclose(terrain.origin, costmap.origin):
        raise InputError(f"the terrain ({terrain.shape} cells from {tuple(terrain.origin)}) is not the one the cost "
                         f"map ({costmap.shape} cells at stride {costmap.stride}) was made on")
    return heights


def yaw_suffix(yaw: float) -> str:
    return f"_yaw{np.degrees(yaw):g}"


def gridmap_layers(costmap, terrain: Terrain | None = None, per_yaw: bool = False) -> dict[str, np.ndarray]:
    """The GridMap layers of a cost map, {name: (rows, cols) float64}, in order (module docstring)."""
    layers = {}
    if terrain is not None:
        layers["elevation"] = elevation_under(costmap, terrain)
    layers.update({name: np.asarray(v, dtype=float) for name, v in costmap.summary.items()})
    layers["valid"] = costmap.rest.any(axis=0).astype(float)
    layers["fits"] = costmap.fits.astype(float)
    if per_yaw:
        combined = combined_cost(costmap["G"], costmap["O"], costmap["A"], costmap.cost_scales)
        per = {"G": costmap["G"], "O": costmap["O"], "A": costmap["A"], "C": combined,
               "valid": costmap.rest.astype(float)}
        for name, values in per.items():
            for k, yaw in enumerate(costmap.yaws):
                layers[f"{name}{yaw_suffix(yaw)}"] = np.asarray(values[k], dtype=float)
    return layers


def occupancy_from_costmap(costmap, mapping: OccupancyMapping | None = None,
                           terrain: Terrain | None = None) -> np.ndarray:
    """Occupancy values of one cost layer, (rows, cols) int8 in {-1} or 0..100 (module docstring)."""
    mapping = OccupancyMapping() if mapping is None else mapping
    lethal = mapping.lethal_level(costmap)
    values = np.asarray(costmap[mapping.layer], dtype=float)
    known = costmap.fits.copy()
    if terrain is not None:
        known &= np.isfinite(elevation_under(costmap, terrain))
    any_valid = costmap.rest.any(axis=0)
    scaled = np.floor(100.0 * np.clip(np.nan_to_num(values, nan=0.0), 0.0, None) / lethal)
    occ = np.where(np.nan_to_num(values, nan=-np.inf) >= lethal, LETHAL, np.minimum(scaled, 99))
    occ = np.where(any_valid & np.isfinite(values), occ, LETHAL if mapping.invalid == "lethal" else UNKNOWN)
    return np.where(known, occ, UNKNOWN).astype(np.int8)


def write_costmap_bag(path, costmap, terrain: Terrain | None = None, *, per_yaw: bool = False,
                      mapping: OccupancyMapping | None = None, topic: str = "/grid_map",
                      map_topic: str = "/map", frame_id: str = "map", stamp: float = 0.0, ros: int | None = None):
    """Write a GridMap of every layer (``topic``) and the OccupancyGrid of one (``map_topic``) to a bag.

    Parameters
    ----------
    path : ``.bag`` (ROS 1), ``.mcap`` or a folder name (ROS 2). costmap : `CostMap`.
    terrain : the DEM the map was made on (adds ``elevation``, and unknown ground stays unknown).
    per_yaw : also write every heading's G, O, A, C and valid.
    mapping : `OccupancyMapping` of the OccupancyGrid. frame_id, stamp (s), ros (1 or 2).
    """
    from ..terrain.io.ros.bags import OutMessage, output_ros, write_bag
    from ..terrain.io.ros.gridmap import gridmap_message
    from ..terrain.io.ros.occupancy import occupancy_message
    from ..terrain.io.ros.types import GRIDMAP, OCCUPANCY_GRID, typestore

    ros = output_ros(path, ros)
    store = typestore(ros)
    layers = gridmap_layers(costmap, terrain, per_yaw)
    basic = ("elevation",) if "elevation" in layers else ()
    grid = gridmap_message(store, ros, layers, costmap.resolution, costmap.origin, frame_id=frame_id, stamp=stamp,
                           basic_layers=basic)
    occ = occupancy_message(store, ros, occupancy_from_costmap(costmap, mapping, terrain), costmap.resolution,
                            costmap.origin, frame_id=frame_id, stamp=stamp)
    t = int(round(stamp * 1e9))
    return write_bag(path, [OutMessage(topic, GRIDMAP, grid, t), OutMessage(map_topic, OCCUPANCY_GRID, occ, t)], ros)


def write_costmap_map_server(path, costmap, terrain: Terrain | None = None,
                             mapping: OccupancyMapping | None = None):
    """Write the occupancy view as the map server's ``.yaml`` (``path``) + ``.pgm`` (mode raw)."""
    from ..terrain.io.ros.occupancy import write_map_server

    return write_map_server(path, occupancy_from_costmap(costmap, mapping, terrain), costmap.resolution,
                            costmap.origin)
