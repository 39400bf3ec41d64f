"""`tracktrav terrain ...`: make synthetic DEMs (and, with the io layer, import and show them)."""

from __future__ import annotations

import math
from pathlib import Path

import typer

from .._files import check_output_path

#: the kinds `terrain make` builds, as `tracktrav.terrain.generators.KINDS` (a test holds them equal;
#: the help text lists them without importing the generators and NumPy/SciPy)
KINDS = ("plane", "rough", "step", "stairs", "ditch", "gap")

app = typer.Typer(no_args_is_help=True, rich_markup_mode=None, help="Make, import and inspect terrains (DEMs).")


@app.command("make")
def make(
    kind: str = typer.Argument(..., help=f"one of: {', '.join(KINDS)}"),
    output: Path = typer.Option(..., "-o", "--output", help="DEM file to write (.npz)"),
    size: float = typer.Option(10.0, help="side of the square terrain, m"),
    resolution: float = typer.Option(0.05, help="cell size, m"),
    slope_deg: float = typer.Option(0.0, "--slope", help="plane/rough: inclination, degrees"),
    aspect_deg: float = typer.Option(0.0, "--aspect", help="plane/rough: direction of steepest ascent, degrees"),
    roughness: float = typer.Option(0.05, help="rough: std of heights about the best-fit plane, m"),
    correlation_length: float = typer.Option(0.2, help="rough: correlation length, m"),
    height: float = typer.Option(0.2, help="step: height, m"),
    position: float = typer.Option(0.0, help="step/ditch/gap: distance from the origin, m"),
    direction_deg: float = typer.Option(0.0, "--direction", help="step/stairs/ditch/gap: direction, degrees"),
    rise: float = typer.Option(0.17, help="stairs: rise, m"),
    run: float = typer.Option(0.29, help="stairs: run, m"),
    count: int = typer.Option(6, help="stairs: number of steps"),
    start: float = typer.Option(0.5, help="stairs: distance of the first riser from the origin, m"),
    width: float = typer.Option(0.3, help="ditch/gap: width, m"),
    depth: float = typer.Option(None, help="ditch/gap: depth, m (ditch 0.2, gap 1.0)"),
    seed: int = typer.Option(0, help="random seed (rough)"),
):
    """Generate a synthetic terrain and write it as a DEM."""
    from ..terrain import generators

    for name, value in (("--slope", slope_deg), ("--aspect", aspect_deg), ("--direction", direction_deg)):
        if not -360 <= value <= 360:  # NaN fails too
            raise typer.BadParameter(f"must be an angle in [-360, 360] degrees, got {value:g}", param_hint=name)
    common = dict(size=size, resolution=resolution)
    direction = math.radians(direction_deg)
    params = {
        "plane": dict(slope=math.radians(slope_deg), aspect=math.radians(aspect_deg)),
        "rough": dict(slope=math.radians(slope_deg), aspect=math.radians(aspect_deg), roughness=roughness,
                      correlation_length=correlation_length, rng=seed),
        "step": dict(height=height, position=position, direction=direction),
        "stairs": dict(rise=rise, run=run, count=count, start=start, direction=direction),
        "ditch": dict(width=width, depth=0.2 if depth is None else depth, position=position, direction=direction),
        "gap": dict(width=width, depth=1.0 if depth is None else depth, position=position, direction=direction),
    }.get(kind, {})
    check_output_path(output, "output")  # before the work, not after it
    terrain = generators.make(kind, **common, **params)
    terrain.save(output)
    rows, cols = terrain.shape
    typer.echo(f"wrote {output}: {kind}, {rows} x {cols} cells at {terrain.resolution:g} m")


# ------------------------------------------------------------------ import / show (terrain.io)
def _numbers(text: str | None, name: str, counts: tuple[int, ...]) -> list[float] | None:
    """Parse 'a,b,c' into floats, checking how many there are; None stays None."""
    from ..errors import InputError

    if text is None:
        return None
    try:
        vals = [float(t) for t in text.replace(" ", ",").split(",") if t]
    except ValueError:
        raise InputError(f"{name} must be comma-separated numbers, got {text!r}") from None
    if len(vals) not in counts:
        raise InputError(f"{name} needs {' or '.join(map(str, counts))} comma-separated numbers, got {len(vals)} ({text!r})")
    return vals


