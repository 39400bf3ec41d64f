"""Heightmap images (8/16-bit greyscale PNG, brighter = higher) as grid_map reads them.

A pixel value v of an image with maximum value V (255 or 65535) maps to
``z = z_min + v / V * (z_max - z_min)``. Image row 0 is the top of the picture = the largest y
(north-up, as a map is drawn), so rows are flipped into the `Terrain`. Images written by
`write_heightmap` carry their height range, resolution and origin in PNG text chunks and reserve
value 0 for unknown cells, so they read back without options. Grey images stored as RGB(A) are
accepted (R = G = B within 4 levels); pixels with alpha < 128 are unknown, as in grid_map.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..._checks import check_finite_float, check_positive
from ...errors import InputError, require
from ..dem import Terrain

_KEYS = ("tracktrav_z_min", "tracktrav_z_max", "tracktrav_resolution", "tracktrav_origin")


def read_heightmap(path, *, height_range=None, resolution=None, origin=None) -> Terrain:
    """Read a greyscale heightmap image into a `Terrain`.

    Parameters
    ----------
    path : str or Path
    height_range : (z_min, z_max), metres
        Heights of value 0 and of the brightest value; required unless the image was written by
        `write_heightmap`.
    resolution : float, metres per pixel
        Required unless stored in the image.
    origin : (x, y), metres, optional
        World position of the centre of the bottom-left pixel; default: the map centred on (0, 0).

    Raises
    ------
    InputError
        If the image is unreadable, not greyscale, or the range/resolution is missing or invalid.
    """
    Image = require("PIL.Image", "io")
    path = Path(path)
    if path.stat().st_size == 0:
        raise InputError(f"{path}: empty file; expected a PNG heightmap")
    try:
        with Image.open(path) as img:
            img.load()
            info = dict(img.info)
            mode = img.mode
            alpha = None
            if mode in ("L", "LA", "P", "PA"):
                if mode in ("LA", "PA") or (mode == "P" and "transparency" in info):
                    alpha = np.asarray(img.convert("LA").getchannel("A"))
                arr = np.asarray(img.convert("L"), dtype=np.float64)
                vmax = 255.0
            elif mode in ("I;16", "I;16B", "I;16L", "I"):
                arr = np.asarray(img, dtype=np.float64)
                vmax = 65535.0
            elif mode in ("RGB", "RGBA"):
                rgb = np.asarray(img.convert("RGB"), dtype=np.float64)
                if np.abs(rgb - rgb.mean(axis=2, keepdims=True)).max() > 4:
                    raise InputError(f"{path}: a heightmap must be a greyscale image, got a colour {mode} image "
                                     "(its R, G and B differ); convert it to greyscale first")
                arr = rgb.mean(axis=2)
                vmax = 255.0
                if mode == "RGBA":
                    alpha = np.asarray(img.getchannel("A"))
            else:
                raise InputError(f"{path}: a heightmap must be a greyscale image (8-bit L or 16-bit I;16), got mode {mode}; "
                                 "convert it to greyscale first")
    except InputError:
        raise
    except Exception as exc:  # PIL.UnidentifiedImageError, OSError on truncation
        raise InputError(f"{path}: not a readable image ({str(exc).splitlines()[0][:120]})") from None
    stored = all(k in info for k in _KEYS)
    if height_range is None:
        if not stored:
            raise InputError(f"{path}: give the height range (z_min, z_max) of the heightmap; the image does not store it")
        height_range = (float(info[_KEYS[0]]), float(info[_KEYS[1]]))
    if resolution is None:
        if not stored:
            raise InputError(f"{path}: give the resolution (metres per pixel) of the heightmap")
        resolution = float(info[_KEYS[2]])
    res = check_positive(resolution, "heightmap resolution")
    try:
        z_min, z_max = (check_finite_float(v, "height range") for v in height_range)
    except (TypeError, ValueError):
        raise InputError(f"height range must be two numbers (z_min, z_max), got {height_range!r}") from None
    if z_max < z_min:
        raise InputError(f"height range must have z_max >= z_min, got ({z_min:g}, {z_max:g})")
    heights = z_min + arr / vmax * (z_max - z_min)
    if stored:
        heights[arr == 0] = np.nan
    if alpha is not None:  # as grid_map: pixels more than half transparent are unknown
        heights[alpha < 128] = np.nan
    heights = heights[::-1]
    rows, cols = heights.shape
    if origin is None:
        if stored:
            origin = [float(v) for v in info[_KEYS[3]].split(",")]
        else:
            origin = (-(cols - 1) / 2 * res, -(rows - 1) / 2 * res)
    try:
        return Terrain(heights, res, origin)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None


def write_heightmap(path, terrain: Terrain, *, bits: int = 16) -> None:
    """Write a terrain as a greyscale PNG (16-bit by default) that `read_heightmap` reads back.

    Known heights map to values 1..V over [min, max]; 0 marks unknown cells. The quantisation step
    is (max - min) / (V - 1).
    """
    Image = require("PIL.Image", "io")
    from PIL import PngImagePlugin

    if bits not in (8, 16):
        raise InputError(f"heightmap bits must be 8 or 16, got {bits!r}")
    vmax = 255 if bits == 8 else 65535
    h = terrain.heights[::-1]
    known = np.isfinite(h)
    z_min, z_max = float(np.nanmin(h)), float(np.nanmax(h))
    span = z_max - z_min
    v = np.zeros(h.shape, dtype=np.float64)
    v[known] = 1 + (np.round((h[known] - z_min) / span * (vmax - 1)) if span > 0 else 0)
    # stored range such that value v -> z_min_s + v / vmax * (z_max_s - z_min_s) inverts the above
    step = span / (vmax - 1) if span > 0 else 1.0
    z_lo = z_min - step
    z_hi = z_lo + vmax * step
    meta = PngImagePlugin.PngInfo()
    for k, val in zip(_KEYS, (repr(float(z_lo)), repr(float(z_hi)), repr(float(terrain.resolution)),
                              f"{float(terrain.origin[0])!r},{float(terrain.origin[1])!r}")):
        meta.add_text(k, val)
    img = Image.fromarray(v.astype(np.uint8 if bits == 8 else np.uint16))
    img.save(path, pnginfo=meta)
