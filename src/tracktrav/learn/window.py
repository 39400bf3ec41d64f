"""Terrain features under the robot, for many states at once, from summed-area tables.

For each state the window is the square of cells of `Terrain.patch_window` (centred on the cell
nearest (x, y), ``2 * ceil(half_size / resolution) + 1`` cells a side). Over its known cells the
least-squares plane z = a u + b v + c (u, v metres from the window's centre cell) gives the slope
atan(hypot(a, b)) and aspect atan2(b, a); the roughness is the population std of the heights about
that plane, exactly as `tracktrav.terrain.features.patch_features` measures a cropped patch. The
ten moments the fit needs come from summed-area tables built once per terrain, so each state costs
O(1) whatever the window size.

`WindowMeasurer.envelope` adds what a plane misses on rough ground: the robot rests on the highest
points under its tracks, not on their mean. The DEM is max-filtered once (a box of
``2 * box_half`` metres); its values at the four corners (+-a, +-w) of the robot's frame and at the
centre give the gradient of that upper envelope along the robot (pitch), across it (roll), its
twist, and how much higher the corners are than the centre (bulge).
"""

from __future__ import annotations

from dataclasses import dataclass

import math

import numba
import numpy as np
from numba import prange

from .._checks import check_positive
from ..terrain.dem import Terrain, check_terrain
from ..terrain.features import add_plane_moments
from ..terrain.surface import TerrainGrid, grid_from_heights, grid_height
from ..transforms import wrap_angle

#: A window needs at least this fraction of known cells to be measured.
MIN_KNOWN_FRACTION = 0.5

#: The mobility model measures two windows: the robot's reach (the paper's patch) and an inner one
#: of this fraction of the reach, about the area under the tracks, which sets the rest attitude.
INNER_FRACTION = 0.35


def inner_half_size(reach: float) -> float:
    """Half side (metres) of the inner window for a robot of this ``reach``."""
    return INNER_FRACTION * float(reach)


#: Corner points of the envelope features: (ENVELOPE_X_FRACTION * reach, outer edge of the tracks).
ENVELOPE_X_FRACTION = 0.6
#: Half side, metres, of the max-filter box of the envelope.
ENVELOPE_BOX_HALF = 0.1


def envelope_geometry(robot) -> tuple[float, float, float]:
    """(a, w, box_half) metres of the envelope features of ``robot`` (see the module docstring)."""
    w = max(abs(t.lateral_offset) + t.width / 2 for t in robot.tracks)
    return ENVELOPE_X_FRACTION * robot.reach, float(w), ENVELOPE_BOX_HALF


@dataclass(frozen=True)
class EnvelopeFeatures:
    """Upper-envelope features under N states, arrays of shape (N,).

    pitch : gradient of the envelope along the robot's x (front higher > 0), dimensionless;
    roll : across it (left higher > 0); twist : (fl - fr - rl + rr) / (4 w); bulge : mean corner
    height minus the centre's, metres; valid : all five points lie on known cells.
    """

    pitch: np.ndarray
    roll: np.ndarray
    twist: np.ndarray
    bulge: np.ndarray
    valid: np.ndarray


@dataclass(frozen=True)
class WindowFeatures:
    """Features of the windows under N states; arrays of shape (N,).

    slope : radians; aspect : radians, direction of steepest ascent, like yaw;
    roughness : metres; heading : yaw - aspect wrapped to [-pi, pi), radians;
    valid : bool, the window lies inside the terrain and has enough known cells (NaN elsewhere).
    """

    slope: np.ndarray
    aspect: np.ndarray
    roughness: np.ndarray
    heading: np.ndarray
    valid: np.ndarray


@numba.njit(cache=True, nogil=True)
def _summed_area_tables(heights: np.ndarray, z0: float) -> np.ndarray:
    """T (rows + 1, cols + 1, 10) with T[r, c, k] = the sum over cells i < r, j < c of moment k:
    known, j, i, j^2, i j, i^2, z, j z, i z, z^2 (z = height - z0; unknown cells count 0)."""
    rows, cols = heights.shape
    out = np.zeros((rows + 1, cols + 1, 10))
    line = np.zeros(10)
    for i in range(rows):
        line[:] = 0.0
        fi = float(i)
        for j in range(cols):
            h = heights[i, j]
            if np.isfinite(h):
                z = h - z0
                add_plane_moments(line, float(j), fi, z)
                line[9] += z * z
            for k in range(10):
                out[i + 1, j + 1, k] = out[i, j + 1, k] + line[k]
    return out


