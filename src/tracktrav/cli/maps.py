"""`tracktrav map` (cost maps over x, y, yaw) and `tracktrav arcs` (ranked candidate arcs)."""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import typer

from ..errors import InputError, MissingExtraError
from .._files import check_output_path
from ._state import check_coordinate, check_yaw_deg


def _load(terrain_path: Path, robot: str):
    from ..robot import load_robot
    from ..terrain import Terrain

    return Terrain.load(terrain_path), load_robot(robot)


def _note(text: str) -> None:
    print(text, file=sys.stderr)


def map_command(
    terrain: Path = typer.Argument(..., help="DEM file (.npz, or any format tracktrav reads)"),
    robot: str = typer.Option(..., "--robot", help="preset name or robot .yaml file"),
    yaws: int = typer.Option(16, help="number of headings, evenly spaced from 0 deg"),
    stride: int = typer.Option(1, help="terrain cells per map cell"),
    method: str = typer.Option("quasistatic", help="quasistatic or physics"),
    workers: int = typer.Option(None, help="parallel workers (default: all cores)"),
    output: Path = typer.Option(..., "-o", "--output", help="map file to write (.npz); OUT.tif and OUT_<cost>.png "
                                                               "are written beside it"),
    restart: bool = typer.Option(False, "--restart", help="discard the checkpoint of an earlier, interrupted run"),
    png: bool = typer.Option(True, "--png/--no-png", help="write a heat map PNG per cost (worst over yaw)"),
    tif: bool = typer.Option(True, "--tif/--no-tif", help="write GeoTIFF bands when rasterio is installed"),
    bag: Path = typer.Option(None, "--bag", help="also write a bag: a grid_map_msgs/GridMap of every layer on "
                                                 "/grid_map and a nav_msgs/OccupancyGrid on /map (.bag ROS 1; "
                                                 ".mcap or a folder ROS 2)"),
    ros: int = typer.Option(None, "--ros", help="bag: 1 or 2 (checked against the name; default: by the name)"),
    frame: str = typer.Option("map", "--frame", help="bag: frame_id of the messages"),
    stamp: float = typer.Option(0.0, "--stamp", help="bag: header and bag time, s since the epoch"),
    per_yaw: bool = typer.Option(False, "--per-yaw", help="bag: add every heading's G, O, A, C and valid layers"),
    nav2: Path = typer.Option(None, "--nav2", help="also write a map server pair MAP.yaml + MAP.pgm (mode raw) of "
                                                   "the occupancy view"),
    nav2_layer: str = typer.Option("worst_C", "--nav2-layer", help="occupancy view: worst_C, best_C, worst_G, "
                                                                   "worst_O or worst_A"),
    lethal: float = typer.Option(None, "--lethal", help="occupancy view: layer value at and above which a cell is "
                                                        "lethal (100); below, 100*value/lethal capped at 99 "
                                                        "(default: 1 for C, the cost scale for G, O, A)"),
    invalid: str = typer.Option("lethal", "--invalid", help="occupancy view: cells where the robot fits but no "
                                                            "heading is valid: lethal or unknown"),
    engine: str = typer.Option("local", "--engine", help="local (this machine) or ray (one Ray task per tile)"),
    address: str = typer.Option(None, "--address", help="ray: the cluster, host:port or auto (default: a local "
                                                        "Ray instance with --workers CPUs)"),
    tile: int = typer.Option(None, "--tile", help="map cells per tile side: solve tile by tile, resumable "
                                                  "(default 64 with --engine ray or a .zarr output)"),
):
    """Cost map over (x, y, yaw): every cell centre at the stride, every yaw; resumable for physics.

    With --engine ray, --tile or a .zarr output: tile by tile, each reading its DEM window; a rerun solves only missing tiles.
    """
    from ..maps import Checkpoint, cost_map

    from ..maps.io import SITE_MAP, map_output_format

    to_store = map_output_format(output) is SITE_MAP
    if not to_store:
        check_output_path(output, "output")
    elif output.exists() and not output.is_dir():
        raise InputError(f"output {output} is a file: a .zarr site map is a folder; remove it or choose another name")
    mapping = _check_ros_outputs(bag, ros, nav2, nav2_layer, lethal, invalid, stamp)
    if engine != "local" or tile is not None or to_store:
        from ._site import map_tiled

        cm, t, r, cleanup = map_tiled(terrain, robot, output, yaws=yaws, stride=stride, method=method,
                                      workers=workers, engine=engine, address=address, tile=tile, restart=restart,
                                      png=png, tif=tif, ros_outputs=bag is not None or nav2 is not None)
        if cm is not None:
            _write_outputs(cm, t, r, output, method, None, tif, png, bag, ros, nav2, mapping, frame, stamp, per_yaw)
            cleanup()
        return
    if address:
        raise InputError("--address applies to the ray engine only; drop it or use --engine ray")
    t, r = _load(terrain, robot)
    checkpoint = Checkpoint.beside(output) if method == "physics" else None
    if checkpoint is not None and restart:
        checkpoint.remove()
    if checkpoint is not None and checkpoint.exists():
        _note(f"resuming from checkpoint {checkpoint.path}")
    from ._compile import warm_up

    warm_up(r, method)  # numba's one-off compilation, said and kept out of the map's time
    start = time.perf_counter()
    try:
        cm = cost_map(t, r, yaws=yaws, stride=stride, method=method, progress=True, workers=workers,
                      checkpoint=checkpoint)
    except KeyboardInterrupt:
        if checkpoint is not None and checkpoint.exists():
            _note(f"finished rows are saved in {checkpoint.path}: rerun the same command to resume")
        raise
    seconds = time.perf_counter() - start
    _write_outputs(cm, t, r, output, method, seconds, tif, png, bag, ros, nav2, mapping, frame, stamp, per_yaw)
    if checkpoint is not None:
        checkpoint.remove()


