"""Point clouds to DEMs: rigid transforms, crop and range filters, outlier removal, binning, hole filling.

Everything here takes arrays (points of shape (N, 3), metres) and returns arrays or a `DemLayers`;
file formats live in `terrain.io`.

A DEM must not invent ground it never saw: `fill_holes` fills only unknown regions no wider than
``max_hole`` metres; wider ones (the blind zone under a robot, the space beyond the sensor's range)
stay NaN. Every DEM built here carries its per-cell point counts and a mask of the filled cells.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import check_finite_float, check_non_negative, check_positive
from ..errors import InputError
from .dem import Terrain

STATISTICS = ("max", "mean", "median", "min")

#: largest deviation of R^T R from I (Frobenius) accepted for a rotation given with 3 decimals
RIGID_TOLERANCE = 5e-3


@dataclass(frozen=True, eq=False)
class DemLayers:
    """A DEM with the layers that say where its heights came from.

    Parameters
    ----------
    terrain : Terrain
        The heights; NaN = never observed (or in a hole wider than the fill limit).
    counts : ndarray of shape (rows, cols), int32
        Number of points that fell in each cell (0 for filled and unknown cells).
    filled : ndarray of shape (rows, cols), bool
        True where the height was interpolated by hole filling, not measured.
    """

    terrain: Terrain
    counts: np.ndarray
    filled: np.ndarray

    def __post_init__(self):
        shape = self.terrain.shape
        counts = np.asarray(self.counts, dtype=np.int32)
        filled = np.asarray(self.filled, dtype=bool)
        if counts.shape != shape or filled.shape != shape:
            raise InputError(f"DEM layers must match the heights' shape {shape}, got counts {counts.shape} "
                             f"and filled {filled.shape}")
        object.__setattr__(self, "counts", counts)
        object.__setattr__(self, "filled", filled)

    def layers(self) -> dict[str, np.ndarray]:
        """The extra layers by the key they take in a `.npz` DEM: ``counts`` and ``filled``."""
        return {"counts": self.counts, "filled": self.filled}


# ---------------------------------------------------------------------------------------- checks
def check_points(points, name: str = "points") -> np.ndarray:
    """Return ``points`` as a float64 array of shape (N, 3) with N >= 1, all finite.

    Raises
    ------
    InputError
        If the shape is wrong, the cloud is empty or a coordinate is NaN/inf (drop no-return points
        before, as the readers in `terrain.io` do).
    """
    try:
        arr = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be numeric (x, y, z) rows, got {type(points).__name__}") from None
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(f"{name} must have shape (N, 3) of (x, y, z), got shape {arr.shape}")
    if arr.shape[0] == 0:
        raise InputError(f"{name} is empty: the cloud has no points (after filtering)")
    bad = ~np.isfinite(arr).all(axis=1)
    if bad.any():
        raise InputError(f"{name} has {int(bad.sum())} point(s) with NaN/inf coordinates (first at row "
                         f"{int(np.argmax(bad))}); drop no-return points first")
    return arr


def check_rigid_transform(matrix, name: str = "transform") -> np.ndarray:
    """Return a 4 x 4 rigid transform from a 4 x 4 or 3 x 4 matrix.

    The rotation block must be orthonormal within `RIGID_TOLERANCE` (calibration files often keep
    3 decimals: 0.707) with determinant +1; it is then projected onto the nearest rotation (SVD), so
    the transform applied is exactly rigid.

    Parameters
    ----------
    matrix : array_like of shape (4, 4) or (3, 4), or 16 / 12 numbers row-major
    name : str
        Named in error messages.

    Returns
    -------
    ndarray of shape (4, 4), float64

    Raises
    ------
    InputError
        If the shape is wrong, a value is not finite, the last row of a 4 x 4 is not (0, 0, 0, 1),
        or the rotation is not orthonormal with determinant +1 (a scale, shear or mirror).
    """
    try:
        arr = np.asarray(matrix, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a 4x4 or 3x4 matrix of numbers, got {matrix!r}") from None
    if arr.ndim == 1 and arr.size in (12, 16):
        arr = arr.reshape(-1, 4)
    if arr.shape not in ((4, 4), (3, 4)):
        raise InputError(f"{name} must be a 4x4 or 3x4 matrix (16 or 12 numbers, row-major), got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise InputError(f"{name} has NaN/inf entries")
    if arr.shape == (4, 4) and not np.allclose(arr[3], [0, 0, 0, 1], atol=1e-9):
        raise InputError(f"{name}: the last row of a 4x4 transform must be 0 0 0 1, got {arr[3].tolist()}")
    rot = arr[:3, :3]
    err = float(np.linalg.norm(rot.T @ rot - np.eye(3)))
    det = float(np.linalg.det(rot))
    if err > RIGID_TOLERANCE or det <= 0:
        raise InputError(f"{name} is not rigid: its rotation block must be orthonormal with determinant +1 "
                         f"(got |R^T R - I| = {err:.3g}, det = {det:.4g}); scale, shear and mirrors are not allowed")
    u, _, vt = np.linalg.svd(rot)
    out = np.eye(4)
    out[:3, :3] = u @ vt
    out[:3, 3] = arr[:3, 3]
    return out


def transform_points(points, matrix) -> np.ndarray:
    """Apply a rigid transform: ``p' = R p + t``.

    Parameters
    ----------
    points : array_like of shape (N, 3), metres
    matrix : array_like of shape (4, 4) or (3, 4)
        Checked by `check_rigid_transform`.

    Returns
    -------
    ndarray of shape (N, 3), float64, metres
    """
    points = check_points(points)
    T = check_rigid_transform(matrix)
    return points @ T[:3, :3].T + T[:3, 3]


# --------------------------------------------------------------------------------------- filters
def crop_box_mask(points, box) -> np.ndarray:
    """Mask of the points inside ``box`` = (x_min, x_max, y_min, y_max[, z_min, z_max]), metres."""
    points = np.asarray(points, dtype=float)
    try:
        b = np.asarray(box, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(f"crop box must be 4 or 6 numbers (x_min, x_max, y_min, y_max[, z_min, z_max]), got {box!r}") from None
    if b.size not in (4, 6) or not np.all(np.isfinite(b)):
        raise InputError(f"crop box must be 4 or 6 finite numbers (x_min, x_max, y_min, y_max[, z_min, z_max]), got {box!r}")
    lo, hi = b[0::2], b[1::2]
    if np.any(hi <= lo):
        raise InputError(f"crop box must have each max > min (x_min, x_max, y_min, y_max[, z_min, z_max]), got {b.tolist()}")
    k = b.size // 2
    return np.all((points[:, :k] >= lo) & (points[:, :k] <= hi), axis=1)


def range_mask(points, min_range: float = 0.0, max_range: float | None = None, center=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Mask of the points whose 3D distance from ``center`` lies in [min_range, max_range], metres.

    ``min_range`` drops the robot's own body, ``max_range`` the sparse far returns.
    """
    points = np.asarray(points, dtype=float)
    rmin = check_non_negative(min_range, "min_range")
    rmax = np.inf if max_range is None else check_positive(max_range, "max_range")
    if rmax <= rmin:
        raise InputError(f"max_range ({rmax:g} m) must be greater than min_range ({rmin:g} m)")
    c = np.asarray(center, dtype=float).reshape(3)
    r = np.linalg.norm(points - c, axis=1)
    return (r >= rmin) & (r <= rmax)