@numba.njit(cache=True, nogil=True)
def _box_max(heights: np.ndarray, k: int) -> np.ndarray:
    """The maximum of ``heights`` (rows, cols) over the (2k + 1)^2 box about each cell, the box clamped
    at the edges (scipy's ``maximum_filter(..., mode="nearest")``), NaN cells left out; NaN where a
    box holds no known cell. Two 1-D passes (a box maximum is the maximum of its rows' maxima)."""
    rows, cols = heights.shape
    along = np.empty((rows, cols))
    for i in range(rows):
        for j in range(cols):
            m = -np.inf
            for d in range(-k, k + 1):
                v = heights[i, min(max(j + d, 0), cols - 1)]
                if v > m:  # False for NaN: unknown cells never win
                    m = v
            along[i, j] = m
    out = np.empty((rows, cols))
    for i in range(rows):
        for j in range(cols):
            m = -np.inf
            for d in range(-k, k + 1):
                v = along[min(max(i + d, 0), rows - 1), j]
                if v > m:
                    m = v
            out[i, j] = m if m > -np.inf else np.nan
    return out


@numba.njit(cache=True, nogil=True, inline="always")
def _envelope_one(top, states, a, w, out, k):
    """out[:, k] = (pitch, roll, twist, bulge, all five points known) of `WindowMeasurer.envelope` at
    state k, reading the max-filtered DEM on its triangulated surface.

    Parameters
    ----------
    top : TerrainGrid of the max-filtered heights (`WindowMeasurer._max_filtered`).
    states : tuple (x, y, yaw) of ndarrays (N,), metres and radians.
    a, w : float, metres, the corners (+-a, +-w) in the robot's frame.
    out : ndarray (5, N), receives column k.
    k : int, the state.
    """
    x, y, yaw = states
    c, s = math.cos(yaw[k]), math.sin(yaw[k])
    fl = grid_height(top, x[k] + a * c - w * s, y[k] + a * s + w * c)
    fr = grid_height(top, x[k] + a * c - (-w) * s, y[k] + a * s + (-w) * c)
    rl = grid_height(top, x[k] + (-a) * c - w * s, y[k] + (-a) * s + w * c)
    rr = grid_height(top, x[k] + (-a) * c - (-w) * s, y[k] + (-a) * s + (-w) * c)
    centre = grid_height(top, x[k] + 0.0 * c - 0.0 * s, y[k] + 0.0 * s + 0.0 * c)
    ok = math.isfinite(fl) and math.isfinite(fr) and math.isfinite(rl) and math.isfinite(rr) and math.isfinite(centre)
    nan = 0.0 if ok else math.nan
    out[0, k] = ((fl + fr) - (rl + rr)) / (4 * a) + nan
    out[1, k] = ((fl + rl) - (fr + rr)) / (4 * w) + nan
    out[2, k] = (fl - fr - rl + rr) / (4 * w) + nan
    out[3, k] = (fl + fr + rl + rr) / 4 - centre + nan
    out[4, k] = 1.0 if ok else 0.0


@numba.njit(cache=True, nogil=True)
def _envelope_serial(top, states, a, w, out):
    for k in range(out.shape[1]):
        _envelope_one(top, states, a, w, out, k)


@numba.njit(cache=True, nogil=True, parallel=True)
def _envelope_parallel(top, states, a, w, out):
    for k in prange(out.shape[1]):
        _envelope_one(top, states, a, w, out, k)


#: Batches at least this large use the parallel kernels (below, waking the threads costs more).
PARALLEL_STATES = 4096