def _write_outputs(cm, t, r, output, method, seconds, tif, png, bag, ros, nav2, mapping, frame, stamp, per_yaw):
    """Write the map (.npz), its GeoTIFF, PNGs and ROS outputs; print what was written."""
    cm.save(output)
    rows, cols = cm.shape
    n_fit = int(cm.fits.sum()) * cm.n_yaw
    valid = int(cm.rest.sum())
    unstable = int((cm.rest & (cm.layers["A"] > 1)).sum())
    took = "" if seconds is None else f" done in {seconds:.1f} s"
    typer.echo(f"wrote {output}: {rows} x {cols} cells at {cm.resolution:g} m x {cm.n_yaw} yaws ({r.name}, "
               f"{method}); {n_fit} states (robot fits){took}, {valid} valid "
               f"({100 * valid / max(n_fit, 1):.1f}%), {unstable} unstable (A > 1)")
    if tif:
        tif_path = output.with_suffix(".tif")
        try:
            cm.save(tif_path)
            typer.echo(f"wrote {tif_path}")
        except MissingExtraError as exc:
            _note(f"GeoTIFF skipped: {exc}")
    if png:
        try:
            from ..viz.maps import costmap_pngs

            for p in costmap_pngs(cm, output.with_suffix(""), terrain=t):
                typer.echo(f"wrote {p}")
        except MissingExtraError as exc:
            _note(f"PNG heat maps skipped: {exc}")
    if bag is not None or nav2 is not None:
        _write_ros_outputs(cm, t, bag, ros, nav2, mapping, frame, stamp, per_yaw)


def _check_ros_outputs(bag, ros, nav2, nav2_layer, lethal, invalid, stamp):
    """Check the bag / map server options before the map is computed; returns the occupancy mapping."""
    from ..maps.ros import OccupancyMapping

    mapping = OccupancyMapping(layer=nav2_layer, lethal=lethal, invalid=invalid)
    if bag is not None:
        from ..terrain.io.ros.bags import output_ros

        output_ros(bag, ros)
        if not bag.parent.is_dir():
            raise InputError(f"--bag folder {bag.parent} does not exist")
        if bag.is_dir() or (bag.exists() and bag.suffix.lower() not in (".bag", ".mcap")):
            raise InputError(f"--bag {bag} exists; a ROS 2 bag folder is not overwritten: remove it or choose "
                             "another name")
    elif ros is not None:
        raise InputError("--ros applies to --bag")
    if nav2 is not None:
        if nav2.suffix.lower() not in (".yaml", ".yml"):
            raise InputError(f"--nav2 {nav2} must be a .yaml file (the .pgm is written beside it)")
        if not nav2.parent.is_dir():
            raise InputError(f"--nav2 folder {nav2.parent} does not exist")
    if stamp < 0:
        raise InputError(f"--stamp must be >= 0 s, got {stamp:g}")
    return mapping


def _write_ros_outputs(cm, terrain, bag, ros, nav2, mapping, frame, stamp, per_yaw):
    from ..maps.ros import gridmap_layers, write_costmap_bag, write_costmap_map_server

    if bag is not None:
        out = write_costmap_bag(bag, cm, terrain, per_yaw=per_yaw, mapping=mapping, frame_id=frame, stamp=stamp,
                                ros=ros)
        n = len(gridmap_layers(cm, terrain, per_yaw))
        typer.echo(f"wrote {out}: /grid_map (GridMap, {n} layers) and /map (OccupancyGrid of {mapping.layer}), "
                   f"frame {frame}")
    if nav2 is not None:
        yaml_path, pgm_path = write_costmap_map_server(nav2, cm, terrain, mapping)
        typer.echo(f"wrote {yaml_path} and {pgm_path}: occupancy of {mapping.layer}, lethal at "
                   f"{mapping.lethal_level(cm):g}, invalid cells {mapping.invalid}")


