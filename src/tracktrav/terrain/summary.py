"""Summaries of a DEM for people: size, height range, unknown fraction, and slope and roughness both
of the whole DEM (`features.patch_features`) and of local windows (a map of per-window plane fits).
"""

from __future__ import annotations

import numpy as np

from .._checks import check_positive
from .dem import Terrain, check_terrain
from .features import patch_features


def local_plane_maps(terrain: Terrain, window: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Slope and roughness of the least-squares plane fitted in a square window around each cell.

    Parameters
    ----------
    terrain : Terrain
    window : float
        Side of the window, metres (rounded to an odd number of cells, at least 3).

    Returns
    -------
    slope : ndarray of shape (rows, cols), radians
    roughness : ndarray of shape (rows, cols), metres
        Std (ddof=0) of the heights about the window's plane. Both are NaN where the window holds an
        unknown cell or reaches beyond the DEM.

    Notes
    -----
    In a complete window with centred coordinates (x', y') the fit decouples: a = sum(x' z) /
    sum(x'^2), b = sum(y' z) / sum(y'^2), c = mean(z), and the residual variance is
    var(z) - a^2 var(x') - b^2 var(y'); all are box correlations.
    """
    from scipy import ndimage

    w = check_positive(window, "window")
    half = max(int(round(w / terrain.resolution / 2)), 1)
    n = 2 * half + 1
    h = terrain.heights
    known = np.isfinite(h)
    z = np.where(known, h, 0.0)
    off = np.arange(-half, half + 1) * terrain.resolution
    kx = np.tile(off, (n, 1))  # varies along columns (x)
    ky = kx.T
    ones = np.ones((n, n))
    corr = lambda img, k: ndimage.correlate(img, k, mode="constant", cval=0.0)  # noqa: E731
    count = corr(known.astype(float), ones)
    sxx = float((kx ** 2).sum())
    a = corr(z, kx) / sxx
    b = corr(z, ky) / sxx
    mean = corr(z, ones) / n ** 2
    var = corr(z * z, ones) / n ** 2 - mean ** 2
    resid = var - (a ** 2 + b ** 2) * sxx / n ** 2
    full = count > n * n - 0.5
    full[:half] = full[-half:] = False
    full[:, :half] = full[:, -half:] = False
    slope = np.where(full, np.arctan(np.hypot(a, b)), np.nan)
    rough = np.where(full, np.sqrt(np.clip(resid, 0.0, None)), np.nan)
    return slope, rough


def _stats(values: np.ndarray, scale: float = 1.0) -> dict:
    v = values[np.isfinite(values)] * scale
    if v.size == 0:
        return {"median": None, "p90": None, "max": None}
    return {"median": float(np.median(v)), "p90": float(np.percentile(v, 90)), "max": float(v.max())}


def terrain_summary(terrain: Terrain, window: float = 0.5) -> dict:
    """A JSON-ready summary of a DEM (angles in degrees, keys ending ``_deg``; lengths in metres).

    Keys: ``rows``, ``cols``, ``resolution``, ``size_x``, ``size_y``, ``bounds``, ``height_min``,
    ``height_max``, ``unknown_fraction``, ``slope_deg`` and ``roughness`` (of one plane over the whole
    DEM), ``window``, ``local_slope_deg`` and ``local_roughness`` (median, p90, max over the windows),
    ``local_windows`` (how many complete windows).
    """
    check_terrain(terrain)
    rows, cols = terrain.shape
    known = np.isfinite(terrain.heights)
    feats = patch_features(terrain) if known.sum() >= 3 else None
    slope, rough = local_plane_maps(terrain, window)
    half = max(int(round(window / terrain.resolution / 2)), 1)
    return {
        "rows": rows, "cols": cols, "resolution": float(terrain.resolution),
        "size_x": float(terrain.size[0]), "size_y": float(terrain.size[1]),
        "bounds": [float(b) for b in terrain.bounds],
        "height_min": float(np.nanmin(terrain.heights)), "height_max": float(np.nanmax(terrain.heights)),
        "unknown_fraction": terrain.unknown_fraction,
        "slope_deg": float(np.degrees(feats.slope)) if feats else None,
        "roughness": feats.roughness if feats else None,
        "window": float((2 * half + 1) * terrain.resolution),
        "local_slope_deg": _stats(slope, 180.0 / np.pi),
        "local_roughness": _stats(rough),
        "local_windows": int(np.isfinite(slope).sum()),
    }