def _tiling(text: str) -> tuple[int, int]:
    from ..errors import InputError

    parts = text.lower().split("x")
    try:
        nx, ny = (int(p) for p in parts)
    except ValueError:
        raise InputError(f"--tile must look like 3x3 (tiles along x, along y), got {text!r}") from None
    if nx < 1 or ny < 1:
        raise InputError(f"--tile must be at least 1x1, got {text!r}")
    return nx, ny


def _floor(text: str | None, tiles: tuple[int, int]):
    """``--floor`` as `terrain.io.meshes.mesh_dem` takes it: None, "lowest" or a height, m."""
    from ..errors import InputError

    if text is None:
        return "lowest" if tiles != (1, 1) else None  # a tiled arena stands on a floor
    if text.strip().lower() in ("none", "lowest"):
        return None if text.strip().lower() == "none" else "lowest"
    try:
        z = float(text)
    except ValueError:
        z = math.nan
    if not (math.isfinite(z) and abs(z) <= 1e6):
        raise InputError(f"--floor must be a height in m (|z| <= 1e6), 'lowest' or 'none', got {text!r}")
    return z


def _sensor_transform(transform, key, poses, stamp, max_gap):
    """The rigid sensor-to-terrain transform of a cloud from --transform/--key and --poses/--stamp
    (4 x 4), or None."""
    from ..errors import InputError
    from ..terrain.io.transforms import compose_transforms, pose_at_stamp, transform_from_text

    matrix = None
    if key is not None and transform is None:
        raise InputError("--key names a matrix in a --transform file; give --transform FILE too")
    if transform is not None:
        matrix = transform_from_text(transform, key)
    if poses is not None:
        if stamp is None:
            raise InputError("--poses needs --stamp (the scan's time, s)")
        pose = pose_at_stamp(poses, stamp, max_gap)
        # a log of base poses and the sensor's calibration: sensor -> base (calibration), then
        # base -> world (pose); alone, the poses are the sensor's
        matrix = pose if matrix is None else compose_transforms(pose, matrix)
    elif stamp is not None:
        raise InputError("--stamp needs --poses (a CSV of stamp, T00..T23)")
    return matrix


def _mesh_layers(source: Path, resolution: float, tiles, pitch, floor):
    """A mesh file's `DemLayers`, tiled and stood on its floor, saying how many cells the floor took."""
    from ..terrain.io.meshes import mesh_dem

    got = mesh_dem(source, resolution, tile=tiles, pitch=pitch, floor=floor)
    if got.floor_cells:
        typer.echo(f"{got.floor_cells} cells under no face set to the floor at z = {got.floor:.3f} m "
                   "(--floor none keeps them unknown)")
    return got.layers


def _pick_bag_message(source: Path, topic, layer, index, stamp, poses):
    """The bag message `terrain import` reads, and its kind (``"cloud"`` or ``"gridmap"``)."""
    from ..errors import InputError
    from ..terrain.io.ros.bags import describe_topics, list_topics
    from ..terrain.io.ros.dems import read_bag_message

    if topic is None:
        raise InputError(f"{source} is a bag: choose a topic with --topic; it holds: "
                         f"{describe_topics(list_topics(source))}")
    if poses is not None and stamp is not None:
        raise InputError("with a bag and --poses, the message's own stamp finds the pose: drop --stamp "
                         "(pick the message with --index)")
    picked = read_bag_message(source, topic, stamp=stamp, index=index)
    kind = "cloud" if picked.msgtype.endswith("PointCloud2") else "gridmap"
    if kind == "cloud" and layer is not None:
        raise InputError(f"--layer applies to GridMap messages; {topic} holds {picked.msgtype}")
    return picked, kind