def outlier_mask(points, neighbors: int = 8, std_ratio: float = 2.0) -> np.ndarray:
    """Statistical outlier removal (as PCL's): keep points whose mean distance to their ``neighbors``
    nearest neighbours is at most mean + ``std_ratio`` * std of that distance over the cloud.

    Returns
    -------
    ndarray of shape (N,), bool: True = keep.
    """
    from scipy.spatial import cKDTree

    points = check_points(points)
    k = int(neighbors)
    if k < 1:
        raise InputError(f"outlier neighbors must be >= 1, got {neighbors!r}")
    ratio = check_positive(std_ratio, "outlier std_ratio")
    if points.shape[0] <= k:
        return np.ones(points.shape[0], dtype=bool)
    dist, _ = cKDTree(points).query(points, k=k + 1, workers=-1)
    mean_d = dist[:, 1:].mean(axis=1)
    return mean_d <= mean_d.mean() + ratio * mean_d.std()


# ----------------------------------------------------------------------------------------- grid
def grid_for_bounds(x_min: float, x_max: float, y_min: float, y_max: float, resolution: float):
    """(origin (2,), rows, cols) of the grid whose cells cover [x_min, x_max] x [y_min, y_max].

    Cells are aligned to multiples of ``resolution`` (cell centres at k * resolution), so DEMs of
    the same resolution from different clouds share a lattice.
    """
    res = check_positive(resolution, "resolution")
    j0 = int(np.floor(x_min / res + 0.5))
    j1 = int(np.floor(x_max / res + 0.5))
    i0 = int(np.floor(y_min / res + 0.5))
    i1 = int(np.floor(y_max / res + 0.5))
    cols = max(j1 - j0 + 1, 2)
    rows = max(i1 - i0 + 1, 2)
    if rows * cols > 200_000_000:
        raise InputError(f"a {rows} x {cols} grid at {res:g} m is too large; use a coarser resolution or a crop box")
    return np.array([j0 * res, i0 * res]), rows, cols