class WindowMeasurer:
    """Summed-area tables of one terrain; call `measure` for batches of states.

    Parameters
    ----------
    terrain : Terrain
    half_size : float
        Half side of the window, metres (the robot's reach for a mobility model).
    """

    def __init__(self, terrain: Terrain, half_size: float):
        self.terrain = check_terrain(terrain)
        self.half = int(np.ceil(check_positive(half_size, "half_size") / terrain.resolution))
        h = terrain.heights
        # Heights about the mean keep the moments well conditioned on DEMs far above zero.
        self._z0 = float(np.nanmean(h))
        from .._checks import check_memory

        check_memory(10 * (h.shape[0] + 1) * (h.shape[1] + 1) * 8, f"the window tables of a {h.shape[0]} x "
                     f"{h.shape[1]} DEM", "crop the DEM or use a coarser one")
        # Summed-area tables with a zero first row and column: T[k, r, c] = sum(values_k[:r, :c]).
        self._tables = _summed_area_tables(np.ascontiguousarray(h, dtype=np.float64), self._z0).transpose(2, 0, 1)

    def _max_filtered(self, box_half: float) -> TerrainGrid:
        """The `TerrainGrid` of the heights max-filtered over boxes of 2 ``box_half`` metres
        (`_box_max`), on the terrain's cells; cached."""
        k = max(1, int(round(check_positive(box_half, "box_half") / self.terrain.resolution)))
        cache = self.__dict__.setdefault("_max_cache", {})
        if k not in cache:
            t = self.terrain
            top = _box_max(np.ascontiguousarray(t.heights, dtype=float), k)
            cache[k] = grid_from_heights(top, (float(t.origin[0]), float(t.origin[1])), float(t.resolution))
        return cache[k]

    def envelope(self, x, y, yaw, a: float, w: float, box_half: float) -> EnvelopeFeatures:
        """Upper-envelope features (see the module docstring) at states (x, y, yaw).

        The max-filtered DEM is read bilinearly at the five points.

        Parameters
        ----------
        x, y, yaw : array_like broadcastable to (N,), metres and radians
        a, w : float, metres, the corners (+-a, +-w) in the robot's frame (`envelope_geometry`).
        box_half : float, metres, half side of the max-filter box.
        """
        x, y, yaw = np.broadcast_arrays(*(np.atleast_1d(np.asarray(v, dtype=float)) for v in (x, y, yaw)))
        x, y, yaw = (v.reshape(-1) for v in (x, y, yaw))
        a, w = check_positive(a, "a"), check_positive(w, "w")
        top = self._max_filtered(box_half)
        out = np.empty((5, len(x)))
        kernel = _envelope_parallel if len(x) >= PARALLEL_STATES else _envelope_serial
        kernel(top, (np.ascontiguousarray(x), np.ascontiguousarray(y), np.ascontiguousarray(yaw)), float(a), float(w),
               out)
        return EnvelopeFeatures(pitch=out[0], roll=out[1], twist=out[2], bulge=out[3], valid=out[4] > 0.5)

    def measure(self, x, y, yaw, half_size: float | None = None) -> WindowFeatures:
        """Features of the windows centred on the cells nearest (x, y).

        Parameters
        ----------
        x, y, yaw : array_like, broadcastable to shape (N,), metres and radians
        half_size : float, optional
            Half side of the windows, metres (default: the measurer's); the tables serve any size.

        Returns
        -------
        WindowFeatures with arrays of shape (N,).
        """
        x, y, yaw = np.broadcast_arrays(*(np.atleast_1d(np.asarray(v, dtype=float)) for v in (x, y, yaw)))
        x, y, yaw = (v.reshape(-1) for v in (x, y, yaw))
        t = self.terrain
        rows, cols = t.shape
        res = t.resolution
        half = self.half if half_size is None else int(np.ceil(check_positive(half_size, "half_size") / res))
        with np.errstate(invalid="ignore"):
            jc = np.rint((x - t.origin[0]) / res)
            ic = np.rint((y - t.origin[1]) / res)
        inside = np.isfinite(jc) & np.isfinite(ic) & (jc - half >= 0) & (ic - half >= 0) \
            & (jc + half < cols) & (ic + half < rows)
        jc = np.where(inside, jc, half).astype(np.int64)
        ic = np.where(inside, ic, half).astype(np.int64)
        i0, i1, j0, j1 = ic - half, ic + half + 1, jc - half, jc + half + 1
        T = self._tables
        s = T[:, i1, j1] - T[:, i0, j1] - T[:, i1, j0] + T[:, i0, j0]  # (10, N)
        n, sj, si, sjj, sij, sii, sz, sjz, siz, szz = s
        jf, if_ = jc.astype(float), ic.astype(float)
        # Moments about the window centre, in metres.
        su = res * (sj - jf * n)
        sv = res * (si - if_ * n)
        suu = res * res * (sjj - 2 * jf * sj + jf * jf * n)
        svv = res * res * (sii - 2 * if_ * si + if_ * if_ * n)
        suv = res * res * (sij - jf * si - if_ * sj + jf * if_ * n)
        suz = res * (sjz - jf * sz)
        svz = res * (siz - if_ * sz)
        full = (2 * half + 1) ** 2
        ok = inside & (n >= max(3.0, MIN_KNOWN_FRACTION * full))
        # Solve the symmetric normal equations [[suu suv su] [suv svv sv] [su sv n]] (a b c) = (suz svz sz)
        # in closed form (cofactors).
        c11, c12, c13 = svv * n - sv * sv, su * sv - suv * n, suv * sv - su * svv
        c22, c23, c33 = suu * n - su * su, suv * su - suu * sv, suu * svv - suv * suv
        det = suu * c11 + suv * c12 + su * c13
        with np.errstate(invalid="ignore", divide="ignore"):
            ok &= np.abs(det) > 1e-9 * np.abs(suu * svv * n)
            inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), np.nan)
        a = (c11 * suz + c12 * svz + c13 * sz) * inv
        b = (c12 * suz + c22 * svz + c23 * sz) * inv
        c = (c13 * suz + c23 * svz + c33 * sz) * inv
        nn = np.where(ok, n, 1.0)
        ss_res = szz - (a * suz + b * svz + c * sz)
        nan = np.where(ok, 0.0, np.nan)
        slope = np.arctan(np.hypot(a, b)) + nan
        aspect = np.arctan2(b, a) + nan
        roughness = np.sqrt(np.maximum(ss_res, 0.0) / nn) + nan
        heading = wrap_angle(yaw - aspect)
        return WindowFeatures(slope, aspect, roughness, heading, ok)


def window_features(terrain: Terrain, x, y, yaw, half_size: float) -> WindowFeatures:
    """Features of the square windows of ``half_size`` metres under states (x, y, yaw).

    See `WindowMeasurer`; build one directly to reuse its tables over many calls.
    """
    return WindowMeasurer(terrain, half_size).measure(x, y, yaw)


__all__ = ["WindowFeatures", "EnvelopeFeatures", "WindowMeasurer", "window_features", "envelope_geometry",
           "inner_half_size"]
