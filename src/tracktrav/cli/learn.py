"""`tracktrav learn` (dataset, regression, Fig. 9, timings) and `tracktrav predict`."""

from __future__ import annotations

import json
import math
import sys
import warnings
from pathlib import Path

import typer

from ._state import check_coordinate, check_yaw_deg


def _console():
    from rich.console import Console

    return Console(width=110)


def learn_command(
    output: Path = typer.Option(..., "-o", "--output", help="dataset folder (created; rerun to resume)"),
    robot: str = typer.Option("talos", "--robot", help="preset name or robot .yaml file"),
    samples: int = typer.Option(5000, "--samples", help="number of random patches (the paper: 5000)"),
    method: str = typer.Option("physics", "--method", help="physics or quasistatic"),
    engine: str = typer.Option("local", "--engine", help="local (process pool) or ray"),
    address: str = typer.Option(None, "--address", help="Ray cluster address host:port or 'auto' "
                                "(default: start a local Ray instance)"),
    workers: int = typer.Option(None, "--workers", help="worker processes / Ray CPUs (default: all cores; "
                                "quasistatic on the local engine: this process, its kernels use all cores)"),
    seed: int = typer.Option(0, "--seed", help="seed; the same seed gives the same dataset"),
    sampler: str = typer.Option("sobol", "--sampler", help="sobol, halton or uniform"),
    slope_max: float = typer.Option(25.0, "--slope-max", help="top of the slope range, degrees (< 60)"),
    roughness_max: float = typer.Option(0.20, "--roughness-max",
                                        help="top of the roughness range, m (<= half the robot's reach)"),
    corr_min: float = typer.Option(0.05, "--corr-min", help="smallest correlation length, m"),
    corr_max: float = typer.Option(0.30, "--corr-max", help="largest correlation length, m"),
    resolution: float = typer.Option(0.05, "--resolution", help="patch cell size, m"),
    data_format: str = typer.Option("parquet", "--format", help="parquet or csv"),
    chunk: int = typer.Option(None, "--chunk", help="samples per written chunk (default: about 50 chunks, "
                              "128 to 8192 samples each)"),
    figure: bool = typer.Option(True, "--figure/--no-figure", help="write fig9.png (needs the viz extra)"),
    repair: bool = typer.Option(False, "--repair", help="move unreadable chunks into damaged/ and recompute "
                                "their rows"),
    ceiling_groups: int = typer.Option(None, "--ceiling-groups", help="groups of patches sharing nominal "
                                       "slope, roughness and heading for the noise ceiling (default: samples "
                                       "/ 40, 2 to 128; 0: skip it)"),
    ceiling_replicates: int = typer.Option(8, "--ceiling-replicates", help="patches per noise-ceiling group"),
    band_levels: tuple[float, float] = typer.Option((0.1, 0.9), "--band-levels", help="quantile levels LOW "
                                                    "HIGH of the calibrated band, 0 < LOW < HIGH < 1"),
):
    """Learn the robot's mobility: assess it on random patches, regress G, O, A and flipper angles."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    from ..errors import require
    from ..learn.calibration import check_band_levels
    from ..learn.patches import FeatureRanges
    from ..learn.run import learn
    from ..robot import load_robot

    levels = check_band_levels(band_levels)
    if figure:
        require("matplotlib", "viz")  # fail before the long run, not after it
    model = load_robot(robot)
    ranges = FeatureRanges(slope=(0.0, math.radians(slope_max)), roughness=(0.0, roughness_max),
                           correlation_length=(corr_min, corr_max))
    console = _console()
    with Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                  TimeRemainingColumn(), console=console, transient=False) as bar:
        job = bar.add_task(f"{model.name} / {method} / {engine}", total=samples)

        def progress(done, total):
            bar.update(job, completed=done, total=total)

        try:
            result = learn(model, output, samples, method=method, engine=engine, address=address,
                           workers=workers, seed=seed, sampler=sampler, ranges=ranges, resolution=resolution,
                           format=data_format, chunk_size=chunk, figure=figure, repair=repair, progress=progress,
                           ceiling_groups=ceiling_groups, ceiling_replicates=ceiling_replicates,
                           band_levels=levels)
        except KeyboardInterrupt:
            done = int(bar.tasks[0].completed) if bar.tasks else 0
            print(f"interrupted: {done} of {samples} samples are saved in {output}; rerun the same command to "
                  "resume", file=sys.stderr)
            raise
    if result.figure is not None:
        from ..viz.learn import plot_mobility

        result.paths["figure"] = output / "fig9.png"
        plot_mobility(result.figure, result.paths["figure"])
    _print_learn_report(console, result, samples, levels)

def predict_command(
    terrain: Path = typer.Argument(..., help="DEM file (.npz, or any format `terrain import` reads)"),
    model_file: Path = typer.Option(..., "--model", help="model.json written by `tracktrav learn`"),
    x: float = typer.Option(None, "--x", help="x of the state, m (world)", callback=check_coordinate),
    y: float = typer.Option(None, "--y", help="y of the state, m (world)", callback=check_coordinate),
    yaw: float = typer.Option(0.0, "--yaw", help="yaw of the state, degrees", callback=check_yaw_deg),
    robot: str = typer.Option(None, "--robot", help="check the model was trained for this robot"),
    as_json: bool = typer.Option(False, "--json", help="print exactly one JSON object on stdout"),
    whole_map: bool = typer.Option(False, "--map", help="answer over the whole DEM: a cost map like `tracktrav "
                                   "map` (-o OUT.npz) with the band as extra layers"),
    output: Path = typer.Option(None, "-o", "--output", help="--map: the map file to write (.npz)"),
    yaws: int = typer.Option(16, "--yaws", help="--map: number of headings, evenly spaced from 0 deg"),
    stride: int = typer.Option(1, "--stride", help="--map: terrain cells per map cell"),
    compare: Path = typer.Option(None, "--compare", help="--map: a solver's cost map of the same DEM, stride "
                                 "and yaws (`tracktrav map`) to compare with cell by cell"),
    png: Path = typer.Option(None, "--png", help="--map: draw the learnt map's --layer (beside the --compare "
                             "map's) to this PNG"),
    layer: str = typer.Option("worst_C", "--layer", help="--map --png: the layer drawn"),
):
    """Predicted costs and flipper angles (with their band) from a learnt mobility model, at one state
    or (--map) over the whole DEM."""
    from ..errors import InputError
    from ..learn.model import load_model
    from ..learn.predict import OutOfRangeWarning, predict
    from ..robot import load_robot
    from ..terrain import Terrain

    if whole_map:
        _predict_map(terrain, model_file, robot, output, yaws, stride, compare, png, layer, as_json)
        return
    given = [name for name, v in (("-o", output), ("--compare", compare), ("--png", png)) if v is not None]
    if given:
        raise InputError(f"{', '.join(given)} appl{'ies' if len(given) == 1 else 'y'} to --map only")
    if x is None or y is None:
        raise InputError("give the state with --x and --y (metres), or --map -o OUT.npz for the whole DEM")
    model = load_model(model_file, load_robot(robot) if robot else None)
    dem = Terrain.load(terrain)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", OutOfRangeWarning)
        p = predict(model, dem, x, y, math.radians(yaw))
    for w in caught:
        if issubclass(w.category, OutOfRangeWarning):
            print(f"tracktrav: warning: {w.message}", file=sys.stderr)
    if not p.valid[0]:
        raise InputError(f"state (x={x:g}, y={y:g}) is too near the terrain edge or over unknown cells: the model "
                         f"needs {model.window_half_size:.2f} m of known terrain around it")
    d = p.to_dicts()[0]
    d.update({"robot": model.robot_name, "state": {"x": x, "y": y, "yaw_deg": yaw}})
    if as_json:
        typer.echo(json.dumps(d))
        return
    _print_prediction(d, model.robot_name, x, y, yaw)


def _print_learn_report(console, result, samples: int, levels: tuple[float, float]) -> None:
    """What `tracktrav learn` made: samples and their rate, stages, held-out accuracy and band
    coverage, time per stage and the files written."""
    from ..learn import report
    from ..learn.calibration import band_label

    s = result.stats
    rate = (f" in {s.wall_ms / 1e3:.1f} s, {s.samples_per_s:.1f} samples/s; after the first chunk's warm-up of "
            f"{s.first_chunk_ms / 1e3:.1f} s: {s.steady_samples_per_s:.1f} samples/s") if s.written else ""
    console.print(f"samples: {samples} ({s.existing} already there, {s.written} evaluated now{rate})")
    for line in report.stage_lines(s) if s.written else []:
        console.print("  " + line, highlight=False)
    console.print(f"valid {result.summary['valid']}, converged {result.summary['converged']}, tipped over or "
                  f"slid off the patch {result.summary['tipped']} (left out of the cost fits)")
    ceiling = result.summary["noise_ceiling"]
    note = (f"; ceiling = 1 - E[Var | slope, roughness, heading] / Var from {ceiling['groups']} groups of "
            f"{ceiling['replicates']} patches, {ceiling['wall_ms'] / 1e3:.1f} s") if ceiling else ""
    console.print(f"held-out accuracy (R2 beside the noise ceiling, MAE{note}):", highlight=False)
    for line in report.accuracy_lines(result.model.metrics):
        console.print("  " + line, highlight=False)
    console.print(f"held-out share inside the calibrated {band_label(levels)} band (target "
                  f"{levels[1] - levels[0]:.2f} +/- 0.05):", highlight=False)
    for line in report.coverage_lines(result.model.metrics):
        console.print("  " + line, highlight=False)
    console.print(f"mean time per stage (ms) on {report.machine_line()}:")
    for line in report.timing_lines(result.summary["timings_ms"]):
        console.print("  " + line, highlight=False)
    for name, path in result.paths.items():
        console.print(f"{name}: {path}")


def _print_prediction(d: dict, robot_name: str, x: float, y: float, yaw: float) -> None:
    """`tracktrav predict` at one state as text: the features, then a table of every target."""
    from rich.table import Table

    f = d["features"]
    console = _console()
    console.print(f"{robot_name} at x {x:g} m, y {y:g} m, yaw {yaw:g} deg: slope {f['slope_deg']:.2f} deg, "
                  f"aspect {f['aspect_deg']:.1f} deg, roughness {f['roughness']:.4f} m, heading to slope "
                  f"{f['heading_deg']:.1f} deg" + ("" if d["in_range"] else "  (outside the training ranges)"))
    table = Table("target", "mean", "spread (std)", "10 %", "90 %")
    for name, v in d["predictions"].items():
        table.add_row(name, f"{v['mean']:.4g}", f"{v['spread']:.3g}", f"{v['low']:.4g}", f"{v['high']:.4g}")
    console.print(table)


def register(app: typer.Typer) -> None:
    """Add the top-level learn/predict commands to ``app``."""
    app.command("learn")(learn_command)
    app.command("predict")(predict_command)


def _predict_map(terrain_path, model_file, robot, output, yaws, stride, compare, png, layer, as_json) -> None:
    """`tracktrav predict --map`: every input is checked before anything is computed or written."""
    import time

    from .._files import check_output_path
    from ..errors import InputError
    from ..learn.model import load_model
    from ..learn.predict_map import check_comparable, compare_maps, predict_map
    from ..maps import CostMap
    from ..maps.grid import check_count, yaw_headings
    from ..robot import load_robot
    from ..terrain import Terrain

    if output is None:
        raise InputError("--map needs -o OUT.npz, the map file to write")
    from ..maps.io import map_output_format

    map_output_format(output, "the learnt cost map", whole=True)  # one that holds every layer
    check_output_path(output, "output")
    if png is not None:
        if png.suffix.lower() != ".png":
            raise InputError(f"--png {png} must be a .png file")
        check_output_path(png, "--png")
        from ..errors import require

        require("matplotlib", "viz")
    n_yaw, stride = len(yaw_headings(yaws)), check_count(stride, "stride")
    model = load_model(model_file, load_robot(robot) if robot else None)
    dem = Terrain.load(terrain_path)
    solver = None
    if compare is not None:
        solver = CostMap.load(compare)
        if solver.robot != model.robot_name:
            raise InputError(f"the cost map to compare is for robot {solver.robot}, the model for "
                             f"{model.robot_name}: compare maps of the same robot")
        shape = ((dem.shape[0] - 1) // stride + 1, (dem.shape[1] - 1) // stride + 1)
        check_comparable(shape, dem.resolution * stride, dem.origin, n_yaw, solver)
    start = time.perf_counter()
    cm = predict_map(model, dem, yaws=n_yaw, stride=stride)
    seconds = time.perf_counter() - start
    cm.save(output)
    states = int(cm.fits.sum()) * cm.n_yaw
    valid = int(cm.rest.sum())
    import numpy as np

    inside = int(np.nansum(cm.layers["in_range"]))
    summary = {"output": str(output), "robot": model.robot_name, "cells": list(cm.shape), "yaws": cm.n_yaw,
               "states": states, "valid": valid, "in_range": inside, "wall_ms": 1e3 * seconds,
               "states_per_s": states / seconds if seconds > 0 else None}
    if solver is not None:
        summary["compare"] = {"map": str(compare), "targets": compare_maps(cm, solver)}
    if png is not None:
        from ..viz.maps import compare_png, costmap_png

        if solver is not None:
            compare_png(cm, solver, png, layer=layer, terrain=dem)
        else:
            costmap_png(cm, layer, png, terrain=dem, yaw_index=0 if layer in cm.layers else None)
        summary["png"] = str(png)
    if as_json:
        typer.echo(json.dumps(summary))
        return
    typer.echo(f"wrote {output}: {cm.shape[0]} x {cm.shape[1]} cells at {cm.resolution:g} m x {cm.n_yaw} yaws "
               f"({model.robot_name}, learnt); {states} states where the window fits in {seconds:.2f} s "
               f"({states / max(seconds, 1e-9):,.0f} states/s), {valid} valid, {inside} inside the training ranges")
    if solver is not None:
        typer.echo(f"against {compare} ({solver.method}), states valid in both:")
        for t, m in summary["compare"]["targets"].items():
            typer.echo(f"  {t}: {m['states']} states, R2 {m['r2']:.3f}, MAE {m['mae']:.4g}, "
                       f"share inside the learnt band {m['band_coverage']:.2f}")
    if png is not None:
        typer.echo(f"wrote {png}")