def parse_statistic(statistic) -> float | str:
    """``'max'``, ``'min'``, ``'mean'``, ``'median'`` or a percentile (``'p90'``, ``90``) -> 'mean' or q in [0, 100]."""
    if isinstance(statistic, str):
        s = statistic.strip().lower()
        if s == "mean":
            return "mean"
        named = {"max": 100.0, "min": 0.0, "median": 50.0}
        if s in named:
            return named[s]
        if s.startswith("p"):
            s = s[1:]
        try:
            q = float(s)
        except ValueError:
            raise InputError(f"statistic must be one of {', '.join(STATISTICS)} or a percentile like p90, "
                             f"got {statistic!r}") from None
    else:
        q = check_finite_float(statistic, "statistic percentile")
    if not 0 <= q <= 100:
        raise InputError(f"statistic percentile must lie in [0, 100], got {q:g}")
    return q


def bin_points(points, resolution: float, statistic="max", bounds=None):
    """Bin points to grid cells and reduce each cell's heights with ``statistic``.

    Parameters
    ----------
    points : array_like of shape (N, 3), metres
    resolution : float
        Cell size, metres.
    statistic : str or float
        ``max`` (the top surface a robot meets; default), ``mean``, ``median``, ``min`` or a
        percentile ``pQ`` / ``Q`` in [0, 100] (linear interpolation between order statistics).
    bounds : (x_min, x_max, y_min, y_max), optional
        Region of the grid, metres; default the points' extent. Points outside are ignored.

    Returns
    -------
    heights : ndarray of shape (rows, cols), float64, metres (NaN where no point fell)
    counts : ndarray of shape (rows, cols), int32
    origin : ndarray of shape (2,), metres
    """
    pts = check_points(points)
    res = check_positive(resolution, "resolution")
    stat = parse_statistic(statistic)
    if bounds is None:
        lo, hi = pts[:, :2].min(axis=0), pts[:, :2].max(axis=0)
        bounds = (lo[0], hi[0], lo[1], hi[1])
    b = [check_finite_float(v, "bounds") for v in bounds]
    origin, rows, cols = grid_for_bounds(*b, res)
    j = np.floor((pts[:, 0] - origin[0]) / res + 0.5).astype(np.int64)
    i = np.floor((pts[:, 1] - origin[1]) / res + 0.5).astype(np.int64)
    keep = (j >= 0) & (j < cols) & (i >= 0) & (i < rows)
    flat = i[keep] * cols + j[keep]
    z = pts[keep, 2]
    n = rows * cols
    counts = np.bincount(flat, minlength=n)
    out = np.full(n, np.nan)
    seen = counts > 0
    if stat == "mean":
        out[seen] = np.bincount(flat, weights=z, minlength=n)[seen] / counts[seen]
    elif stat == 100.0:
        acc = np.full(n, -np.inf)
        np.maximum.at(acc, flat, z)
        out[seen] = acc[seen]
    elif stat == 0.0:
        acc = np.full(n, np.inf)
        np.minimum.at(acc, flat, z)
        out[seen] = acc[seen]
    elif flat.size:
        # one float key sorts by cell, then by height within the cell (faster than lexsort)
        z_lo, z_span = z.min(), max(float(np.ptp(z)), 1e-12)
        order = np.argsort(flat + (z - z_lo) / (z_span * (1 + 1e-9)) * 0.999)
        zs = z[order]
        cells = np.flatnonzero(seen)
        starts = np.concatenate([[0], np.cumsum(counts[cells])[:-1]])
        pos = starts + stat / 100.0 * (counts[cells] - 1)
        lo_i = np.floor(pos).astype(np.int64)
        hi_i = np.minimum(lo_i + 1, starts + counts[cells] - 1)
        frac = pos - lo_i
        out[cells] = zs[lo_i] * (1 - frac) + zs[hi_i] * frac
    return out.reshape(rows, cols), counts.reshape(rows, cols).astype(np.int32), origin


