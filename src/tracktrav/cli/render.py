"""`tracktrav render`: a picture of the stable state, the paper's Fig. 4 stages and Fig. 5 curves."""

from __future__ import annotations

from pathlib import Path

import typer

from ..errors import InputError
from ._state import StateArgs, state_command


def _png(path: Path, what: str) -> Path:
    from .._files import check_output_path

    if path.suffix.lower() != ".png":
        raise InputError(f"{what} {path} must be a .png file")
    return check_output_path(path, what)


def register(app: typer.Typer) -> None:
    """Add the `render` command to ``app``."""

    @app.command("render")
    @state_command
    def render_command(
        state: StateArgs,
        output: Path = typer.Option(..., "-o", "--output", help="PNG to write"),
        stages: bool = typer.Option(False, "--stages", help="draw the paper's Fig. 4 instead: Algorithm 1 and 2 "
                                                             "snapshots (physics)"),
        convergence: Path = typer.Option(None, "--convergence", help="also write the paper's Fig. 5 (speeds of "
                                                                      "Algorithm 1 against time) to this PNG"),
        azimuth: float = typer.Option(-125.0, help="camera bearing from the robot's heading, degrees CCW "
                                                  "(0 front, 90 left, 180 behind)"),
        elevation: float = typer.Option(25.0, help="camera elevation above the horizon, degrees"),
        width: int = typer.Option(None, help="pixels of the scene (default 960, 560 per panel with --stages)"),
        height: int = typer.Option(None, help="pixels of the scene (default 640, 400 per panel with --stages)"),
        zoom: float = typer.Option(1.0, help="> 1 brings the camera closer"),
        backend: str = typer.Option("auto", help="auto (OpenGL when it starts, else matplotlib), opengl or matplotlib"),
    ):
        """Picture of the robot in its stable state: contacts, tip-over axes and normals, CoM, gravity, costs."""
        from ..options import AssessOptions
        from ..viz.render import BACKENDS, View, render_png, stages_png

        if backend not in BACKENDS:
            raise InputError(f"--backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
        _png(output, "output")
        if convergence is not None:
            _png(convergence, "--convergence")
        if (stages or convergence is not None) and state.method != "physics":
            raise InputError("--stages and --convergence show Algorithm 1 and 2, which only --method physics runs")
        default_size = (560, 400) if stages else (960, 640)
        for name, value in (("--width", width), ("--height", height)):
            if value is not None and not 16 <= value <= 8192:
                raise InputError(f"{name} must be a whole number of pixels in [16, 8192], got {value}")
        for name, value, low, high in (("--azimuth", azimuth, -360.0, 360.0), ("--elevation", elevation, -90.0, 90.0),
                                       ("--zoom", zoom, 0.01, 100.0)):
            if not low <= value <= high:  # NaN fails too
                raise InputError(f"{name} must be a number in [{low:g}, {high:g}], got {value:g}")
        view = View(azimuth_deg=azimuth, elevation_deg=elevation,
                    width=default_size[0] if width is None else width,
                    height=default_size[1] if height is None else height, zoom=zoom)
        options = AssessOptions()
        dem, model, result = state.assess(options)
        draw = stages_png if stages else render_png
        picture = draw(dem, model, result, output, view=view, backend=backend)
        if picture.fallback_reason:
            typer.echo(f"note: {picture.fallback_reason}; drawn with matplotlib instead", err=True)
        typer.echo(f"wrote {picture.path} ({picture.backend}, {picture.wall_ms / 1e3:.2f} s)")
        if convergence is not None:
            from ..viz.convergence import convergence_png

            typer.echo(f"wrote {convergence_png(result, convergence, options)}")
