"""An interactive 3D view of one assessed state as a single, self-contained HTML file (plotly).

The page embeds plotly.js, so it opens offline: the terrain around the robot (optionally draped
with a cost-map layer), every collision shape of the robot, the contacts, the support polygon and
the normals of its tip-over axes through the centre of mass, and gravity.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError, require
from ..maps.scoring import combined_cost
from ..robot.geometry import collision_primitives
from ..terrain.dem import Terrain
from .maps import layer_label
from .state import robot_polygons

#: most surface samples per side; finer DEMs are decimated for the browser
MAX_SIDE = 250
#: longest drawn gravity vector, metres (it stops above the ground under the centre of mass)
GRAVITY_LENGTH = 0.3
#: height of the draped cost-map layer above the terrain, metres (avoids z-fighting)
DRAPE_LIFT = 0.004
#: cost-map layers in radians, drawn in degrees
_ANGLE_LAYERS = ("roll", "pitch", "best_yaw")


def _patch(terrain: Terrain, x: float, y: float, half: float) -> Terrain:
    """The cells within ``half`` metres of (x, y), clipped by the map (never raises at an edge)."""
    rows, cols = terrain.shape
    r = terrain.resolution
    j0, j1 = (int(np.clip(np.rint((v - terrain.origin[0]) / r), 0, cols - 1)) for v in (x - half, x + half))
    i0, i1 = (int(np.clip(np.rint((v - terrain.origin[1]) / r), 0, rows - 1)) for v in (y - half, y + half))
    if j1 - j0 < 1 or i1 - i0 < 1 or not np.isfinite(terrain.heights[i0:i1 + 1, j0:j1 + 1]).any():
        raise InputError(f"pose (x={x:.3f}, y={y:.3f}) is off the terrain or over unknown cells only: "
                         f"the terrain spans x, y in {tuple(round(b, 3) for b in terrain.bounds)}")
    step = max(1, int(np.ceil(max(i1 - i0, j1 - j0) / MAX_SIDE)))
    heights = terrain.heights[i0:i1 + 1:step, j0:j1 + 1:step]
    return Terrain(heights, r * step, (terrain.origin[0] + j0 * r, terrain.origin[1] + i0 * r))


def layer_values(costmap, layer: str, yaw_index: int | None = None) -> tuple[np.ndarray, str]:
    """One map of a cost-map layer, ready to colour the terrain.

    Parameters
    ----------
    costmap : `CostMap`.
    layer : a per-yaw layer (``costmap.layer_names``: ``"G"``, ``"A"``, ``"roll"``, ..., and ``"C"``,
        the combined cost) or a summary over yaw (``"worst_C"``, ``"best_yaw"``, ...).
    yaw_index : index into ``costmap.yaws``, required for a per-yaw layer.

    Returns
    -------
    values : ndarray of shape (rows, cols), float64: the layer's unit (m, cost), angles in degrees.
    label : its colour-bar title, with the unit.

    Raises
    ------
    InputError
        An unknown layer (the message lists the available ones), a missing or out-of-range ``yaw_index``.
    """
    available = tuple(costmap.layer_names) + ("C",) + tuple(costmap.summary)
    if layer not in available:
        raise InputError(f"cost map has no layer {layer!r}; available: {', '.join(available)}")
    if layer == "C":
        values = combined_cost(costmap["G"], costmap["O"], costmap["A"], costmap.cost_scales)
    else:
        values = np.asarray(costmap[layer], dtype=float)
    label = layer_label(layer)
    if values.ndim == 3:
        if yaw_index is None or not 0 <= int(yaw_index) < costmap.n_yaw:
            raise InputError(f"layer {layer} has one map per yaw: give a yaw index in [0, {costmap.n_yaw - 1}], "
                             f"got {yaw_index}")
        values = values[int(yaw_index)]
        label = f"{label} at yaw {np.degrees(costmap.yaws[int(yaw_index)]):g} deg"
    if layer in _ANGLE_LAYERS or layer.startswith("flipper_"):
        values = np.degrees(values)
        label = label if "deg" in label else f"{label} (deg)"
    elif layer == "z":
        label = "z, chassis height (m)"
    return values, label


def _drape(costmap, values: np.ndarray, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """``values`` (map rows, cols) at world ``xs``, ``ys`` (each (rows, cols)), nearest map cell; NaN off the map."""
    _, r, c = costmap.index(xs, ys, np.zeros_like(xs))
    return np.where(r >= 0, values[np.maximum(r, 0), np.maximum(c, 0)], np.nan)


def _mesh(faces: list[np.ndarray]) -> dict:
    """Mesh3d arguments (x, y, z, i, j, k) of triangles ``faces``, each (3, 3), world, metres."""
    v = np.vstack(faces)
    n = np.arange(0, len(v), 3)
    return dict(x=v[:, 0], y=v[:, 1], z=v[:, 2], i=n, j=n + 1, k=n + 2)


def _shape_style(name: str, flippers: set[str]) -> dict:
    """Colour and opacity of a collision shape: the chassis see-through, so the centre of mass shows."""
    if name in flippers:
        return dict(color="#e08a1e")
    if "_belt" in name or "_wheel_" in name:
        return dict(color="#3b3b3b")
    return dict(color="#4a6fb5", opacity=0.45)


def _axis_normals(polygon: np.ndarray, com: np.ndarray) -> np.ndarray:
    """Segments (foot, com, NaN) per tip-over axis, (3 M, 3): the perpendicular from each axis to ``com``."""
    if len(polygon) < 2:
        return np.zeros((0, 3))
    p = polygon
    e = np.roll(polygon, -1, axis=0) - p
    t = np.einsum("ij,ij->i", com - p, e) / np.maximum(np.einsum("ij,ij->i", e, e), 1e-12)
    feet = p + t[:, None] * e
    gap = np.full_like(feet, np.nan)
    return np.stack([feet, np.broadcast_to(com, feet.shape), gap], axis=1).reshape(-1, 3)


def _gravity_length(terrain: Terrain, com: np.ndarray) -> float:
    """Length of the drawn gravity vector, metres: `GRAVITY_LENGTH`, shortened to stay above the ground."""
    clearance = float(com[2] - terrain.height_at(com[0], com[1]))
    return GRAVITY_LENGTH if not clearance > 0 else min(GRAVITY_LENGTH, 0.8 * clearance)


def scene_figure(terrain, robot, assessment, *, costmap=None, layer: str = "worst_C", yaw_index: int | None = None,
                 title: str | None = None):
    """The plotly figure of one assessed state, world coordinates, metres.

    Parameters
    ----------
    terrain : `Terrain`
        The DEM; the cells within ``robot.reach + 1`` m of the pose are drawn (clipped by the map).
    robot : `RobotModel`.
    assessment : `Assessment`
        Its pose, ``contacts`` (K, 3), ``support_polygon`` (M, 3) and ``com`` (3,), metres.
    costmap : `CostMap`, optional
        Colour the terrain by one of its layers (nearest map cell) instead of by height.
    layer : str
        The layer: a summary over yaw (``"worst_C"``, ``"worst_A"``, ``"best_yaw"``, ...) or a per-yaw
        layer (``"G"``, ``"O"``, ``"A"``, ``"C"``, ...), which needs ``yaw_index``.
    yaw_index : int, optional
        Index into ``costmap.yaws`` for a per-yaw layer.
    title : str, optional
        Replaces the default title (robot, method, pose and costs).

    Returns
    -------
    plotly.graph_objects.Figure
        Traces named ``terrain``, ``robot: <shape>`` (one per collision shape), ``contacts``,
        ``support polygon``, ``tip-over axis normals``, ``centre of mass`` and ``gravity``.

    Raises
    ------
    InputError
        An unknown layer, a per-yaw layer without a valid ``yaw_index``, a pose off the terrain.
    MissingExtraError
        plotly is not installed (the ``viz`` extra).
    """
    go = require("plotly.graph_objects", "viz")
    a = assessment
    patch = _patch(terrain, a.x, a.y, robot.reach + 1.0)
    xs, ys = patch.xy_grid()
    ground = dict(x=xs[0], y=ys[:, 0], showlegend=True, lighting=dict(ambient=0.7, diffuse=0.6, specular=0.05),
                  hovertemplate="x %{x:.2f} m<br>y %{y:.2f} m<br>z %{z:.3f} m")
    if costmap is None:
        traces = [go.Surface(z=patch.heights, name="terrain", colorscale="earth", **ground,
                             colorbar=dict(title=dict(text="height (m)", side="right"), len=0.6))]
    else:
        # the layer on a copy of the terrain raised by DRAPE_LIFT, over a grey terrain where it is unknown
        values, label = layer_values(costmap, layer, yaw_index)
        colour = _drape(costmap, values, xs, ys)
        scale = dict(colorscale="twilight", cmin=0.0, cmax=360.0) if layer == "best_yaw" else \
            dict(colorscale="magma" if layer.endswith(("A", "C")) else "viridis")
        traces = [go.Surface(z=patch.heights, name="terrain", colorscale=[[0, "#bdbdbd"], [1, "#bdbdbd"]],
                             showscale=False, **ground),
                  go.Surface(z=np.where(np.isfinite(colour), patch.heights + DRAPE_LIFT, np.nan), surfacecolor=colour,
                             name=f"cost map: {layer}", **ground, **scale,
                             colorbar=dict(title=dict(text=label, side="right"), len=0.6))]

    flippers = {f.name for f in robot.flippers}
    for prim, faces in zip(collision_primitives(robot), robot_polygons(robot, a)):
        traces.append(go.Mesh3d(**_mesh(faces), name=f"robot: {prim.name}", **_shape_style(prim.name, flippers),
                                flatshading=True, showlegend=True, legendgroup="robot", hoverinfo="name",
                                lighting=dict(ambient=0.55, diffuse=0.8, specular=0.2)))

    contacts = np.asarray(a.contacts, dtype=float).reshape(-1, 3)
    polygon = np.asarray(a.support_polygon, dtype=float).reshape(-1, 3)
    com = np.asarray(a.com, dtype=float).reshape(3)
    loop = np.vstack([polygon, polygon[:1]])
    normals = _axis_normals(polygon, com)
    length = _gravity_length(terrain, com)
    tip = com - [0.0, 0.0, length]
    traces += [
        go.Scatter3d(x=contacts[:, 0], y=contacts[:, 1], z=contacts[:, 2], mode="markers", name="contacts",
                     marker=dict(size=5, color="red", line=dict(color="darkred", width=1))),
        go.Scatter3d(x=loop[:, 0], y=loop[:, 1], z=loop[:, 2], mode="lines+markers", name="support polygon",
                     line=dict(color="darkred", width=5), marker=dict(size=2, color="darkred")),
        go.Scatter3d(x=normals[:, 0], y=normals[:, 1], z=normals[:, 2], mode="lines", name="tip-over axis normals",
                     line=dict(color="magenta", width=3, dash="dash"), connectgaps=False),
        go.Scatter3d(x=[com[0]], y=[com[1]], z=[com[2]], mode="markers", name="centre of mass",
                     marker=dict(size=6, color="black")),
        go.Scatter3d(x=[com[0], tip[0]], y=[com[1], tip[1]], z=[com[2], tip[2]], mode="lines", name="gravity",
                     line=dict(color="black", width=5), legendgroup="gravity"),
        go.Cone(x=[tip[0]], y=[tip[1]], z=[tip[2]], u=[0.0], v=[0.0], w=[-0.3 * length], anchor="tip", sizemode="raw",
                sizeref=1.0, colorscale=[[0, "black"], [1, "black"]], showscale=False, name="gravity",
                legendgroup="gravity", showlegend=False, hoverinfo="name"),
    ]

    if title is None:
        title = (f"{robot.name} ({a.method}) at x {a.x_path:.2f} m, y {a.y_path:.2f} m, "
                 f"yaw {np.degrees(a.yaw_path):.0f} deg<br>G {a.G:.3f} m, O {a.O:.4f}, A {a.A:.3f}   "
                 f"(roll {np.degrees(a.roll):.1f} deg, pitch {np.degrees(a.pitch):.1f} deg)")
    # look at the robot from behind and to its left, from above
    view = a.yaw + np.radians(215.0)
    camera = dict(eye=dict(x=1.1 * np.cos(view), y=1.1 * np.sin(view), z=0.75), up=dict(x=0, y=0, z=1))
    fig = go.Figure(traces)
    fig.update_layout(
        title=dict(text=title, x=0.02, xanchor="left", font=dict(size=15)),
        scene=dict(aspectmode="data", camera=camera, domain=dict(x=[0.2, 1.0], y=[0.0, 1.0]),
                   xaxis_title="x (m)", yaxis_title="y (m)", zaxis_title="z (m)"),
        legend=dict(x=0.0, y=0.5, xanchor="left", yanchor="middle", font=dict(size=11), tracegroupgap=6,
                    groupclick="toggleitem"),
        margin=dict(l=0, r=0, t=60, b=0),
    )
    return fig


def scene_html(terrain, robot, assessment, path, *, costmap=None, layer: str = "worst_C",
               yaw_index: int | None = None, title: str | None = None) -> Path:
    """Write the interactive 3D view of one assessed state to ``path``, one self-contained HTML file.

    plotly.js is embedded (no network needed to open it). Parameters as in `scene_figure`; ``path``
    is the ``.html`` file to write. Returns ``path`` as a `Path`.
    """
    fig = scene_figure(terrain, robot, assessment, costmap=costmap, layer=layer, yaw_index=yaw_index, title=title)
    path = Path(path)
    fig.write_html(path, include_plotlyjs=True, full_html=True, config={"displaylogo": False},
                   default_width="100%", default_height="100vh",
                   post_script="document.body.style.margin = '0';")
    return path
