"""Ground clearance G (paper eq. 1): directed Hausdorff distance from the robot's underside to the DEM."""

from __future__ import annotations

import numba
import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.distance import directed_hausdorff

from tracktrav.costs import directed_hausdorff_grid, ground_clearance
from tracktrav.errors import InputError
from tracktrav.terrain import Terrain
from tracktrav.terrain import generators


def _cell_points(terrain: Terrain) -> np.ndarray:
    """Every finite cell centre (x_j, y_i, heights[i, j]) as (N, 3)."""
    x, y = terrain.xy_grid()
    pts = np.column_stack([x.ravel(), y.ravel(), terrain.heights.ravel()])
    return pts[np.isfinite(pts[:, 2])]


def _brute(points, terrain) -> float:
    return float(cKDTree(_cell_points(terrain)).query(points)[0].max())


def _flat(z0=0.3, n=41, res=0.05, origin=(-1.0, -1.0)) -> Terrain:
    return Terrain(np.full((n, n), z0), res, origin)


# ----------------------------------------------------------------------------------- oracles
@pytest.mark.parametrize("h", [0.0, 0.013, 0.07, 0.31])
def test_plate_over_cell_centres_gives_its_height(h):
    terrain = _flat()
    # a 0.6 m x 0.4 m plate whose samples sit straight above cell centres
    xs = -0.3 + 0.05 * np.arange(13)
    ys = -0.2 + 0.05 * np.arange(9)
    gx, gy = np.meshgrid(xs, ys)
    plate = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, 0.3 + h)])
    assert ground_clearance(plate, terrain) == pytest.approx(h, abs=1e-9)


def test_plate_between_cells_gives_the_distance_to_the_nearest_centre():
    # a sample at horizontal offset (dx, dy) from its nearest cell centre is sqrt(dx^2 + dy^2 + h^2) away
    terrain = _flat(z0=0.0)
    h = 0.08
    rng = np.random.default_rng(3)
    xy = rng.uniform(-0.5, 0.5, size=(300, 2))
    plate = np.column_stack([xy, np.full(len(xy), h)])
    nearest = np.round(xy / 0.05) * 0.05
    expected = np.sqrt(((xy - nearest) ** 2).sum(axis=1) + h * h).max()
    assert ground_clearance(plate, terrain) == pytest.approx(expected, abs=1e-12)


def test_plate_under_the_surface_counts_its_depth():
    terrain = _flat(z0=0.3)
    plate = np.array([[0.0, 0.0, 0.25], [0.1, 0.05, 0.3]])
    assert ground_clearance(plate, terrain) == pytest.approx(0.05, abs=1e-12)


def test_clearance_grows_with_roughness():
    xs = np.linspace(-0.3, 0.3, 31)
    ys = np.linspace(-0.2, 0.2, 21)
    gx, gy = np.meshgrid(xs, ys)
    plate = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, 0.1)])
    values = []
    for roughness in [0.0, 0.01, 0.02, 0.04, 0.08]:
        terrain = generators.rough(2.0, 0.05, roughness=roughness, correlation_length=0.1,
                                   rng=np.random.default_rng(11))
        values.append(ground_clearance(plate, terrain))
    # flat: the worst sample is 2 cm off its nearest cell centre in x and in y
    assert values[0] == pytest.approx(np.sqrt(0.1 ** 2 + 2 * 0.02 ** 2), abs=1e-9)
    assert np.all(np.diff(values) > 0), values


# ----------------------------------------------------------------------------------- vs brute force
@pytest.mark.parametrize("seed", range(6))
def test_matches_brute_force_on_random_terrains(seed):
    rng = np.random.default_rng(seed)
    rows, cols = rng.integers(5, 40, size=2)
    res = float(rng.uniform(0.02, 0.2))
    origin = rng.uniform(-3, 3, size=2)
    heights = rng.normal(0, rng.uniform(0.01, 0.5), size=(rows, cols))
    if seed % 2:
        heights[rng.random(heights.shape) < 0.3] = np.nan  # unknown cells are skipped
    terrain = Terrain(heights, res, origin)
    x_min, x_max, y_min, y_max = terrain.bounds
    n = int(rng.integers(1, 400))
    # points over the grid, beyond its edges, above and below the surface
    pts = np.column_stack([rng.uniform(x_min - 0.5, x_max + 0.5, n), rng.uniform(y_min - 0.5, y_max + 0.5, n),
                           rng.uniform(-1.0, 1.0, n)])
    expected = _brute(pts, terrain)
    assert ground_clearance(pts, terrain) == pytest.approx(expected, abs=1e-12)
    assert directed_hausdorff(pts, _cell_points(terrain))[0] == pytest.approx(expected, abs=1e-12)


