"""The learnt mobility over a whole DEM: a `CostMap` of predicted costs with their calibrated band.

`predict_map` answers at every map cell centre (the terrain's cells at a stride, as `tracktrav map`)
and every yaw of ``np.arange(yaws) * 2 pi / yaws``, so the map can be compared with the solver's
cost map cell by cell and saved in the same file format (`maps.io`). The window features that do not
depend on yaw (the best-fit planes of the reach and inner windows, from `window.WindowMeasurer`'s
summed-area tables) are measured once per cell; the heading and the upper-envelope features per
state; the model and its band are evaluated in chunks of states (`MobilityModel.predict_all`), so
every state gets the numbers `predict.predict` gives it.

Layers (each (n_yaw, rows, cols), float64, NaN where invalid): the solver map's ``G``, ``O``, ``A``
and ``flipper_<name>`` (the predicted means; flipper angles in radians); ``z``, ``roll`` and
``pitch`` are NaN (the model does not predict the pose); and, beyond them, ``<target>_lo`` and
``<target>_hi`` (the calibrated band, at the model's `band_levels`), ``tipped`` (the predicted
rate of tipping or sliding off, when the model has it) and ``in_range``
(1 where the features lie inside the training ranges, 0 where the prediction extrapolates).
A state is valid where its windows lie on the terrain over enough known cells.
"""

from __future__ import annotations

import numpy as np

from .._checks import check_memory
from ..errors import InputError
from ..maps.costmap import COST_LAYERS, REASON_NO_FIT, REASON_VALID, CostMap, layer_names
from ..maps.grid import check_count, yaw_headings
from ..maps.scoring import check_cost_scales
from ..terrain.dem import Terrain, check_terrain
from ..transforms import wrap_angle
from .predict import _in_range
from .model import MobilityModel
from .targets import TIPPED
from .window import WindowMeasurer

METHOD = "learnt"
REASON_UNKNOWN = "unknown terrain: too few known cells under the model's windows (or NaN at the envelope points)"
#: States evaluated per call of the model (about 40 float64 temporaries per state).
CHUNK_STATES = 65536


def band_layer(target: str, bound: str) -> str:
    """Layer name of a target's band bound: ``G_lo``, ``flipper_front_left_hi``."""
    return f"{target}_{bound}"