def _fmt(v, digits=3) -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{digits}f}"


def arcs_command(
    terrain: Path = typer.Argument(..., help="DEM file (.npz, or any format tracktrav reads)"),
    robot: str = typer.Option(..., "--robot", help="preset name or robot .yaml file"),
    x: float = typer.Option(..., "--x", help="start x, m", callback=check_coordinate),
    y: float = typer.Option(..., "--y", help="start y, m", callback=check_coordinate),
    yaw_deg: float = typer.Option(..., "--yaw", help="start heading, degrees", callback=check_yaw_deg),
    arcs: int = typer.Option(9, "--arcs", help="number of arcs"),
    length: float = typer.Option(2.0, help="arc length, m"),
    curvature: tuple[float, float] = typer.Option((-1.0, 1.0), help="curvature range KMIN KMAX, 1/m "
                                                                     "(positive turns left)"),
    step: float = typer.Option(0.1, help="sampling step along each arc, m"),
    method: str = typer.Option("quasistatic", help="quasistatic or physics"),
    workers: int = typer.Option(None, help="parallel workers (default: all cores)"),
    as_json: bool = typer.Option(False, "--json", help="print exactly one JSON object on stdout"),
    png: Path = typer.Option(None, "--png", help="draw the fan over the shaded terrain to this PNG"),
):
    """Evaluate a fan of constant-curvature arcs from a start and rank them (1 = best)."""
    from ..maps import candidate_arcs

    if png is not None and png.suffix.lower() != ".png":
        raise InputError(f"--png {png} must be a .png file")
    if png is not None:
        check_output_path(png, "--png")
    t, r = _load(terrain, robot)
    fan = candidate_arcs(t, r, x, y, math.radians(yaw_deg), arcs=arcs, length=length, curvature=curvature,
                         step=step, method=method, workers=workers)
    if png is not None:
        from ..viz.maps import arcs_png

        arcs_png(t, fan, png)
    d = fan.to_dict()
    if as_json:
        if png is not None:
            d["png"] = str(png)
        sys.stdout.write(json.dumps(d) + "\n")
        return
    from rich import box
    from rich.console import Console
    from rich.table import Table

    console = Console(width=None if sys.stdout.isatty() else 120)
    console.print(f"{r.name}, {method}: {fan.n_arcs} arcs of {length:g} m from (x={x:g}, y={y:g}, "
                  f"yaw={yaw_deg:g} deg), {len(fan.s)} states each; score = worst C = max(G/{fan.cost_scales.G:g} m, "
                  f"O/{fan.cost_scales.O:g}, A/{fan.cost_scales.A:g}) along the arc; rank 1 is best")
    table = Table("rank", "arc", "k 1/m", "G max", "G mean", "O max", "O mean", "A max", "A mean", "unstable",
                  "invalid", "score", box=box.SIMPLE_HEAD)
    for a in d["arcs"]:
        table.add_row(str(a["rank"]), str(a["index"]), f"{a['curvature']:+.2f}", _fmt(a["G_max"]),
                      _fmt(a["G_mean"]), _fmt(a["O_max"], 4), _fmt(a["O_mean"], 4), _fmt(a["A_max"]),
                      _fmt(a["A_mean"]), "yes" if a["any_unstable"] else "no",
                      "yes" if a["any_invalid"] else "no", _fmt(a["score"]))
    console.print(table)
    if png is not None:
        console.print(f"wrote {png}")


def map_show_command(
    costmap: Path = typer.Argument(..., help="cost map (.npz from `tracktrav map`)"),
    layer: str = typer.Option("worst_C", "--layer", help="worst_G/O/A/C, best_yaw, best_C, or a per-yaw layer: "
                                                        "G, O, A, C, z, roll, pitch, ..."),
    yaw_index: int = typer.Option(None, "--yaw-index", help="yaw index of a per-yaw layer"),
    terrain: Path = typer.Option(None, "--terrain", help="the DEM the map was made on: its relief is drawn under"),
    output: Path = typer.Option(..., "-o", "--output", help="PNG to write"),
):
    """Heat map of one layer of a saved cost map, over the terrain's shaded relief."""
    from ..maps import CostMap
    from ..terrain import Terrain

    if output.suffix.lower() != ".png":
        raise InputError(f"output {output} must be a .png file")
    if not output.parent.is_dir():
        raise InputError(f"output folder {output.parent} does not exist")
    cm = CostMap.load(costmap)
    dem = Terrain.load(terrain) if terrain is not None else None
    from ..viz.maps import costmap_png

    typer.echo(f"wrote {costmap_png(cm, layer, output, terrain=dem, yaw_index=yaw_index)}")


def register(app: typer.Typer) -> None:
    """Add the top-level ``map``, ``map-show`` and ``arcs`` commands to ``app``."""
    app.command("map")(map_command)
    app.command("map-show")(map_show_command)
    app.command("arcs")(arcs_command)