def test_matches_brute_force_for_the_robot_underside_on_rough_ground():
    from tracktrav.robot.geometry import underside_samples
    from tracktrav.robot.loading import load_robot
    from tracktrav.transforms import matrix_from_rpy

    terrain = generators.rough(3.0, 0.05, roughness=0.05, rng=np.random.default_rng(5))
    samples, _ = underside_samples(load_robot("talos"), 0.02)
    R = matrix_from_rpy(0.1, -0.2, 0.7)
    world = samples @ R.T + np.array([0.2, -0.1, 0.12])
    assert ground_clearance(world, terrain) == pytest.approx(_brute(world, terrain), abs=1e-12)


def test_result_does_not_depend_on_point_order():
    rng = np.random.default_rng(8)
    terrain = generators.rough(2.0, 0.05, roughness=0.03, rng=rng)
    pts = np.column_stack([rng.uniform(-0.5, 0.5, (200, 2)), rng.uniform(0.0, 0.3, 200)])
    a = ground_clearance(pts, terrain)
    b = ground_clearance(pts[rng.permutation(200)], terrain)
    assert a == b


# ----------------------------------------------------------------------------------- unknown terrain
def test_point_with_no_known_cell_within_max_radius_gives_nan():
    heights = np.zeros((21, 21))
    heights[:, :10] = np.nan  # the left half (x < 0) is unknown
    terrain = Terrain(heights, 0.05, (-0.5, -0.5))
    left = np.array([[-0.4, 0.0, 0.1]])
    # nearest known cell centre is at x = 0: 0.4 m away horizontally
    assert ground_clearance(left, terrain) == pytest.approx(np.hypot(0.4, 0.1), abs=1e-12)
    assert np.isnan(ground_clearance(left, terrain, max_radius=0.2))
    assert ground_clearance(left, terrain, max_radius=0.45) == pytest.approx(np.hypot(0.4, 0.1), abs=1e-12)
    right = np.array([[0.2, 0.0, 0.1]])
    assert ground_clearance(right, terrain, max_radius=0.2) == pytest.approx(0.1, abs=1e-12)


def test_kernel_returns_nan_for_all_unknown_heights_and_no_points():
    heights = np.full((4, 4), np.nan)
    assert np.isnan(directed_hausdorff_grid(np.zeros((3, 3)), heights, 0.0, 0.0, 0.1))
    assert np.isnan(directed_hausdorff_grid(np.zeros((0, 3)), np.zeros((4, 4)), 0.0, 0.0, 0.1))


# ----------------------------------------------------------------------------------- numba
@numba.njit(cache=False)
def _batch_from_njit(points, heights, ox, oy, res, shifts):
    out = np.empty(len(shifts))
    moved = np.empty_like(points)
    for k in range(len(shifts)):
        for p in range(points.shape[0]):
            moved[p, 0] = points[p, 0] + shifts[k]
            moved[p, 1] = points[p, 1]
            moved[p, 2] = points[p, 2]
        out[k] = directed_hausdorff_grid(moved, heights, ox, oy, res)
    return out


def test_kernel_is_callable_from_njit_code():
    rng = np.random.default_rng(2)
    terrain = generators.rough(2.0, 0.05, roughness=0.02, rng=rng)
    pts = np.column_stack([rng.uniform(-0.3, 0.3, (50, 2)), np.full(50, 0.1)])
    shifts = np.array([0.0, 0.1, -0.2])
    got = _batch_from_njit(pts, terrain.heights, terrain.origin[0], terrain.origin[1], terrain.resolution, shifts)
    for k, s in enumerate(shifts):
        assert got[k] == ground_clearance(pts + [s, 0.0, 0.0], terrain)


# ----------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("points, message", [
    (np.zeros((5, 2)), r"points must have shape \(P, 3\).*got shape \(5, 2\)"),
    (np.zeros(3), r"points must have shape \(P, 3\).*got shape \(3,\)"),
    (np.zeros((0, 3)), r"points must hold at least one point"),
    ([[0.0, 0.0, np.nan]], r"points must be finite.*row 0"),
    ([["a", "b", "c"]], r"points must be numeric"),
])
def test_bad_points_are_rejected(points, message):
    with pytest.raises(InputError, match=message):
        ground_clearance(points, _flat())


def test_bad_terrain_is_rejected():
    with pytest.raises(InputError, match=r"terrain must be a tracktrav Terrain.*got ndarray"):
        ground_clearance(np.zeros((2, 3)), np.zeros((4, 4)))


@pytest.mark.parametrize("radius", [0.0, -1.0, "far"])
def test_bad_max_radius_is_rejected(radius):
    with pytest.raises(InputError, match=r"max_radius"):
        ground_clearance(np.zeros((2, 3)), _flat(), max_radius=radius)
