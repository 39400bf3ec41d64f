"""`tracktrav assess` and `tracktrav demo`."""

from __future__ import annotations

import json
import math
from pathlib import Path

import typer

from ..errors import InputError
from ._state import StateArgs, state_command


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
    console.print(f"method {d['method']}   status {d['status']}   converged {d['converged']} after {d['steps']} steps")
    if d["reason"]:
        console.print(f"reason {d['reason']}")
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
    @state_command
    def assess_command(
        state: StateArgs,
        as_json: bool = typer.Option(False, "--json", help="print exactly one JSON object on stdout"),
        png: Path = typer.Option(None, "--png", help="also write a picture of the state (as `tracktrav render`)"),
        convergence: Path = typer.Option(None, "--convergence", help="also write the paper's Fig. 5 (speeds of "
                                                                      "Algorithm 1) to this PNG (physics)"),
    ):
        """Stable state and traversability costs of a robot at one state (x, y, yaw)."""
        for option, path in (("--png", png), ("--convergence", convergence)):
            if path is not None and path.suffix.lower() != ".png":
                raise InputError(f"{option} {path} must be a .png file")
            if path is not None:
                from .._files import check_output_path

                check_output_path(path, option)
        if convergence is not None and state.method != "physics":
            raise InputError("--convergence shows Algorithm 1, which only --method physics runs")
        dem, model, result = state.assess()
        if png is not None:
            from ..viz.render import render_png

            render_png(dem, model, result, png)
        if convergence is not None:
            from ..viz.convergence import convergence_png

            convergence_png(result, convergence)
        if as_json:
            typer.echo(json.dumps(result.to_dict()))
        else:
            print_assessment(result)

    @app.command("demo")
    def demo_command(
        robot: str = typer.Option("talos", "--robot", help="preset name or robot .yaml file"),
        method: str = typer.Option("physics", "--method", help="physics or quasistatic"),
        output: Path = typer.Option(Path("demo_output"), "-o", "--output",
                                    help="folder for the pictures (made if missing)"),
        pictures: bool = typer.Option(True, "--pictures/--no-pictures", help="write the gallery of pictures"),
        backend: str = typer.Option("auto", help="pictures: auto, opengl or matplotlib"),
    ):
        """Run the main job on built-in terrains (slopes, a step, stairs, rough ground), print a table
        and write a gallery of pictures like the paper's Fig. 10."""
        import time

        from rich.table import Table

        from ..pipeline import assess
        from ..robot import load_robot
        from ..terrain import generators
        from ..viz.render import BACKENDS
        from ._compile import once_compiled

        model = load_robot(robot)
        if backend not in BACKENDS:
            raise InputError(f"--backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
        if pictures and output.exists() and not output.is_dir():
            raise InputError(f"--output {output} is a file: give a folder for the pictures")
        table = Table("terrain", "yaw deg", "status", "z m", "roll deg", "pitch deg", "flippers deg", "G m", "O",
                      "A", "steps", "ms", title=f"{model.name} ({method})")
        entries, compiling = [], 0.0
        for name, terrain, x, yaw in demo_scenes(generators):
            a, seconds = once_compiled(lambda: assess(terrain, model, x, 0.0, math.radians(yaw), method=method), method)
            compiling += seconds or 0.0
            flips = " ".join(f"{math.degrees(v):.0f}{'' if c else ('L' if lim else '?')}"
                             for v, c, lim in zip(a.flipper_angles, a.flipper_in_contact, a.flipper_at_limit))
            table.add_row(name, f"{yaw:.0f}", a.status, f"{a.z:.3f}", f"{math.degrees(a.roll):.2f}",
                          f"{math.degrees(a.pitch):.2f}", flips, f"{a.G:.3f}", f"{a.O:.4f}", f"{a.A:.3f}",
                          f"{a.steps}{'' if a.converged else '!'}", f"{a.timings['total']:.1f}")
            entries.append((name, terrain, a))
        console = _console()
        console.print(table)
        console.print("flippers: L = stopped at its joint limit without contact; steps: '!' = not converged")
        if compiling:
            console.print(f"one-off compilation of the numba kernels: {compiling:.1f} s (not in the ms column; "
                          "later runs load them from the cache)")
        if not pictures:
            return
        from ..viz.convergence import convergence_png
        from ..viz.gallery import write_gallery
        from ..viz.render import stages_png

        output.mkdir(parents=True, exist_ok=True)
        start = time.perf_counter()
        paths, used = write_gallery(entries, model, output, backend=backend, progress=True)
        if method == "physics":
            name, terrain, a = next(e for e in entries if e[0].startswith("stairs"))
            paths.append(stages_png(terrain, model, a, output / "stairs_stages.png", backend=backend).path)
            name, terrain, a = next(e for e in entries if e[0].endswith("astride"))
            paths.append(convergence_png(a, output / "step_astride_convergence.png"))
        console.print(f"{len(paths)} pictures in {output}/ ({used}, {time.perf_counter() - start:.1f} s):")
        for path in paths:
            console.print(f"  {path}")


def demo_scenes(generators):
    """The demo's built-in scenes: (title, terrain, x of the state, yaw in degrees), y = 0."""
    slope = generators.plane(4.0, 0.05, slope=math.radians(20))
    step = generators.step(4.0, 0.05, height=0.2, position=0.0)
    return [
        ("flat plane", generators.plane(4.0, 0.05), 0.0, 0.0),
        ("20 deg slope, uphill", slope, 0.0, 0.0),
        ("20 deg slope, diagonal", slope, 0.0, 45.0),
        ("20 deg slope, across", slope, 0.0, 90.0),
        ("20 cm step, flippers on it", step, -0.45, 0.0),
        ("20 cm step, astride", step, -0.05, 0.0),
        ("20 cm step, at 30 deg", step, -0.25, 30.0),
        ("rough 5 cm", generators.rough(4.0, 0.05, roughness=0.05, correlation_length=0.2, rng=7), 0.0, 30.0),
        ("stairs 17/29 cm", generators.stairs(4.0, 0.05, rise=0.17, run=0.29, count=5, start=0.3), 0.0, 0.0),
    ]
