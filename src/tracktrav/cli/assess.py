"""`tracktrav assess` and `tracktrav demo`."""

from __future__ import annotations

import json
import math
from pathlib import Path

import typer

from ..errors import InputError
from ..robot import load_robot
from ..terrain import Terrain


def _console():
    from rich.console import Console

    return Console(width=140)


def print_assessment(a, title: str = "") -> None:
    """A readable table of one assessment."""
    from rich.table import Table

    console = _console()
    d = a.to_dict()
    p, dr, t = d["pose"], d["drift"], d["timings_ms"]
    if title:
        console.print(f"[bold]{title}[/bold]")
    console.print(f"method {d['method']}   converged {d['converged']} after {d['steps']} steps")
    console.print(f"pose   x {p['x']:.3f} m   y {p['y']:.3f} m   z {p['z']:.3f} m   roll {p['roll_deg']:.2f} deg   "
                  f"pitch {p['pitch_deg']:.2f} deg   yaw {p['yaw_deg']:.2f} deg")
    console.print(f"drift  dx {dr['dx'] * 1e3:.1f} mm   dy {dr['dy'] * 1e3:.1f} mm   dyaw {dr['dyaw_deg']:.3f} deg")
    if d["flippers"]:
        table = Table("flipper", "angle deg", "in contact", "at limit")
        for f in d["flippers"]:
            table.add_row(f["name"], f"{f['angle_deg']:.2f}", str(f["in_contact"]), str(f["at_limit"]))
        console.print(table)
    min_angle = math.degrees(min(a.tipover_angles, default=math.nan))
    console.print(f"costs  G {a.G:.4f} m   O {a.O:.5f}   A {a.A:.4f}   (min tip-over angle {min_angle:.1f} deg, "
                  f"{len(a.contacts)} contacts, support polygon of {len(a.support_polygon)})")
    console.print("time   " + "   ".join(f"{k} {v:.3f} ms" for k, v in t.items()))


def register(app: typer.Typer) -> None:
    """Add the top-level assess/demo commands to ``app``."""

    @app.command("assess")
    def assess_command(
        terrain: Path = typer.Argument(..., help="DEM file (.npz, or any format `terrain import` reads)"),
        robot: str = typer.Option("talos", "--robot", help="preset name or robot .yaml file"),
        x: float = typer.Option(..., "--x", help="x of the prescribed state, m (world)"),
        y: float = typer.Option(..., "--y", help="y of the prescribed state, m (world)"),
        yaw: float = typer.Option(0.0, "--yaw", help="yaw of the prescribed state, degrees"),
        method: str = typer.Option("physics", "--method", help="physics or quasistatic"),
        as_json: bool = typer.Option(False, "--json", help="print exactly one JSON object on stdout"),
        png: Path = typer.Option(None, "--png", help="also write a picture of the state (as `tracktrav render`)"),
    ):
        """Stable state and traversability costs of a robot at one state (x, y, yaw)."""
        from ..pipeline import assess

        if png is not None and png.suffix.lower() != ".png":
            raise InputError(f"--png {png} must be a .png file")
        dem, model = Terrain.load(terrain), load_robot(robot)
        result = assess(dem, model, x, y, math.radians(yaw), method=method)
        if png is not None:
            from ..viz.render import render_png

            render_png(dem, model, result, png)
        if as_json:
            typer.echo(json.dumps(result.to_dict()))
        else:
            print_assessment(result)

    @app.command("demo")
    def demo_command(
        robot: str = typer.Option("talos", "--robot", help="preset name or robot .yaml file"),
        method: str = typer.Option("physics", "--method", help="physics or quasistatic"),
    ):
        """Run the main job on built-in terrains (plane, slope, rough patch, stairs) and print a table."""
        from rich.table import Table

        from ..pipeline import assess
        from ..terrain import generators

        model = load_robot(robot)
        scenes = [
            ("flat plane", generators.plane(4.0, 0.05), 0.0),
            ("15 deg slope up", generators.plane(4.0, 0.05, slope=math.radians(15)), 0.0),
            ("15 deg slope across", generators.plane(4.0, 0.05, slope=math.radians(15)), 90.0),
            ("rough 5 cm", generators.rough(4.0, 0.05, roughness=0.05, correlation_length=0.2, rng=7), 30.0),
            ("stairs 17/29 cm", generators.stairs(4.0, 0.05, rise=0.17, run=0.29, count=5, start=0.3), 0.0),
        ]
        table = Table("terrain", "yaw deg", "z m", "roll deg", "pitch deg", "flippers deg", "G m", "O", "A",
                      "steps", "ms", title=f"{model.name} ({method})")
        for name, terrain, yaw in scenes:
            a = assess(terrain, model, 0.0, 0.0, math.radians(yaw), method=method)
            flips = " ".join(f"{math.degrees(v):.0f}{'' if c else ('L' if lim else '?')}"
                             for v, c, lim in zip(a.flipper_angles, a.flipper_in_contact, a.flipper_at_limit))
            table.add_row(name, f"{yaw:.0f}", f"{a.z:.3f}", f"{math.degrees(a.roll):.2f}",
                          f"{math.degrees(a.pitch):.2f}", flips, f"{a.G:.3f}", f"{a.O:.4f}", f"{a.A:.3f}",
                          f"{a.steps}{'' if a.converged else '!'}", f"{a.timings['total']:.1f}")
        console = _console()
        console.print(table)
        console.print("flippers: L = stopped at its joint limit without contact; steps: '!' = not converged")
