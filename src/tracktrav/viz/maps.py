"""Pictures of cost maps (a heat map per layer) and of candidate arcs over the terrain's shaded relief.

Uses matplotlib's object API with the Agg canvas (no pyplot, no global backend state).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._files import save_figure
from ..errors import InputError, require
from ..maps.scoring import combined_cost

COST_LABELS = {
    "G": "G, ground clearance (m)",
    "O": "O, orientation cost",
    "A": "A, angle stability cost (> 1: tips over)",
    "C": "C, combined cost (> 1: past a limit)",
}


def map_axes(ax, view=None) -> None:
    """Axes of a map seen from above: x and y in metres at equal scale, within ``view`` (x_min,
    x_max, y_min, y_max; None: as drawn)."""
    if view is not None:
        ax.set_xlim(view[0], view[1])
        ax.set_ylim(view[2], view[3])
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal")


def _figure(size=(7.0, 6.0)):
    require("matplotlib", "viz")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, dpi=110, layout="constrained")  # no text clipped or overlapping
    FigureCanvasAgg(fig)
    return fig


def layer_label(name: str) -> str:
    """The colour-bar title of a cost-map layer, with its units."""
    if name.startswith("worst_"):
        return f"worst over yaw of {COST_LABELS.get(name[6:], name[6:])}"
    if name == "best_yaw":
        return "best yaw (deg), by the combined cost C"
    if name == "best_C":
        return f"best over yaw of {COST_LABELS['C']}"
    return COST_LABELS.get(name, name)


INVALID_RGBA = (0.45, 0.45, 0.48, 0.9)
#: cost-map layers in radians, drawn in degrees
_ANGLE_LAYERS = ("roll", "pitch", "best_yaw")


def layer_values(costmap, layer: str, yaw_index: int | None = None) -> tuple[np.ndarray, str, float | None]:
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
    yaw : radians, the yaw of a per-yaw layer; None for a summary over yaw.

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
    yaw = None
    if values.ndim == 3:
        if yaw_index is None or not 0 <= int(yaw_index) < costmap.n_yaw:
            raise InputError(f"layer {layer} has one map per yaw: give a yaw index in [0, {costmap.n_yaw - 1}], "
                             f"got {yaw_index}")
        values = values[int(yaw_index)]
        yaw = float(costmap.yaws[int(yaw_index)])
        label = f"{label} at yaw {np.degrees(yaw):g} deg"
    if layer in _ANGLE_LAYERS or layer.startswith("flipper_"):
        values = np.degrees(values)
        label = label if "deg" in label else f"{label} (deg)"
    elif layer == "z":
        label = "z, chassis height (m)"
    return values, label, yaw


def _extent(origin, resolution, shape):
    rows, cols = shape
    r = resolution
    return (origin[0] - r / 2, origin[0] + (cols - 0.5) * r, origin[1] - r / 2, origin[1] + (rows - 0.5) * r)


def costmap_png(costmap, name: str, path, *, terrain=None, yaw_index: int | None = None,
                title: str | None = None) -> Path:
    """Write a heat map of one layer of ``costmap`` to ``path`` (PNG), over the terrain's relief.

    Parameters
    ----------
    costmap : `CostMap`.
    name : a summary (``"worst_A"``, ``"best_yaw"``, ...) or a per-yaw layer (``"G"``, ``"C"``,
        ``"roll"``, ...; then ``yaw_index`` picks the yaw, drawn as an arrow in the corner).
    path : PNG file to write.
    terrain : the `Terrain` the map was made on: its grey shaded relief is drawn under the heat map
        (None: the heat map alone).

    Cells with no valid state are drawn in dark grey; the colour bar is in the cost's units.
    """
    import matplotlib

    from .relief import grey_relief

    values, label, yaw = layer_values(costmap, name, yaw_index)
    cmap = "viridis"
    vmin = vmax = None
    if name == "best_yaw":
        cmap, vmin, vmax = "twilight", 0.0, 360.0
    elif name.endswith("A") or name.endswith("C"):
        cmap = "magma"
    fig = _figure()
    ax = fig.add_subplot()
    if terrain is not None:
        ax.imshow(grey_relief(terrain), origin="lower", extent=_extent(terrain.origin, terrain.resolution,
                                                                         terrain.shape), interpolation="nearest")
    extent = _extent(costmap.origin, costmap.resolution, costmap.shape)
    invalid = ~np.isfinite(values)
    grey = np.zeros(values.shape + (4,))
    grey[invalid] = INVALID_RGBA
    ax.imshow(grey, origin="lower", extent=extent, interpolation="nearest")
    image = ax.imshow(np.ma.masked_invalid(values), origin="lower", extent=extent, cmap=matplotlib.colormaps[cmap],
                      vmin=vmin, vmax=vmax, interpolation="nearest", alpha=0.8 if terrain is not None else 1.0)
    fig.colorbar(image, ax=ax, label=label, shrink=0.85)
    if yaw is not None:
        # the heading of this layer, in the lower-left corner
        x0, x1, y0, y1 = extent
        length = 0.12 * min(x1 - x0, y1 - y0)
        cx, cy = x0 + 1.2 * length, y0 + 1.2 * length
        tip = (cx + length * np.cos(yaw), cy + length * np.sin(yaw))
        for colour, lw in (("white", 4.0), ("black", 1.8)):
            ax.annotate("", xy=tip, xytext=(cx, cy), arrowprops=dict(arrowstyle="-|>", color=colour, lw=lw,
                                                                       mutation_scale=18))
        ax.text(cx, cy - 0.35 * length, f"yaw {np.degrees(yaw):g}°", ha="center", va="top", fontsize=8,
                bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="none", alpha=0.8))
    map_axes(ax, terrain.bounds if terrain is not None else None)
    ax.set_title(title or f"{costmap.robot}, {costmap.method}, {costmap.n_yaw} yaws; dark grey: no valid state",
                 fontsize=9)
    save_figure(fig, path)
    return Path(path)


def costmap_pngs(costmap, stem, terrain=None) -> list[Path]:
    """One heat map per cost, worst over yaw: ``<stem>_G.png``, ``<stem>_O.png``, ``<stem>_A.png``."""
    stem = Path(stem)
    return [costmap_png(costmap, f"worst_{c}", stem.with_name(f"{stem.name}_{c}.png"), terrain=terrain)
            for c in ("G", "O", "A")]


def arcs_png(terrain, fan, path, *, cost: str = "C", title: str | None = None) -> Path:
    """Draw the fan of arcs over the shaded terrain, each state coloured by ``cost``.

    Parameters
    ----------
    terrain : `Terrain`. fan : `ArcFan`.
    path : PNG file to write.
    cost : ``"C"`` (combined, default), ``"G"``, ``"O"`` or ``"A"``.

    Invalid states are drawn as red crosses; each arc's end carries its rank (1 = best); the best
    arc is drawn thicker.
    """
    import matplotlib
    from matplotlib.collections import LineCollection
    from matplotlib.colors import Normalize

    from .relief import grey_relief

    if cost not in ("C", "G", "O", "A"):
        raise InputError(f"cost must be one of C, G, O, A, got {cost!r}")
    values = getattr(fan, cost)
    fig = _figure((7.5, 6.5))
    ax = fig.add_subplot()
    x_min, x_max, y_min, y_max = terrain.bounds
    pts = np.concatenate([fan.states[..., :2].reshape(-1, 2), fan.start[None, :2]])
    pad = 0.6
    view = (max(x_min, pts[:, 0].min() - pad), min(x_max, pts[:, 0].max() + pad),
            max(y_min, pts[:, 1].min() - pad), min(y_max, pts[:, 1].max() + pad))
    ax.imshow(grey_relief(terrain), origin="lower", extent=_extent(terrain.origin, terrain.resolution, terrain.shape),
              interpolation="nearest")
    finite = values[np.isfinite(values)]
    vmax = max(1.0, float(finite.max())) if cost in ("A", "C") and finite.size else (
        float(finite.max()) if finite.size and finite.max() > 0 else 1.0)
    norm = Normalize(0.0, vmax)
    cmap = matplotlib.colormaps["turbo"]
    best = int(fan.order[0])
    rank = fan.rank
    for i in range(fan.n_arcs):
        xy = np.concatenate([fan.start[None, :2], fan.states[i, :, :2]])
        segs = np.stack([xy[:-1], xy[1:]], axis=1)
        seg_values = np.asarray(values[i], dtype=float)
        lc = LineCollection(segs, cmap=cmap, norm=norm, linewidths=4.5 if i == best else 2.2, zorder=3)
        lc.set_array(np.ma.masked_invalid(seg_values))
        ax.add_collection(lc)
        bad = ~fan.rest[i]
        if bad.any():
            ax.plot(fan.states[i, bad, 0], fan.states[i, bad, 1], "x", color="red", ms=6, mew=1.5, zorder=4)
        end = fan.states[i, -1]
        ax.annotate(str(rank[i]), (end[0], end[1]), xytext=(4, 4), textcoords="offset points", fontsize=8,
                    color="black", weight="bold" if i == best else "normal", zorder=5,
                    bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.7))
    ax.annotate("", xy=(fan.start[0] + 0.3 * np.cos(fan.start[2]), fan.start[1] + 0.3 * np.sin(fan.start[2])),
                xytext=(fan.start[0], fan.start[1]), arrowprops=dict(arrowstyle="->", color="black", lw=2), zorder=6)
    sm = matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, ax=ax, label=COST_LABELS[cost], shrink=0.85)
    map_axes(ax, view)
    ax.set_title(title or f"{fan.robot}, {fan.method}: {fan.n_arcs} arcs, labels = rank (1 best), "
                 f"x = invalid", fontsize=9)
    save_figure(fig, path)
    return Path(path)


def compare_png(learnt, solver, path, *, layer: str = "worst_C", terrain=None, title: str | None = None) -> Path:
    """Write a PNG comparing two cost maps of the same cells cell by cell: ``solver``'s ``layer``,
    ``learnt``'s (the same colour scale) and one against the other per cell (a point per cell valid
    in both, and the identity line).

    Parameters
    ----------
    learnt, solver : `CostMap` of the same cells (the learnt one from `tracktrav predict --map`).
    layer : a summary over yaw (``"worst_C"``, ``"worst_A"``, ...) or per-yaw layer with yaw index 0.
    terrain : the `Terrain` of both: its relief is drawn under the heat maps.
    """
    import matplotlib

    from .relief import grey_relief

    a, label, _ = layer_values(solver, layer, 0 if layer in solver.layers else None)
    b, _, _ = layer_values(learnt, layer, 0 if layer in learnt.layers else None)
    if a.shape != b.shape:
        raise InputError(f"the maps to compare have {a.shape} and {b.shape} cells: make them on the same cells")
    both = np.isfinite(a) & np.isfinite(b)
    finite = np.concatenate([a[both], b[both]])
    vmin, vmax = (float(finite.min()), float(finite.max())) if len(finite) else (0.0, 1.0)
    fig = _figure((15.0, 4.8))
    extent = _extent(solver.origin, solver.resolution, solver.shape)
    cmap = matplotlib.colormaps["magma" if layer.endswith(("A", "C")) else "viridis"]
    for k, (values, name) in enumerate(((a, f"{solver.method} (solver)"), (b, learnt.method))):
        ax = fig.add_subplot(1, 3, k + 1)
        if terrain is not None:
            ax.imshow(grey_relief(terrain), origin="lower", interpolation="nearest",
                      extent=_extent(terrain.origin, terrain.resolution, terrain.shape))
        grey = np.zeros(values.shape + (4,))
        grey[~np.isfinite(values)] = INVALID_RGBA
        ax.imshow(grey, origin="lower", extent=extent, interpolation="nearest")
        image = ax.imshow(np.ma.masked_invalid(values), origin="lower", extent=extent, cmap=cmap, vmin=vmin,
                          vmax=vmax, interpolation="nearest", alpha=0.85 if terrain is not None else 1.0)
        ax.set_title(name, fontsize=9)
        map_axes(ax)
        fig.colorbar(image, ax=ax, label=label, shrink=0.8)
    ax = fig.add_subplot(1, 3, 3)
    ax.scatter(a[both], b[both], s=3, alpha=0.4, color="0.3", linewidths=0)
    ax.plot([vmin, vmax], [vmin, vmax], color="tab:red", lw=1, label="learnt = solver")
    if both.sum() > 1 and np.ptp(a[both]) > 0:
        r2 = 1 - ((a[both] - b[both]) ** 2).sum() / ((a[both] - a[both].mean()) ** 2).sum()
        ax.set_title(f"per cell ({int(both.sum())} cells): R² {r2:.2f}", fontsize=9)
    ax.set_xlabel(f"solver: {label}", fontsize=8)
    ax.set_ylabel("learnt", fontsize=8)
    ax.legend(loc="upper left", fontsize=7)
    ax.grid(alpha=0.3)
    fig.suptitle(title or f"{solver.robot}: learnt model vs {solver.method} solver, {layer}", fontsize=10)
    save_figure(fig, path)
    return Path(path)
