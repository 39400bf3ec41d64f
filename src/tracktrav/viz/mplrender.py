"""The pure-Python fallback of `glrender`: the same picture (terrain, robot, `Overlays`, camera)
drawn with matplotlib's 3D axes, for machines without an OpenGL backend.

matplotlib sorts whole polygons rather than pixels, so a mark under a shape can show through it;
the marks are drawn last and on top for that reason, which is also what makes them readable.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import require
from .glrender import TERRAIN_CMAP, TERRAIN_SPAN
from .overlays import Overlays
from .relief import height_colours
from .state import robot_polygons

ROBOT_RGBA = (0.30, 0.40, 0.58, 0.45)


def render_image(patch, robot, state, camera, overlays: Overlays | None, width: int, height: int) -> np.ndarray:
    """RGB image (height, width, 3) uint8 of the robot at ``state`` on ``patch`` from ``camera``
    (a `glrender.Camera`)."""
    require("matplotlib", "viz")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    dpi = 100
    fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    fig.patch.set_facecolor((0.86, 0.90, 0.95))
    ax = fig.add_axes((0, 0, 1, 1), projection="3d", computed_zorder=False)
    ax.set_facecolor((0.86, 0.90, 0.95))
    # the view box: a cube around the target, as wide as the camera sees at its distance
    half = camera.distance * math.tan(math.radians(camera.fovy_deg) / 2) * 1.3
    cx, cy, cz = np.asarray(camera.target, dtype=float)
    inside = patch.window(cx, cy, half)
    xs, ys = inside.xy_grid()
    colours = height_colours(inside, cmap=TERRAIN_CMAP, span=TERRAIN_SPAN)
    z = np.where(np.isfinite(inside.heights), inside.heights, np.nan)
    ax.plot_surface(xs, ys, z, facecolors=colours, linewidth=0, antialiased=False, shade=True,
                    rcount=min(80, xs.shape[0]), ccount=min(80, xs.shape[1]), zorder=1)
    faces = [f for shape in robot_polygons(robot, state) for f in shape]
    ax.add_collection3d(Poly3DCollection(faces, facecolor=ROBOT_RGBA, edgecolor=(0.1, 0.1, 0.2, 0.25),
                                         linewidth=0.2, zorder=2))
    if overlays is not None:
        for seg in overlays.segments:
            p, q = np.asarray(seg.start), np.asarray(seg.end)
            ax.plot(*np.stack([p, q]).T, color=seg.rgba, linewidth=2.5 if seg.arrow else 1.8, zorder=4)
            if seg.arrow:
                ax.scatter(*q, color=seg.rgba, marker="v", s=60, depthshade=False, zorder=4)
        for s in overlays.spheres:
            ax.scatter(*s.centre, color=s.rgba, s=max(10.0, (s.radius / half * width * 0.35) ** 2), depthshade=False,
                       edgecolors="black", linewidths=0.3, zorder=5)
    ax.set_xlim(cx - half, cx + half)
    ax.set_ylim(cy - half, cy + half)
    ax.set_zlim(cz - half, cz + half)
    ax.set_box_aspect((1, 1, 1), zoom=1.9)  # matplotlib leaves room for axes that are not drawn
    ax.view_init(elev=math.degrees(camera.elevation), azim=math.degrees(camera.bearing))
    ax.set_axis_off()
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()
