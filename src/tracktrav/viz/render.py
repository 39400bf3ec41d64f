"""Pictures of a stable state: the robot on the terrain from a camera that frames it, with its
contacts, tip-over axes and their normals, centre of mass and gravity (`overlays`), and a caption
with the pose and the costs; the paper's Fig. 4 as a grid of Algorithm 1 and 2 snapshots.

MuJoCo's offscreen renderer (`glrender`) draws the scene when an OpenGL backend starts (EGL or
OSMesa); otherwise matplotlib (`mplrender`) draws the same elements. ``backend="auto"`` picks the
first that works and `Picture.backend` says which one did.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._deprecated import renamed_field
from ..errors import InputError, TracktravError, require
from ..terrain.dem import Terrain
from .glrender import Camera, GLUnavailable, PatchPicture
from .overlays import LEGEND, state_overlays

BACKENDS = ("auto", "opengl", "matplotlib")
CAPTION_RGB = (250, 250, 250)


class RenderError(TracktravError, RuntimeError):
    """The asked-for renderer cannot run here."""


@dataclass(frozen=True)
class View:
    """Where the camera looks from, around the robot, and the picture's size.

    azimuth_deg : bearing of the camera from the robot, counter-clockwise from its heading
        (0 = in front of it, 90 = on its left, 180 = behind it).
    elevation_deg : camera height above the horizon, degrees (90 = straight down).
    width, height : pixels of the rendered scene (the caption adds a band below).
    zoom : > 1 brings the camera closer.
    """

    azimuth_deg: float = -125.0  # behind and to the right: the heading points right, away
    elevation_deg: float = 25.0
    width: int = 960
    height: int = 640
    zoom: float = 1.0

    def __post_init__(self):
        if not (isinstance(self.width, int) and isinstance(self.height, int) and 64 <= self.width <= 4096
                and 64 <= self.height <= 4096):
            raise InputError(f"picture size must be 64 to 4096 pixels a side, got {self.width} x {self.height}")
        if not -89.0 <= self.elevation_deg <= 90.0:
            raise InputError(f"elevation must be in [-89, 90] degrees, got {self.elevation_deg:g}")
        if not (np.isfinite(self.azimuth_deg) and np.isfinite(self.zoom) and self.zoom > 0):
            raise InputError(f"azimuth must be a number and zoom > 0, got {self.azimuth_deg!r} and {self.zoom!r}")


@dataclass(frozen=True)
class Picture:
    """A written picture: where, drawn by which backend, and how long it took (``wall_ms``, ms;
    ``seconds`` is its deprecated alias in seconds, for one release)."""

    path: Path
    backend: str
    wall_ms: float
    fallback_reason: str = ""


renamed_field(Picture, "seconds", "wall_ms", "one time unit: milliseconds", scale=1e-3)


def frame_camera(robot, assessment, view: View, fovy_deg: float = 40.0) -> Camera:
    """The camera that frames the robot (its reach around the centre of mass) from ``view``."""
    target = np.asarray(assessment.com, dtype=float)
    distance = 1.15 * robot.reach / math.tan(math.radians(fovy_deg) / 2) / view.zoom
    return Camera(target, assessment.yaw + math.radians(view.azimuth_deg), math.radians(view.elevation_deg), distance,
                  fovy_deg)


#: most DEM cells per side of a picture's terrain; finer DEMs are decimated (a picture needs no more)
MAX_PICTURE_CELLS = 400


def _picture_patch(terrain, assessment, camera: Camera):
    """The terrain the camera can see (clipped by the map, decimated to `MAX_PICTURE_CELLS` a
    side) and the picture model's origin."""
    half = max(camera.distance * 1.2, 1.0)
    patch = terrain.window(assessment.x, assessment.y, half)
    step = -(-max(patch.shape) // MAX_PICTURE_CELLS)
    if step > 1:
        patch = Terrain(patch.heights[::step, ::step], patch.resolution * step, patch.origin)
    known = np.isfinite(patch.heights)
    if not known.any():
        raise InputError(f"the terrain around ({assessment.x:g}, {assessment.y:g}) has no known cell to draw")
    origin = np.array([assessment.x, assessment.y, float(patch.heights[known].min())])
    return patch, origin


class _Renderer:
    """Renders states of one robot on one terrain patch with the chosen backend."""

    def __init__(self, terrain, robot, assessment, camera: Camera, width: int, height: int, backend: str):
        if backend not in BACKENDS:
            raise InputError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
        self.robot, self.camera, self.width, self.height = robot, camera, width, height
        self.patch, origin = _picture_patch(terrain, assessment, camera)
        self.fallback_reason = ""
        self._gl = None
        if backend in ("auto", "opengl"):
            try:
                self._gl = PatchPicture(self.patch, robot, origin, width, height, camera.fovy_deg)
            except GLUnavailable as exc:
                if backend == "opengl":
                    raise RenderError(f"{exc}; install the Debian packages libegl1 libgl1-mesa-dri (EGL) or "
                                      "libosmesa6 with MUJOCO_GL=osmesa, or use --backend matplotlib") from exc
                self.fallback_reason = str(exc)
        if self._gl is None:
            require("matplotlib", "viz")
        self.backend = "opengl" if self._gl is not None else "matplotlib"

    def image(self, state, overlays) -> np.ndarray:
        if self._gl is not None:
            return self._gl.render(state, self.camera, overlays)
        from .mplrender import render_image

        return render_image(self.patch, self.robot, state, self.camera, overlays, self.width, self.height)

    def close(self) -> None:
        if self._gl is not None:
            self._gl.close()


def _overlays(terrain, robot, assessment):
    ground = float(terrain.height_at(assessment.com[0], assessment.com[1]))
    return state_overlays(assessment, robot.reach, ground)


def fonts(size: int):
    """DejaVu Sans (shipped with matplotlib) at ``size`` px, regular and bold."""
    from matplotlib import font_manager
    from PIL import ImageFont

    regular = font_manager.findfont(font_manager.FontProperties(family="DejaVu Sans"))
    bold = font_manager.findfont(font_manager.FontProperties(family="DejaVu Sans", weight="bold"))
    return ImageFont.truetype(regular, size), ImageFont.truetype(bold, size)


def _fmt(value: float, spec: str) -> str:
    return format(value, spec) if np.isfinite(value) else "n/a"


def caption_lines(robot, a) -> tuple[str, ...]:
    """Caption lines of an assessment: the costs, the stable pose, the flippers."""
    deg = math.degrees
    costs = (f"G {_fmt(a.G, '.3f')} m    O {_fmt(a.O, '.4f')}    A {_fmt(a.A, '.3f')}      {robot.name}, {a.method}"
             + ("" if a.converged else ", Algorithm 1 did not converge"))
    pose = (f"s_path ({a.x_path:.2f} m, {a.y_path:.2f} m, {deg(a.yaw_path):.0f}°)  ->  z {a.z:.3f} m, "
            f"roll {deg(a.roll):.1f}°, pitch {deg(a.pitch):.1f}°, drift {math.hypot(a.dx, a.dy) * 100:.1f} cm "
            f"and {deg(a.dyaw):.1f}°")
    lines = [costs, pose]
    if len(a.flipper_names):
        lines.append("flippers " + ",  ".join(
            f"{n} {deg(v):.0f}°{'' if c else (' at limit' if lim else ' free')}" for n, v, c, lim in
            zip(a.flipper_names, a.flipper_angles, a.flipper_in_contact, a.flipper_at_limit)))
    return tuple(lines)


def _wrap(draw, text: str, font, width: int) -> list[str]:
    """``text`` broken at spaces into lines no wider than ``width`` pixels."""
    lines, line = [], ""
    for word in text.split(" "):
        trial = f"{line} {word}" if line else word
        if line and draw.textlength(trial, font=font) > width:
            lines.append(line)
            line = word
        else:
            line = trial
    return lines + [line]


def _with_caption(image: np.ndarray, lines, legend: bool) -> np.ndarray:
    """``image`` with a caption band below: text lines (wrapped to the width), then the colour
    legend of the marks."""
    from PIL import Image, ImageDraw

    width = image.shape[1]
    size = max(11, min(17, width // 60))
    regular, bold = fonts(size)
    line_h = int(size * 1.45)
    margin = size // 2
    measure = ImageDraw.Draw(Image.new("RGB", (1, 1)))
    rows = []  # (text, font) of each printed line, or (None, items) of a legend line
    for k, text in enumerate(lines):
        font = bold if k == 0 else regular
        rows += [(part, font) for part in _wrap(measure, text, font, width - 2 * margin)]
    if legend:
        items, x = [], margin
        for label, rgba in LEGEND:
            item_w = int(size * 1.1 + measure.textlength(label, font=regular)) + size
            if items and x + item_w > width:
                rows.append((None, items))
                items, x = [], margin
            items.append((x, label, rgba))
            x += item_w
        rows.append((None, items))
    band = Image.new("RGB", (width, line_h * len(rows) + size // 2), CAPTION_RGB)
    draw = ImageDraw.Draw(band)
    y = size // 4
    for text, what in rows:
        if text is not None:
            draw.text((margin, y), text, fill=(20, 20, 20), font=what)
        else:
            for x, label, rgba in what:
                colour = tuple(int(255 * c) for c in rgba[:3])
                draw.ellipse((x, y + size * 0.2, x + size * 0.8, y + size), fill=colour, outline=(40, 40, 40))
                draw.text((x + int(size * 1.1), y), label, fill=(40, 40, 40), font=regular)
        y += line_h
    out = Image.new("RGB", (width, image.shape[0] + band.height))
    out.paste(Image.fromarray(image), (0, 0))
    out.paste(band, (0, image.shape[0]))
    return np.asarray(out)


def save_png(image: np.ndarray, path) -> Path:
    from PIL import Image

    path = Path(path)
    if path.suffix.lower() != ".png":
        raise InputError(f"picture {path} must be a .png file")
    from .._files import atomic_output

    with atomic_output(path, "picture") as tmp:
        Image.fromarray(image).save(tmp)
    return path


def state_image(terrain, robot, assessment, *, view: View = View(), backend: str = "auto",
                caption: bool = True) -> tuple[np.ndarray, str, str]:
    """The picture of one assessed state as an RGB array (H, W, 3) uint8, the backend that drew it,
    and why the OpenGL path was not used (empty when it was)."""
    camera = frame_camera(robot, assessment, view)
    renderer = _Renderer(terrain, robot, assessment, camera, view.width, view.height, backend)
    try:
        image = renderer.image(assessment, _overlays(terrain, robot, assessment))
    finally:
        renderer.close()
    if caption:
        image = _with_caption(image, caption_lines(robot, assessment), legend=True)
    return image, renderer.backend, renderer.fallback_reason


def render_png(terrain, robot, assessment, path, *, view: View = View(), backend: str = "auto",
               caption: bool = True) -> Picture:
    """Write the picture of one assessed state to ``path`` (PNG).

    Parameters
    ----------
    terrain : `Terrain`; robot : `RobotModel`; assessment : its `Assessment` on that terrain.
    view : camera and size. backend : ``"auto"``, ``"opengl"`` or ``"matplotlib"``.
    caption : add the caption band (pose, costs, legend).
    """
    t0 = time.perf_counter()
    image, used, reason = state_image(terrain, robot, assessment, view=view, backend=backend, caption=caption)
    return Picture(save_png(image, path), used, 1e3 * (time.perf_counter() - t0), reason)


def stages_png(terrain, robot, assessment, path, *, view: View = View(width=560, height=400),
               backend: str = "auto") -> Picture:
    """Write the paper's Fig. 4: Algorithm 1 (initial, intermediate, at rest) over Algorithm 2
    (chassis at rest, intermediate, final), one camera for all six, the final panel with its marks."""
    from PIL import Image, ImageDraw

    if not assessment.stages:
        raise InputError("the stages of Algorithms 1 and 2 exist only for method physics; "
                         "assess with --method physics")
    t0 = time.perf_counter()
    camera = frame_camera(robot, assessment, view)
    renderer = _Renderer(terrain, robot, assessment, camera, view.width, view.height, backend)
    overlays = _overlays(terrain, robot, assessment)
    try:
        panels = [renderer.image(s, overlays if k == len(assessment.stages) - 1 else None)
                  for k, s in enumerate(assessment.stages)]
    finally:
        renderer.close()
    size = max(11, min(16, view.width // 40))
    regular, bold = fonts(size)
    label_h = int(size * 4.2)
    w, h = view.width, view.height
    grid = Image.new("RGB", (3 * w, 2 * (h + label_h)), CAPTION_RGB)
    draw = ImageDraw.Draw(grid)
    for k, (snap, panel) in enumerate(zip(assessment.stages, panels)):
        col, row = k % 3, k // 3
        x0, y0 = col * w, row * (h + label_h)
        grid.paste(Image.fromarray(panel), (x0, y0 + label_h))
        where = (f"step {snap.step}, t = {snap.time:.3f} s" if snap.label.startswith("Algorithm 1")
                 else f"iteration {snap.step}")
        flips = " ".join(f"{math.degrees(v):.0f}°" for v in snap.flipper_angles)
        draw.text((x0 + size // 2, y0 + size // 4), snap.label, fill=(20, 20, 20), font=bold)
        draw.text((x0 + size // 2, y0 + size // 4 + int(size * 1.3)),
                  f"{where}:  z {snap.z:.3f} m, roll {math.degrees(snap.roll):.1f}°, pitch {math.degrees(snap.pitch):.1f}°",
                  fill=(50, 50, 50), font=regular)
        if flips:
            draw.text((x0 + size // 2, y0 + size // 4 + int(size * 2.6)), f"flippers {flips}", fill=(50, 50, 50),
                      font=regular)
    image = _with_caption(np.asarray(grid), caption_lines(robot, assessment), legend=True)
    return Picture(save_png(image, path), renderer.backend, 1e3 * (time.perf_counter() - t0),
                   renderer.fallback_reason)
