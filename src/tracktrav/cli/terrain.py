"""`tracktrav terrain ...`: make synthetic DEMs (and, with the io layer, import and show them)."""

from __future__ import annotations

import math
from pathlib import Path

import typer

from ..terrain import generators

app = typer.Typer(no_args_is_help=True, help="Make, import and inspect terrains (DEMs).")


@app.command("make")
def make(
    kind: str = typer.Argument(..., help=f"one of: {', '.join(generators.KINDS)}"),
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
    terrain = generators.make(kind, **common, **params)
    terrain.save(output)
    rows, cols = terrain.shape
    typer.echo(f"wrote {output}: {kind}, {rows} x {cols} cells at {terrain.resolution:g} m")