@app.command("import")
def import_(
    source: Path = typer.Argument(..., help="point cloud (.pcd .ply .las .laz .xyz .csv .npz), mesh (.obj .stl .ply "
                                            ".dae), scene of placed meshes (.yaml), DEM (.tif .png .npz), or ROS bag "
                                            "(.bag, ROS 2 folder, .mcap) with --topic"),
    output: Path = typer.Option(..., "-o", "--output", help="DEM file to write (.npz keeps counts/filled layers; .tif)"),
    resolution: float = typer.Option(0.05, "-r", "--resolution", help="cell size, m (PNG: metres per pixel)"),
    transform: str = typer.Option(None, help="cloud: rigid sensor-to-terrain transform: 12/16 numbers (row-major "
                                             "3x4/4x4) or a YAML/JSON file"),
    transform_key: str = typer.Option(None, "--key", help="key of the matrix in the --transform file "
                                                          "(e.g. T_base_link__os_sensor)"),
    poses: Path = typer.Option(None, help="cloud: CSV of poses (stamp, T00..T23); use the one nearest --stamp. "
                                          "With --transform they are the base's poses: world = pose x transform"),
    stamp: float = typer.Option(None, help="time of the scan, s (with --poses); bag: take the message nearest it"),
    max_gap: float = typer.Option(None, help="largest accepted time to the nearest pose, s"),
    crop: str = typer.Option(None, help="cloud: keep x_min,x_max,y_min,y_max[,z_min,z_max] (m, after the transform)"),
    min_range: float = typer.Option(0.0, help="cloud: drop points nearer the sensor than this, m (the robot's body)"),
    max_range: float = typer.Option(None, help="cloud: drop points farther from the sensor than this, m"),
    statistic: str = typer.Option("max", help="cloud: per-cell height: max, mean, median, min or a percentile pNN"),
    outliers: str = typer.Option(None, help="cloud: statistical outlier removal 'neighbors,std_ratio', e.g. 8,2"),
    max_hole: float = typer.Option(0.0, help="fill unknown regions up to this width, m (0: none; wider stay unknown)"),
    min_points: int = typer.Option(1, help="cloud: cells with fewer points are unknown"),
    method: str = typer.Option("bin", help="cloud: bin (binning) or svm (one-class SVM surface, the paper's)"),
    svm_nu: float = typer.Option(0.05, help="svm: slack nu in (0, 1]"),
    svm_sigma: float = typer.Option(0.2, help="svm: Gaussian kernel width, m"),
    svm_surface: str = typer.Option("mid", help="svm: mid (middle of the level-set shell) or top"),
    svm_max_points: int = typer.Option(3000, help="svm: points fitted (random subsample)"),
    seed: int = typer.Option(0, help="svm: subsample seed"),
    tile: str = typer.Option("1x1", help="mesh: repeat the tile NXxNY times, e.g. 3x3"),
    pitch: float = typer.Option(None, help="mesh: tile spacing, m (default: the tile's footprint)"),
    floor: str = typer.Option(None, help="mesh: height of the floor under cells no face covers, m, 'lowest' (the "
                                         "mesh's lowest vertex) or 'none' (they stay unknown); default: lowest "
                                         "with --tile, none without"),
    height_range: str = typer.Option(None, help="PNG heightmap: z_min,z_max of black and white, m"),
    png: Path = typer.Option(None, "--png", help="also write a shaded-relief PNG here"),
    topic: str = typer.Option(None, "--topic", help="bag: topic of grid_map_msgs/GridMap or sensor_msgs/PointCloud2"),
    layer: str = typer.Option(None, "--layer", help="bag GridMap: the height layer (default elevation); the "
                                                    "others are kept as extra layers"),
    index: int = typer.Option(None, "--index", help="bag: take the topic's K-th message (0 first, -1 last; "
                                                    "default: the last)"),
):
    """Turn a point cloud, mesh, raster or ROS bag message into a DEM (heights + per-cell counts + fill mask)."""
    from ..errors import InputError
    from ..terrain.io.formats import find_format
    from ..terrain.io.importer import check_cloud_options, import_terrain, source_kind
    from ..terrain.io.ros.bags import is_bag

    if resolution <= 0:
        raise InputError(f"--resolution must be > 0 m, got {resolution:g}")
    # the cloud options before any data is read (their defaults pass for every kind of source)
    check_cloud_options(crop=_numbers(crop, "--crop", (4, 6)), min_range=min_range, max_range=max_range,
                        outliers=_numbers(outliers, "--outliers", (2,)), statistic=statistic, max_hole=max_hole,
                        min_points=min_points, method=method, svm_nu=svm_nu, svm_sigma=svm_sigma,
                        svm_surface=svm_surface, svm_max_points=svm_max_points)
    # a format that keeps the import's counts and filled layers
    find_format(output, "dem", "--output", writing=True, accept=lambda f: f.complete)
    check_output_path(output, "output")
    picked = None
    if is_bag(source):
        picked, kind = _pick_bag_message(source, topic, layer, index, stamp, poses)
        # --stamp picked the message; with --poses the message's stamp finds the pose
        stamp = picked.stamp if poses is not None else None
    else:
        given = [name for name, value in (("--topic", topic), ("--layer", layer), ("--index", index)) if value is not None]
        if given:
            raise InputError(f"{', '.join(given)}: for ROS bags only (.bag, a ROS 2 folder, .mcap); {source.name} is not one")
        kind = source_kind(source)
    matrix = _sensor_transform(transform, transform_key, poses, stamp, max_gap)
    options = {}
    if kind == "cloud":
        options = dict(transform=matrix, crop=_numbers(crop, "--crop", (4, 6)), min_range=min_range,
                       max_range=max_range, statistic=statistic, max_hole=max_hole, min_points=min_points,
                       method=method, svm_nu=svm_nu, svm_sigma=svm_sigma, svm_surface=svm_surface,
                       svm_max_points=svm_max_points, rng=seed,
                       outliers=_numbers(outliers, "--outliers", (2,)))
    else:
        _no_cloud_options(source, kind, {"--transform/--poses": matrix is not None, "--crop": crop is not None,
                                         "--min-range": min_range != 0, "--max-range": max_range is not None,
                                         "--outliers": outliers is not None, "--method": method != "bin"})
    tiles = _tiling(tile)
    floor_z = _floor(floor, tiles)
    if floor is not None and kind != "mesh":
        raise InputError(f"--floor applies to meshes; {source.name} is a {kind}")
    hr = _numbers(height_range, "--height-range", (2,))
    extra = {}
    if picked is not None:
        if tiles != (1, 1) or pitch is not None or hr is not None:
            raise InputError("--tile, --pitch and --height-range do not apply to bag messages")
        layers, extra = _bag_layers(source, topic, picked, kind, resolution, options, layer)
    elif kind == "mesh":
        layers = _mesh_layers(source, resolution, tiles, pitch, floor_z)
    else:
        layers = import_terrain(source, resolution, tile=tiles, pitch=pitch, height_range=hr, **options)
    if kind != "cloud" and max_hole > 0:
        from ..terrain.clouds import DemLayers, fill_holes
        from ..terrain.dem import Terrain

        h, filled = fill_holes(layers.terrain.heights, layers.terrain.resolution, max_hole)
        layers = DemLayers(Terrain(h, layers.terrain.resolution, layers.terrain.origin), layers.counts,
                           layers.filled | filled)
    _write_import(layers, extra, output, png, f"{kind} {source.name}", source.name)