def fill_holes(heights, resolution: float, max_hole: float):
    """Fill unknown regions no wider than ``max_hole`` metres; wider ones stay NaN.

    A connected region of unknown cells (4-connected) is a fillable hole when its width is at most
    ``max_hole`` and it does not touch the grid border (beyond the border nothing was seen). The width
    is ``2 d - resolution`` with d the largest distance from a cell of the region to the nearest known
    cell centre: a hole of n cells across is n * resolution wide. Its cells get the mean of their
    known 8-neighbours, peeled inward ring by ring.

    Parameters
    ----------
    heights : ndarray of shape (rows, cols), metres, NaN = unknown
    resolution : float, metres per cell
    max_hole : float
        Widest hole filled, metres; 0 fills nothing.

    Returns
    -------
    filled_heights : ndarray of shape (rows, cols), float64
    filled : ndarray of shape (rows, cols), bool (True where a value was interpolated)
    """
    from scipy import ndimage

    h = np.array(heights, dtype=np.float64)
    res = check_positive(resolution, "resolution")
    limit = check_non_negative(max_hole, "max_hole")
    unknown = np.isnan(h)
    filled = np.zeros(h.shape, dtype=bool)
    if limit == 0 or not unknown.any() or unknown.all():
        return h, filled
    labels, count = ndimage.label(unknown)
    dist = ndimage.distance_transform_edt(unknown) * res  # to the nearest known cell centre
    widest = ndimage.maximum(dist, labels, index=np.arange(1, count + 1))
    border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    ok = np.zeros(count + 1, dtype=bool)
    ok[1:] = 2 * np.asarray(widest) - res <= limit + 1e-9
    ok[border] = False
    todo = ok[labels] & unknown
    kernel = np.ones((3, 3))
    kernel[1, 1] = 0
    while todo.any():
        known = ~np.isnan(h)
        vals = ndimage.convolve(np.where(known, h, 0.0), kernel, mode="constant")
        cnt = ndimage.convolve(known.astype(float), kernel, mode="constant")
        ring = todo & (cnt > 0)
        if not ring.any():  # cannot happen for a region adjacent to known cells; guard anyway
            break
        h[ring] = vals[ring] / cnt[ring]
        filled |= ring
        todo &= ~ring
    return h, filled


def dem_from_points(points, resolution: float, *, statistic="max", bounds=None, max_hole: float = 0.0,
                    min_points: int = 1) -> DemLayers:
    """A DEM from a gravity-aligned point cloud by binning (the fast path).

    Parameters
    ----------
    points : array_like of shape (N, 3), metres, z up
    resolution : float
        Cell size, metres.
    statistic : str or float
        Per-cell reduction, see `bin_points`.
    bounds : (x_min, x_max, y_min, y_max), optional
        Grid region, metres; default the cloud's extent.
    max_hole : float
        Widest unknown region to fill by interpolation, metres (0 = none); see `fill_holes`.
    min_points : int
        Cells with fewer points are unknown (a single stray return is not ground).

    Returns
    -------
    DemLayers
    """
    heights, counts, origin = bin_points(points, resolution, statistic, bounds)
    m = int(min_points)
    if m < 1:
        raise InputError(f"min_points must be >= 1, got {min_points!r}")
    heights[counts < m] = np.nan
    if not np.isfinite(heights).any():
        raise InputError(f"no cell has at least {m} point(s): the cloud is empty in the grid region")
    heights, filled = fill_holes(heights, resolution, max_hole)
    return DemLayers(Terrain(heights, resolution, origin), counts, filled)
