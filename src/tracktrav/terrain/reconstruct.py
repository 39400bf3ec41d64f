"""Surface reconstruction as in the paper (section 3; [PP11], [SGS05]): a one-class SVM with a
Gaussian kernel is fitted to the cloud, its zero-level set is extracted by marching cubes as a
polygonal surface, and that surface is sampled to a DEM by vertical ray casting.

The one-class SVM estimates the support of the points: its decision function is positive in a
thin shell around the surface they sample and negative away from it. The slack ``nu`` bounds the
fraction of points treated as outliers (noise and error); the kernel width ``sigma`` sets how far
the estimate spreads (uncertainty), and so how much it smooths. The zero-level set is a closed
shell around the surface; the DEM takes the middle of that shell (``surface="mid"``, unbiased for
noise symmetric about the surface) or its top (``surface="top"``, what a body resting on it meets).

Time is bounded: at most ``max_points`` points are fitted (a seeded random subsample) and the
decision function is evaluated on at most ``max_voxels`` voxels, only those within 3 sigma of a
point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import check_positive
from ..errors import InputError, require
from .clouds import DemLayers, bin_points, check_points, grid_for_bounds
from .dem import Terrain
from .meshes import cast_vertical


@dataclass(frozen=True, eq=False)
class SvmSurface:
    """The zero-level set of the fitted one-class SVM.

    vertices : ndarray of shape (V, 3), metres; faces : ndarray of shape (F, 3), int64;
    n_support : number of support vectors; n_fitted : points fitted.
    """

    vertices: np.ndarray
    faces: np.ndarray
    n_support: int
    n_fitted: int


def svm_surface(points, *, nu: float = 0.05, sigma: float = 0.2, voxel: float | None = None,
                max_points: int = 3000, max_voxels: int = 2_000_000, max_evaluations: int = 150_000,
                max_kernel_evaluations: int = 30_000_000, rng=None) -> SvmSurface:
    """Fit a one-class SVM (Gaussian kernel) to the cloud and extract its zero-level set.

    Parameters
    ----------
    points : array_like of shape (N, 3), metres
    nu : float in (0, 1]
        Slack: an upper bound on the fraction of points left outside the surface (outliers) and a
        lower bound on the fraction of support vectors.
    sigma : float
        Kernel width, metres: k(a, b) = exp(-|a - b|^2 / (2 sigma^2)).
    voxel : float, optional
        Marching-cubes voxel size in x and y, metres (z is sampled 5 times finer: the positive
        region is a thin shell); default sigma / 2, coarsened until the bounds below hold.
    max_points : int
        At most this many points are fitted (a random subsample without replacement).
    max_voxels, max_evaluations, max_kernel_evaluations : int
        Bounds on the grid's voxels, on the voxels (within 3 sigma of a point) where the decision
        function is evaluated, and on those times the support vectors (kernel evaluations, about
        2.5e7 a second here); the voxel is coarsened until all hold. They bound the time.
    rng : numpy.random.Generator or int, optional
        Seed of the subsample.

    Returns
    -------
    SvmSurface

    Raises
    ------
    InputError
        On bad parameters, or when the level set is empty (sigma far too small for the cloud).
    """
    svm = require("sklearn.svm", "io")
    measure = require("skimage.measure", "io")
    from scipy.spatial import cKDTree

    pts = check_points(points)
    nu = float(nu)
    if not 0 < nu <= 1:
        raise InputError(f"SVM slack nu must lie in (0, 1], got {nu!r}")
    sigma = check_positive(sigma, "SVM kernel width sigma")
    if int(max_points) < 10:
        raise InputError(f"max_points must be >= 10, got {max_points!r}")
    rng = np.random.default_rng(rng)
    if len(pts) > max_points:
        pts = pts[rng.choice(len(pts), size=int(max_points), replace=False)]
    if len(pts) < 10:
        raise InputError(f"the SVM needs at least 10 points, got {len(pts)}")
    centre = pts.mean(axis=0)
    local = pts - centre
    model = svm.OneClassSVM(kernel="rbf", gamma=1.0 / (2 * sigma ** 2), nu=nu)
    model.fit(local)
    budget = max(1000, min(int(max_evaluations), int(max_kernel_evaluations) // max(len(model.support_), 1)))

    lo = local.min(axis=0) - 2 * sigma
    hi = local.max(axis=0) + 2 * sigma
    # the positive region is a thin shell about the surface: sample z finer than x and y
    step_xy = check_positive(voxel, "voxel") if voxel is not None else sigma / 2
    tree = cKDTree(local)
    while True:
        steps = np.array([step_xy, step_xy, step_xy / 5])
        if np.prod(np.ceil((hi - lo) / steps) + 1) > max_voxels:
            step_xy *= 1.25
            continue
        axes = [np.arange(lo[k], hi[k] + steps[k], steps[k]) for k in range(3)]
        shape = tuple(len(a) for a in axes)
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        near = tree.query(grid, k=1, distance_upper_bound=3 * sigma, workers=-1)[0] < np.inf
        if near.sum() <= budget:
            break
        # near a surface the count scales as 1 / step_xy^2 (z is tied to step_xy): jump there
        step_xy *= max(1.1, 1.05 * np.sqrt(near.sum() / budget))
    values = np.full(len(grid), np.nan)
    if near.any():
        values[near] = model.decision_function(grid[near])
    floor = min(np.nanmin(values) if near.any() else -1.0, -1e-6)
    values[~near] = floor
    volume = values.reshape(shape)
    # a frame of "outside" voxels closes the shell where the data reach the grid's edge
    volume = np.pad(volume, 1, mode="constant", constant_values=floor)
    if not (volume.max() > 0 > volume.min()):
        raise InputError(f"the SVM's zero-level set is empty (sigma={sigma:g} m, nu={nu:g}); try a larger sigma")
    verts, faces, _, _ = measure.marching_cubes(volume, level=0.0, spacing=tuple(steps))
    verts = verts + (lo - steps) + centre
    return SvmSurface(verts, faces.astype(np.int64), int(len(model.support_)), int(len(pts)))


def dem_from_points_svm(points, resolution: float, *, nu: float = 0.05, sigma: float = 0.2,
                        surface: str = "mid", bounds=None, max_points: int = 3000,
                        max_voxels: int = 2_000_000, max_evaluations: int = 150_000, rng=None) -> DemLayers:
    """A DEM from a gravity-aligned cloud through the SVM surface (the paper's reconstruction).

    Parameters
    ----------
    points : array_like of shape (N, 3), metres, z up
    resolution : float
        Cell size, metres.
    nu, sigma, max_points, max_voxels, max_evaluations, rng
        See `svm_surface`.
    surface : ``"mid"`` or ``"top"``
        Height of a cell: the middle of the zero-level shell above it, or its top.
    bounds : (x_min, x_max, y_min, y_max), optional
        Grid region, metres; default the cloud's extent (the same lattice as `dem_from_points`).

    Returns
    -------
    DemLayers
        ``counts`` are the points per cell of the full cloud; ``filled`` is True where the surface
        has a height but no point fell in the cell (the SVM bridged a gap narrower than its kernel).
    """
    if surface not in ("mid", "top"):
        raise InputError(f"surface must be 'mid' or 'top', got {surface!r}")
    pts = check_points(points)
    res = check_positive(resolution, "resolution")
    _, counts, origin = bin_points(pts, res, "max", bounds)
    rows, cols = counts.shape
    if bounds is not None:
        origin, rows, cols = grid_for_bounds(*bounds, res)
    shell = svm_surface(pts, nu=nu, sigma=sigma, max_points=max_points, max_voxels=max_voxels,
                        max_evaluations=max_evaluations, rng=rng)
    top = cast_vertical(shell.vertices, shell.faces, origin, rows, cols, res)
    if surface == "top":
        heights = top
    else:
        bottom = cast_vertical(shell.vertices, shell.faces, origin, rows, cols, res, lowest=True)
        heights = (top + bottom) / 2
    if not np.isfinite(heights).any():
        raise InputError("the SVM surface covers no cell centre; use a finer resolution or a larger sigma")
    filled = np.isfinite(heights) & (counts == 0)
    return DemLayers(Terrain(heights, res, origin), counts, filled)