def _no_cloud_options(source: Path, kind: str, given: dict) -> None:
    """Refuse the cloud-only options set (``given``: option -> set or not) for a source of another ``kind``."""
    from ..errors import InputError

    named = [k for k, v in given.items() if v]
    if named:
        raise InputError(f"{', '.join(named)} apply to point clouds; {source.name} is a {kind}")


def _bag_layers(source: Path, topic: str, picked, kind: str, resolution: float, options: dict, layer):
    """The `DemLayers` of a bag message and its extra GridMap layers ({} for a cloud)."""
    from ..errors import InputError
    from ..terrain.io.importer import points_to_dem
    from ..terrain.io.ros.dems import dem_from_gridmap, points_from_bag_message

    if kind == "cloud":
        try:
            return points_to_dem(points_from_bag_message(picked), resolution, **options), {}
        except InputError as exc:
            raise InputError(f"{source} {topic}: {exc}") from None
    from_gridmap = dem_from_gridmap(picked, layer or "elevation")
    typer.echo(f"{source} {topic}: message {picked.index + 1} of {picked.count}, stamp {picked.stamp:.6f} s, "
               f"frame {from_gridmap.gridmap.frame_id or '(none)'}, layers {', '.join(from_gridmap.gridmap.layers)}"
               + (" (rotated map resampled to the frame's axes)" if from_gridmap.gridmap.resampled else ""))
    return from_gridmap.dem, from_gridmap.extra


