"""The arguments every single-state command shares (terrain, robot, x, y, yaw, method), and the
assessment they ask for."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer

TerrainArg = Annotated[Path, typer.Argument(help="DEM file (.npz, or any format `terrain import` reads)")]
XOpt = Annotated[float, typer.Option("--x", help="x of the prescribed state, m (world)")]
YOpt = Annotated[float, typer.Option("--y", help="y of the prescribed state, m (world)")]
YawOpt = Annotated[float, typer.Option("--yaw", help="yaw of the prescribed state, degrees")]
RobotOpt = Annotated[str, typer.Option("--robot", help="preset name or robot .yaml file")]
MethodOpt = Annotated[str, typer.Option("--method", help="physics or quasistatic")]


def assess_state(terrain: Path, robot: str, x: float, y: float, yaw_deg: float, method: str, options=None):
    """Load the DEM and the robot and assess the state: (terrain, robot model, `Assessment`)."""
    from ..pipeline import assess
    from ..robot import load_robot
    from ..terrain import Terrain

    dem, model = Terrain.load(terrain), load_robot(robot)
    return dem, model, assess(dem, model, x, y, math.radians(yaw_deg), method=method, options=options)
