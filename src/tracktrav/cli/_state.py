"""The arguments every single-state command shares (terrain, robot, x, y, yaw, method), and the
assessment they ask for."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer

MAX_COORDINATE = 1e9  # m, as `terrain.dem.MAX_COORDINATE`
MAX_YAW_DEG = 360.0


def check_coordinate(value):
    """typer callback: a finite x or y within +/-`MAX_COORDINATE` m (1e308 would overflow later)."""
    if value is not None and not (math.isfinite(value) and abs(value) <= MAX_COORDINATE):
        raise typer.BadParameter(f"must be a finite coordinate within +/-{MAX_COORDINATE:g} m, got {value:g}")
    return value


def check_yaw_deg(value):
    """typer callback: a finite yaw in [-360, 360] degrees."""
    if value is not None and not (math.isfinite(value) and abs(value) <= MAX_YAW_DEG):
        raise typer.BadParameter(f"must be a finite angle in [-{MAX_YAW_DEG:g}, {MAX_YAW_DEG:g}] degrees, "
                                 f"got {value:g}")
    return value


TerrainArg = Annotated[Path, typer.Argument(help="DEM file (.npz, or any format `terrain import` reads)")]
XOpt = Annotated[float, typer.Option("--x", help="x of the prescribed state, m (world)", callback=check_coordinate)]
YOpt = Annotated[float, typer.Option("--y", help="y of the prescribed state, m (world)", callback=check_coordinate)]
YawOpt = Annotated[float, typer.Option("--yaw", help="yaw of the prescribed state, degrees", callback=check_yaw_deg)]
RobotOpt = Annotated[str, typer.Option("--robot", help="preset name or robot .yaml file")]
MethodOpt = Annotated[str, typer.Option("--method", help="physics or quasistatic")]


def assess_state(terrain: Path, robot: str, x: float, y: float, yaw_deg: float, method: str, options=None):
    """Load the DEM and the robot and assess the state: (terrain, robot model, `Assessment`)."""
    from ..pipeline import assess
    from ..robot import load_robot
    from ..terrain import Terrain

    dem, model = Terrain.load(terrain), load_robot(robot)
    return dem, model, assess(dem, model, x, y, math.radians(yaw_deg), method=method, options=options)