def _write_import(layers, extra: dict, output: Path, png, what: str, name: str) -> None:
    """Save the imported DEM (with its layers and ``extra``) to ``output`` and say what it holds;
    with ``png``, its shaded relief too."""
    import numpy as np

    from ..terrain.io import save_terrain

    terrain = layers.terrain
    save_terrain(terrain, output, layers={**layers.layers(), **extra})
    rows, cols = terrain.shape
    typer.echo(f"wrote {output}: {what} -> {rows} x {cols} cells at {terrain.resolution:g} m, "
               f"heights [{np.nanmin(terrain.heights):.3f}, {np.nanmax(terrain.heights):.3f}] m, "
               f"{terrain.unknown_fraction:.1%} unknown, {int(layers.filled.sum())} cells filled")
    if png is not None:
        from ..viz.relief import save_relief_png

        save_relief_png(terrain, png, title=f"{name}: {rows} x {cols} cells at {terrain.resolution:g} m")
        typer.echo(f"wrote {png}")


@app.command("export")
def export(
    dem: Path = typer.Argument(..., help="DEM file (.npz keeps its extra layers, .tif, .png)"),
    bag: Path = typer.Option(..., "--bag", help="bag to write: .bag (ROS 1), .mcap or a folder name (ROS 2)"),
    ros: int = typer.Option(None, "--ros", help="1 or 2 (checked against the name; default: by the name)"),
    topic: str = typer.Option("/grid_map", "--topic", help="topic of the GridMap message"),
    layer: str = typer.Option("elevation", "--layer", help="name of the height layer"),
    frame: str = typer.Option("map", "--frame", help="frame_id of the message header"),
    stamp: float = typer.Option(0.0, "--stamp", help="header and bag time, s since the epoch"),
    resolution: float = typer.Option(None, help="PNG heightmaps without stored metadata: metres per pixel"),
    height_range: str = typer.Option(None, help="PNG heightmaps without stored metadata: z_min,z_max, m"),
):
    """Write a DEM as one grid_map_msgs/GridMap message (every extra layer of a .npz comes along)."""
    from ..errors import InputError
    from ..terrain.io import load_dem_layers
    from ..terrain.io.npz import read_npz_layers
    from ..terrain.io.ros.dems import write_dem_bag

    layers = load_dem_layers(dem, resolution=resolution, height_range=_numbers(height_range, "--height-range", (2,)))
    extra = read_npz_layers(dem) if dem.suffix.lower() == ".npz" else layers.layers()
    if stamp < 0:
        raise InputError(f"--stamp must be >= 0 s, got {stamp:g}")
    out = write_dem_bag(bag, layers.terrain, extra, topic=topic, layer=layer, frame_id=frame, stamp=stamp, ros=ros)
    rows, cols = layers.terrain.shape
    typer.echo(f"wrote {out}: {topic} grid_map_msgs/GridMap, {cols} x {rows} cells (x by y) at "
               f"{layers.terrain.resolution:g} m, layers {', '.join([layer, *extra])}, frame {frame}")


def _show_bag(source: Path, topic: str | None, layer: str | None, index: int | None, stamp: float | None):
    """The DEM of a GridMap message and the lines that describe the message."""
    from ..errors import InputError
    from ..terrain.io.ros.bags import describe_topics, list_topics
    from ..terrain.io.ros.dems import dem_from_gridmap, read_bag_message

    if topic is None:
        raise InputError(f"{source} is a bag: choose a GridMap topic with --topic; it holds: "
                         f"{describe_topics(list_topics(source))}")
    picked = read_bag_message(source, topic, stamp=stamp, index=index)
    got = dem_from_gridmap(picked, layer or "elevation")
    g = got.gridmap
    lines = [f"  message     {picked.index + 1} of {picked.count} on {topic} (ROS {picked.ros}), stamp "
             f"{picked.stamp:.6f} s, frame {g.frame_id or '(none)'}"
             + (", rotated map resampled to the frame's axes" if g.resampled else ""),
             f"  layers      {', '.join(g.layers)} (heights from {got.layer}; basic: {', '.join(g.basic_layers) or '-'})"]
    return got.dem, lines