def predict_map(model: MobilityModel, terrain: Terrain, yaws=16, stride=1, *, cost_scales=None,
                measurer: WindowMeasurer | None = None) -> CostMap:
    """The model's predictions at every map cell centre and yaw of ``terrain`` (see the module docstring).

    Parameters
    ----------
    model : MobilityModel (`load_model`). terrain : Terrain.
    yaws : int >= 1, number of headings. stride : int >= 1, terrain cells per map cell.
    cost_scales : scales of the combined cost C of the summaries (default `maps.scoring.CostScales`).
    measurer : the terrain's `WindowMeasurer` if one is already built.

    Returns
    -------
    CostMap with method ``"learnt"`` and robot ``model.robot_name``; ``fits`` marks the cells whose
    reach window lies on the terrain.
    """
    if not isinstance(model, MobilityModel):
        raise InputError(f"model must be a MobilityModel (see load_model), got {type(model).__name__}")
    check_terrain(terrain)
    yaw_list = yaw_headings(yaws)
    stride = check_count(stride, "stride")
    scales = check_cost_scales(cost_scales)
    rows_t, cols_t = terrain.shape
    res = terrain.resolution
    half = int(np.ceil(model.window_half_size / res))
    shape = ((rows_t - 1) // stride + 1, (cols_t - 1) // stride + 1)
    r_idx, c_idx = np.arange(shape[0]) * stride, np.arange(shape[1]) * stride
    fits = ((r_idx >= half) & (r_idx + half < rows_t))[:, None] & ((c_idx >= half) & (c_idx + half < cols_t))[None, :]
    if not fits.any():
        sx, sy = terrain.size
        raise InputError(f"terrain of {sx:.2f} x {sy:.2f} m has no cell where the model's window fits: it needs "
                         f"{half * res:.2f} m of terrain on every side of a cell (the robot's reach)")
    flippers = tuple(t[len("flipper_"):] for t in model.targets if t.startswith("flipper_"))
    names = layer_names(flippers)
    extra = tuple(band_layer(t, b) for t in model.targets for b in ("lo", "hi"))
    extra += ((TIPPED,) if TIPPED in model.targets else ()) + ("in_range",)
    n_yaw = len(yaw_list)
    check_memory(n_yaw * shape[0] * shape[1] * (len(names) + len(extra) + 2) * 8 + 400 * CHUNK_STATES * 8,
                 f"a {shape[0]} x {shape[1]} learnt map x {n_yaw} yaws", "use a larger --stride or fewer --yaws")
    if measurer is None:
        measurer = WindowMeasurer(terrain, model.window_half_size)
    elif measurer.terrain is not terrain:
        raise InputError("measurer was built for another terrain: build it with WindowMeasurer(terrain, ...)")

    (r0, r1), (c0, c1) = (np.flatnonzero(fits.any(axis=1))[[0, -1]], np.flatnonzero(fits.any(axis=0))[[0, -1]])
    n_cols = c1 - c0 + 1
    layers = {}
    for name in names + extra:  # NaN where nothing is predicted; the block where the window fits is all written below
        layers[name] = values = np.empty((n_yaw,) + shape)
        if name not in model.targets and name not in extra:
            values.fill(np.nan)
            continue
        values[:, :r0], values[:, r1 + 1:], values[:, :, :c0], values[:, :, c1 + 1:] = np.nan, np.nan, np.nan, np.nan
    valid = np.zeros((n_yaw,) + shape, bool)
    xs = terrain.origin[0] + res * c_idx[c0:c1 + 1]
    rows_per_chunk = max(1, CHUNK_STATES // (n_yaw * n_cols))
    buffer = np.empty(4 * len(model.targets) * rows_per_chunk * n_cols * n_yaw)  # the model's results, reused
    for ra in range(r0, r1 + 1, rows_per_chunk):  # chunks of whole rows of the cells where the window fits
        rb = min(ra + rows_per_chunk, r1 + 1)
        block = (n_yaw, rb - ra, n_cols)
        yc, xc = (v.ravel() for v in np.meshgrid(terrain.origin[1] + res * r_idx[ra:rb], xs, indexing="ij"))
        outer = measurer.measure(xc, yc, 0.0, model.window_half_size)  # yaw only enters the heading
        inner = measurer.measure(xc, yc, 0.0, model.inner_half_size)
        n = len(xc)
        yaw = np.repeat(yaw_list, n)  # states ordered yaw, then row, then column

        def each(v):
            return np.tile(v, n_yaw)

        env = measurer.envelope(each(xc), each(yc), yaw, *model.envelope)
        slope, rough = each(outer.slope), each(outer.roughness)
        mean, _, low, high = model.predict_all(
            slope, rough, wrap_angle(yaw - each(outer.aspect)), each(inner.slope), each(inner.roughness),
            wrap_angle(yaw - each(inner.aspect)), env.pitch, env.roll, env.twist, env.bulge, out=buffer)
        in_range = _in_range(model, slope, rough)
        ok = (each(outer.valid) & each(inner.valid) & env.valid).reshape(block)
        # an invalid state has NaN features, hence NaN predictions and bands: only in_range needs masking
        for k, t in enumerate(model.targets):
            if t in layers:
                layers[t][:, ra:rb, c0:c1 + 1] = mean[:, k].reshape(block)
            layers[band_layer(t, "lo")][:, ra:rb, c0:c1 + 1] = low[:, k].reshape(block)
            layers[band_layer(t, "hi")][:, ra:rb, c0:c1 + 1] = high[:, k].reshape(block)
        layers["in_range"][:, ra:rb, c0:c1 + 1] = np.where(ok, in_range.reshape(block), np.nan)
        valid[:, ra:rb, c0:c1 + 1] = ok
    reason_code = np.where(valid, 0, 2).astype(np.int16)
    reason_code[:, ~fits] = 1
    return CostMap(yaws=yaw_list, resolution=res * stride, origin=terrain.origin, stride=stride, method=METHOD,
                   robot=model.robot_name, flipper_names=flippers, layers=layers, rest=valid,
                   reason_code=reason_code, reasons=(REASON_VALID, REASON_NO_FIT, REASON_UNKNOWN),
                   fits=fits, cost_scales=scales)


def check_comparable(learnt_shape, resolution: float, origin, n_yaw: int, other: CostMap) -> None:
    """Raise `InputError` unless ``other`` has the cells (shape, resolution, origin) and the number
    of yaws of a learnt map of ``learnt_shape`` (rows, cols), so they compare cell by cell."""
    same = (tuple(other.shape) == tuple(learnt_shape) and abs(other.resolution - resolution) <= 1e-9 * resolution
            and np.allclose(other.origin, origin, rtol=0, atol=1e-9 * max(1.0, resolution)))
    if not same:
        raise InputError(f"the cost map to compare has {other.shape[0]} x {other.shape[1]} cells of {other.resolution:g} m "
                         f"from ({other.origin[0]:g}, {other.origin[1]:g}), the learnt map {learnt_shape[0]} x "
                         f"{learnt_shape[1]} of {resolution:g} m from ({origin[0]:g}, {origin[1]:g}): make both on "
                         f"the same DEM with the same --stride")
    if other.n_yaw != n_yaw:
        raise InputError(f"the cost map to compare has {other.n_yaw} yaws, the learnt map {n_yaw}: use --yaws "
                         f"{other.n_yaw}")


def compare_maps(learnt: CostMap, solver: CostMap, targets=COST_LAYERS) -> dict:
    """Cell-by-cell agreement of a learnt map with the solver's map of the same cells and yaws.

    Returns
    -------
    {target: {"states": states valid in both, "r2": R^2 of the learnt means against the solver's
    values, "mae", "band_coverage": share of the solver's values inside the learnt band}}
    """
    check_comparable(learnt.shape, learnt.resolution, learnt.origin, learnt.n_yaw, solver)
    both = learnt.rest & solver.rest
    out = {}
    for t in targets:
        if t not in learnt.layers or band_layer(t, "lo") not in learnt.layers:
            continue
        y, pred = solver.layers[t][both], learnt.layers[t][both]
        lo, hi = learnt.layers[band_layer(t, "lo")][both], learnt.layers[band_layer(t, "hi")][both]
        ok = np.isfinite(y) & np.isfinite(pred)
        y, pred, lo, hi = y[ok], pred[ok], lo[ok], hi[ok]
        ss = float(((y - y.mean()) ** 2).sum()) if len(y) else 0.0
        out[t] = {"states": int(len(y)),
                  "r2": float(1 - ((y - pred) ** 2).sum() / ss) if ss > 0 else float("nan"),
                  "mae": float(np.abs(y - pred).mean()) if len(y) else float("nan"),
                  "band_coverage": float(((y >= lo) & (y <= hi)).mean()) if len(y) else float("nan")}
    return out
