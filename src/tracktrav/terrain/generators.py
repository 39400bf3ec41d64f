"""Synthetic terrains: the planes and rough patches of the paper and the obstacles of USAR scenes.

Every generator returns a `Terrain` centred on the world origin, takes ``size`` (metres, a scalar
for a square or ``(size_x, size_y)``), ``resolution`` (metres per cell) and ``rng``, and measures
directions like yaw (radians, counter-clockwise from +x).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from .._checks import check_finite_float, check_memory, check_non_negative, check_positive
from ..errors import InputError
from .dem import Terrain
from .features import fit_plane

KINDS = ("plane", "rough", "step", "stairs", "ditch", "gap")


def _grid(size, resolution):
    resolution = check_positive(resolution, "resolution")
    sx, sy = (size, size) if np.ndim(size) == 0 else tuple(size)
    sx, sy = check_positive(sx, "size_x"), check_positive(sy, "size_y")
    # the grid, its coordinates and the generators' temporaries: about 8 float64 arrays of this size
    cells = (sx / resolution + 1) * (sy / resolution + 1)
    check_memory(cells * 8 * 8, f"a {sx:g} x {sy:g} m terrain at {resolution:g} m ({cells:.3g} cells)",
                 "use a smaller --size or a coarser --resolution")
    cols, rows = int(round(sx / resolution)) + 1, int(round(sy / resolution)) + 1
    if rows < 2 or cols < 2:
        raise InputError(f"size {size!r} m at resolution {resolution} m gives fewer than 2 x 2 cells")
    origin = (-(cols - 1) * resolution / 2, -(rows - 1) * resolution / 2)
    xs = origin[0] + resolution * np.arange(cols)
    ys = origin[1] + resolution * np.arange(rows)
    x, y = np.meshgrid(xs, ys)
    return x, y, resolution, origin


def _along(x, y, direction):
    """Signed distance along the unit vector at angle ``direction``."""
    direction = check_finite_float(direction, "direction")
    return x * np.cos(direction) + y * np.sin(direction)


def plane(size=10.0, resolution=0.05, *, slope=0.0, aspect=0.0, rng=None) -> Terrain:
    """An inclined plane through the origin.

    Parameters
    ----------
    slope : float
        Inclination, radians, in [0, pi/2).
    aspect : float
        Direction of steepest ascent, radians, measured like yaw.
    """
    x, y, res, origin = _grid(size, resolution)
    slope = check_finite_float(slope, "slope")
    if not 0 <= slope < np.pi / 2:
        raise InputError(f"slope must be in [0, 90) degrees, got {np.degrees(slope):.3g} degrees")
    return Terrain(np.tan(slope) * _along(x, y, aspect), res, origin)


def correlated_noise(shape, resolution, correlation_length, rng) -> np.ndarray:
    """Zero-mean Gaussian noise smoothed with a Gaussian kernel of ``correlation_length`` metres."""
    rng = np.random.default_rng(rng)
    noise = rng.standard_normal(shape)
    sigma = correlation_length / resolution
    if sigma > 0:
        noise = ndimage.gaussian_filter(noise, sigma=sigma, mode="wrap")
    return noise


def rough(size=10.0, resolution=0.05, *, roughness=0.05, correlation_length=0.2, slope=0.0, aspect=0.0,
          rng=None) -> Terrain:
    """A plane plus correlated noise whose deviation from the best-fit plane is exactly ``roughness``.

    Parameters
    ----------
    roughness : float
        Standard deviation (population, ddof=0) of the heights from their best-fit plane, metres.
    correlation_length : float
        Standard deviation of the Gaussian smoothing kernel, metres (0 = white noise).
    slope, aspect : float
        The underlying plane, as in `plane`.
    """
    roughness = check_non_negative(roughness, "roughness")
    correlation_length = check_non_negative(correlation_length, "correlation_length")
    base = plane(size, resolution, slope=slope, aspect=aspect)
    noise = correlated_noise(base.shape, base.resolution, correlation_length, rng)
    x, y = base.xy_grid()
    noise = noise - fit_plane(x, y, noise).predict(x, y)  # so the best-fit plane stays the base plane
    std = noise.std()
    noise = noise * (roughness / std) if std > 0 else np.zeros_like(noise)
    return Terrain(base.heights + noise, base.resolution, base.origin)


def step(size=10.0, resolution=0.05, *, height=0.2, position=0.0, direction=0.0, rng=None) -> Terrain:
    """Flat ground with a step of ``height`` metres at ``position`` metres along ``direction``.

    Ground beyond the step (further along ``direction``) is at ``height``; negative height steps down.
    """
    x, y, res, origin = _grid(size, resolution)
    height = check_finite_float(height, "height")
    d = _along(x, y, direction) - check_finite_float(position, "position")
    return Terrain(np.where(d >= 0, height, 0.0), res, origin)


def stairs(size=10.0, resolution=0.05, *, rise=0.17, run=0.29, count=6, start=0.5, direction=0.0,
           rng=None) -> Terrain:
    """A flight of ``count`` steps of ``rise`` x ``run`` metres going up along ``direction``.

    The first riser stands ``start`` metres from the origin; the top landing continues flat.
    """
    x, y, res, origin = _grid(size, resolution)
    rise, run = check_finite_float(rise, "rise"), check_positive(run, "run")
    if int(count) != count or not 1 <= count <= 100_000:
        raise InputError(f"count must be a positive integer (at most 100000), got {count!r}")
    d = _along(x, y, direction) - check_finite_float(start, "start")
    n = np.clip(np.floor(d / run) + 1, 0, int(count))
    return Terrain(rise * n, res, origin)


def ditch(size=10.0, resolution=0.05, *, width=0.3, depth=0.2, position=0.0, direction=0.0,
          rng=None) -> Terrain:
    """Flat ground cut by a ditch ``width`` metres wide and ``depth`` deep, across ``direction``.

    The ditch is centred ``position`` metres along ``direction`` and runs perpendicular to it.
    """
    x, y, res, origin = _grid(size, resolution)
    width, depth = check_positive(width, "width"), check_non_negative(depth, "depth")
    d = _along(x, y, direction) - check_finite_float(position, "position")
    return Terrain(np.where(np.abs(d) <= width / 2, -depth, 0.0), res, origin)


def gap(size=10.0, resolution=0.05, *, width=0.3, depth=1.0, position=0.0, direction=0.0, rng=None) -> Terrain:
    """A gap: a ditch deep enough (1 m by default) that the robot must bridge it."""
    return ditch(size, resolution, width=width, depth=depth, position=position, direction=direction, rng=rng)


def make(kind: str, **params) -> Terrain:
    """Build a terrain by name (one of `KINDS`)."""
    generators = {"plane": plane, "rough": rough, "step": step, "stairs": stairs, "ditch": ditch, "gap": gap}
    if kind not in generators:
        raise InputError(f"unknown terrain kind {kind!r}; expected one of {', '.join(KINDS)}")
    return generators[kind](**params)