@app.command("show")
def show(
    dem: Path = typer.Argument(..., help="DEM file (.npz, .tif, .png) or ROS bag (.bag, ROS 2 folder, .mcap)"),
    png: Path = typer.Option(None, "-o", "--png", help="shaded-relief PNG to write (default: DEM name + .png; "
                                                       "a bag: BAG_TOPIC.png in the current folder)"),
    no_png: bool = typer.Option(False, "--no-png", help="print the statistics only"),
    window: float = typer.Option(0.5, help="side of the local windows for slope/roughness statistics, m"),
    resolution: float = typer.Option(None, help="PNG heightmaps without stored metadata: metres per pixel"),
    height_range: str = typer.Option(None, help="PNG heightmaps without stored metadata: z_min,z_max, m"),
    as_json: bool = typer.Option(False, "--json", help="print the statistics as JSON"),
    topic: str = typer.Option(None, "--topic", help="bag: GridMap topic"),
    layer: str = typer.Option(None, "--layer", help="bag: height layer (default elevation)"),
    index: int = typer.Option(None, "--index", help="bag: the topic's K-th message (default: the last)"),
    stamp: float = typer.Option(None, "--stamp", help="bag: the message nearest this time, s"),
):
    """Print a DEM's size, resolution, heights, unknown fraction, slope, roughness and layers; draw it."""
    import json

    from ..errors import InputError
    from ..terrain.io import load_dem_layers
    from ..terrain.summary import terrain_summary

    if not 0 < window <= 1e6:  # NaN fails too; 1e308 would overflow the window count
        raise InputError(f"--window must be > 0 m and <= 1e6 m, got {window:g}")
    if resolution is not None and not 0 < resolution <= 1e4:
        raise InputError(f"--resolution must be > 0 m, got {resolution:g}")
    from ..terrain.io.ros.bags import is_bag

    bag_lines = []
    if is_bag(dem):
        layers, bag_lines = _show_bag(dem, topic, layer, index, stamp)
    else:
        given = [n for n, v in (("--topic", topic), ("--layer", layer), ("--index", index), ("--stamp", stamp))
                 if v is not None]
        if given:
            raise InputError(f"{', '.join(given)}: for ROS bags only; {dem.name} is not one")
        layers = load_dem_layers(dem, resolution=resolution,
                                 height_range=_numbers(height_range, "--height-range", (2,)))
        if dem.suffix.lower() == ".npz":
            from ..terrain.io.npz import read_npz_layers

            names = list(read_npz_layers(dem))
            bag_lines = [f"  layers      heights{', ' if names else ''}{', '.join(names)}"]
    terrain = layers.terrain
    info = terrain_summary(terrain, window)
    info["filled_cells"] = int(layers.filled.sum())
    if not no_png:
        if png is None and is_bag(dem):
            # a bag's picture goes to the current folder, named after the bag and topic, never into the bag's folder
            png = Path(f"{dem.stem}{topic.replace('/', '_')}.png")
        elif png is None:
            png = dem.with_name(dem.stem + ("_relief.png" if dem.suffix.lower() == ".png" else ".png"))
        check_output_path(png, "--png")
        from ..viz.relief import save_relief_png

        save_relief_png(terrain, png, title=f"{dem.name}: {info['rows']} x {info['cols']} cells at {info['resolution']:g} m")
        info["png"] = str(png)
    if as_json:
        typer.echo(json.dumps(info, indent=2))
        return

    def fmt(stats, unit, scale=1.0):
        if stats["median"] is None:
            return "n/a (no complete window)"
        return (f"median {stats['median'] * scale:.3g} {unit}, p90 {stats['p90'] * scale:.3g} {unit}, "
                f"max {stats['max'] * scale:.3g} {unit}")

    x0, x1, y0, y1 = info["bounds"]
    typer.echo(f"{dem}")
    typer.echo(f"  size        {info['rows']} x {info['cols']} cells, {info['size_x']:.3f} x {info['size_y']:.3f} m; "
               f"x [{x0:.3f}, {x1:.3f}], y [{y0:.3f}, {y1:.3f}] m")
    typer.echo(f"  resolution  {info['resolution']:g} m")
    typer.echo(f"  heights     [{info['height_min']:.3f}, {info['height_max']:.3f}] m")
    typer.echo(f"  unknown     {info['unknown_fraction']:.1%} of cells ({info['filled_cells']} cells filled)")
    if info["slope_deg"] is not None:
        typer.echo(f"  plane       slope {info['slope_deg']:.2f} deg, roughness {info['roughness']:.4f} m (whole DEM)")
    typer.echo(f"  local slope      {fmt(info['local_slope_deg'], 'deg')}  ({info['window']:g} m windows, "
               f"{info['local_windows']})")
    typer.echo(f"  local roughness  {fmt(info['local_roughness'], 'm')}")
    for line in bag_lines:
        typer.echo(line)
    if "png" in info:
        typer.echo(f"wrote {info['png']}")
