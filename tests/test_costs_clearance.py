"""Ground clearance G (paper eq. 1): directed Hausdorff distance from the robot's underside to the DEM."""

from __future__ import annotations

import numba
import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.distance import directed_hausdorff

from tracktrav.costs import directed_hausdorff_grid, directed_hausdorff_surface, ground_clearance, point_triangle_dist2
from tracktrav.errors import InputError
from tracktrav.terrain import Terrain
from tracktrav.terrain import generators
from tracktrav.terrain.surface import grid_from_heights, grid_of


def _cell_points(terrain: Terrain) -> np.ndarray:
    """Every finite cell centre (x_j, y_i, heights[i, j]) as (N, 3)."""
    x, y = terrain.xy_grid()
    pts = np.column_stack([x.ravel(), y.ravel(), terrain.heights.ravel()])
    return pts[np.isfinite(pts[:, 2])]


def _brute(points, terrain) -> float:
    return float(cKDTree(_cell_points(terrain)).query(points)[0].max())


def _flat(z0=0.3, n=41, res=0.05, origin=(-1.0, -1.0)) -> Terrain:
    return Terrain(np.full((n, n), z0), res, origin)


def _cells(points, terrain, **kw):
    return ground_clearance(points, terrain, m_vic="cells", **kw)


# ----------------------------------------------------------------------------------- cells: oracles
@pytest.mark.parametrize("h", [0.0, 0.013, 0.07, 0.31])
def test_plate_over_cell_centres_gives_its_height(h):
    terrain = _flat()
    # a 0.6 m x 0.4 m plate whose samples sit straight above cell centres
    xs = -0.3 + 0.05 * np.arange(13)
    ys = -0.2 + 0.05 * np.arange(9)
    gx, gy = np.meshgrid(xs, ys)
    plate = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, 0.3 + h)])
    assert _cells(plate, terrain) == pytest.approx(h, abs=1e-9)


def test_plate_between_cells_gives_the_distance_to_the_nearest_centre():
    # a sample at horizontal offset (dx, dy) from its nearest cell centre is sqrt(dx^2 + dy^2 + h^2) away
    terrain = _flat(z0=0.0)
    h = 0.08
    rng = np.random.default_rng(3)
    xy = rng.uniform(-0.5, 0.5, size=(300, 2))
    plate = np.column_stack([xy, np.full(len(xy), h)])
    nearest = np.round(xy / 0.05) * 0.05
    expected = np.sqrt(((xy - nearest) ** 2).sum(axis=1) + h * h).max()
    assert _cells(plate, terrain) == pytest.approx(expected, abs=1e-12)


def test_plate_under_the_surface_counts_its_depth():
    terrain = _flat(z0=0.3)
    plate = np.array([[0.0, 0.0, 0.25], [0.1, 0.05, 0.3]])
    assert _cells(plate, terrain) == pytest.approx(0.05, abs=1e-12)


def test_clearance_grows_with_roughness():
    xs = np.linspace(-0.3, 0.3, 31)
    ys = np.linspace(-0.2, 0.2, 21)
    gx, gy = np.meshgrid(xs, ys)
    plate = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, 0.1)])
    values = []
    for roughness in [0.0, 0.01, 0.02, 0.04, 0.08]:
        terrain = generators.rough(2.0, 0.05, roughness=roughness, correlation_length=0.1,
                                   rng=np.random.default_rng(11))
        values.append(_cells(plate, terrain))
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
    assert _cells(pts, terrain) == pytest.approx(expected, abs=1e-12)
    assert directed_hausdorff(pts, _cell_points(terrain))[0] == pytest.approx(expected, abs=1e-12)


def test_matches_brute_force_for_the_robot_underside_on_rough_ground():
    from tracktrav.robot.geometry import underside_samples
    from tracktrav.robot.loading import load_robot
    from tracktrav.transforms import matrix_from_rpy

    terrain = generators.rough(3.0, 0.05, roughness=0.05, rng=np.random.default_rng(5))
    samples, _ = underside_samples(load_robot("talos"), 0.02)
    R = matrix_from_rpy(0.1, -0.2, 0.7)
    world = samples @ R.T + np.array([0.2, -0.1, 0.12])
    assert _cells(world, terrain) == pytest.approx(_brute(world, terrain), abs=1e-12)


def test_result_does_not_depend_on_point_order():
    rng = np.random.default_rng(8)
    terrain = generators.rough(2.0, 0.05, roughness=0.03, rng=rng)
    pts = np.column_stack([rng.uniform(-0.5, 0.5, (200, 2)), rng.uniform(0.0, 0.3, 200)])
    a = _cells(pts, terrain)
    b = _cells(pts[rng.permutation(200)], terrain)
    assert a == b


# ----------------------------------------------------------------------------------- unknown terrain
def test_point_with_no_known_cell_within_max_radius_gives_nan():
    heights = np.zeros((21, 21))
    heights[:, :10] = np.nan  # the left half (x < 0) is unknown
    terrain = Terrain(heights, 0.05, (-0.5, -0.5))
    left = np.array([[-0.4, 0.0, 0.1]])
    # nearest known cell centre is at x = 0: 0.4 m away horizontally
    assert _cells(left, terrain) == pytest.approx(np.hypot(0.4, 0.1), abs=1e-12)
    assert np.isnan(_cells(left, terrain, max_radius=0.2))
    assert _cells(left, terrain, max_radius=0.45) == pytest.approx(np.hypot(0.4, 0.1), abs=1e-12)
    right = np.array([[0.2, 0.0, 0.1]])
    assert _cells(right, terrain, max_radius=0.2) == pytest.approx(0.1, abs=1e-12)


def test_kernel_returns_nan_for_all_unknown_heights_and_no_points():
    heights = np.full((4, 4), np.nan)
    assert np.isnan(directed_hausdorff_grid(np.zeros((3, 3)), grid_from_heights(heights, (0.0, 0.0), 0.1)))
    assert np.isnan(directed_hausdorff_grid(np.zeros((0, 3)), grid_from_heights(np.zeros((4, 4)), (0.0, 0.0), 0.1)))


# ----------------------------------------------------------------------------------- surface: oracles
def _triangles(terrain: Terrain) -> np.ndarray:
    """Every known triangle (T, 3, 3) of the DEM surface: squares split along (i, j) -> (i+1, j+1)."""
    x, y = terrain.xy_grid()
    v = np.stack([x, y, terrain.heights], axis=-1)
    a, b, c, d = v[:-1, :-1], v[:-1, 1:], v[1:, 1:], v[1:, :-1]  # corners 00, 01, 11, 10
    tris = np.concatenate([np.stack([a, b, c], axis=-2).reshape(-1, 3, 3),
                           np.stack([a, c, d], axis=-2).reshape(-1, 3, 3)])
    return tris[np.isfinite(tris).all(axis=(1, 2))]


def _segment_dist(p, a, b):
    ab = b - a
    t = np.clip(((p - a) * ab).sum(-1) / (ab * ab).sum(-1), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


def _triangle_dist(p, tri):
    """Distance from points p (..., 3) to triangles tri (..., 3, 3): the face if the foot lies inside, else an edge."""
    a, b, c = tri[..., 0, :], tri[..., 1, :], tri[..., 2, :]
    n = np.cross(b - a, c - a)
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    h = ((p - a) * n).sum(-1)
    foot = p - h[..., None] * n
    inside = np.ones(h.shape, bool)
    for u, v in ((a, b), (b, c), (c, a)):
        inside &= (np.cross(v - u, foot - u) * n).sum(-1) >= -1e-15
    edges = np.minimum(np.minimum(_segment_dist(p, a, b), _segment_dist(p, b, c)), _segment_dist(p, c, a))
    return np.where(inside, np.abs(h), edges)


def _brute_surface(points, terrain) -> float:
    tris = _triangles(terrain)
    return float(max(_triangle_dist(p[None, :], tris).min() for p in points))


@pytest.mark.parametrize("h", [0.0, 0.013, 0.07, 0.31])
def test_surface_plate_over_flat_ground_gives_its_height_anywhere(h):
    rng = np.random.default_rng(1)
    plate = np.column_stack([rng.uniform(-0.6, 0.6, (500, 2)), np.full(500, 0.3 + h)])
    assert ground_clearance(plate, _flat()) == pytest.approx(h, abs=1e-12)


@pytest.mark.parametrize("slope_deg", [5.0, 20.0, 35.0])
def test_surface_plate_parallel_to_a_slope_is_its_perpendicular_offset(slope_deg):
    b = np.radians(slope_deg)
    terrain = generators.plane(3.0, 0.05, slope=b, aspect=0.7)
    rng = np.random.default_rng(2)
    xy = rng.uniform(-0.5, 0.5, (300, 2))
    h = 0.08  # vertical offset above the plane: h cos(b) perpendicular
    plate = np.column_stack([xy, terrain.height_at(xy[:, 0], xy[:, 1]) + h])
    assert ground_clearance(plate, terrain) == pytest.approx(h * np.cos(b), abs=1e-12)


def test_surface_counts_depth_under_ground_and_ignores_resolution():
    for res in (0.02, 0.05, 0.2):
        terrain = Terrain(np.full((int(2 / res) + 1,) * 2, 0.3), res, (-1.0, -1.0))
        assert ground_clearance([[0.013, -0.027, 0.25], [0.1, 0.05, 0.3]], terrain) == pytest.approx(0.05, abs=1e-12)


def test_surface_clearance_grows_with_roughness():
    xs = np.linspace(-0.3, 0.3, 31)
    ys = np.linspace(-0.2, 0.2, 21)
    gx, gy = np.meshgrid(xs, ys)
    plate = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, 0.1)])
    values = [ground_clearance(plate, generators.rough(2.0, 0.05, roughness=r, correlation_length=0.1,
                                                       rng=np.random.default_rng(11)))
              for r in (0.0, 0.01, 0.02, 0.04, 0.08)]
    assert values[0] == pytest.approx(0.1, abs=1e-12)
    assert np.all(np.diff(values) > 0), values


@pytest.mark.parametrize("seed", range(5))
def test_point_triangle_distance_matches_the_face_or_edge_oracle(seed):
    rng = np.random.default_rng(seed)
    tri = rng.normal(0, 1, (3, 3))
    pts = rng.normal(0, 2, (300, 3))
    got = np.sqrt([point_triangle_dist2(tuple(p), tuple(tri[0]), tuple(tri[1]), tuple(tri[2])) for p in pts])
    np.testing.assert_allclose(got, _triangle_dist(pts, np.broadcast_to(tri, (300, 3, 3))), rtol=0, atol=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_surface_matches_brute_force_on_random_terrains(seed):
    rng = np.random.default_rng(100 + seed)
    rows, cols = rng.integers(3, 25, size=2)
    res = float(rng.uniform(0.02, 0.2))
    heights = rng.normal(0, rng.uniform(0.01, 0.3), size=(rows, cols))
    if seed % 2:
        heights[rng.random(heights.shape) < 0.2] = np.nan
        heights[0, 0] = 0.0
        heights[0, 1] = heights[1, 0] = heights[1, 1] = 0.1  # at least two known triangles
    terrain = Terrain(heights, res, rng.uniform(-3, 3, size=2))
    x_min, x_max, y_min, y_max = terrain.bounds
    n = int(rng.integers(1, 150))
    pts = np.column_stack([rng.uniform(x_min - 0.3, x_max + 0.3, n), rng.uniform(y_min - 0.3, y_max + 0.3, n),
                           rng.uniform(-0.8, 0.8, n)])
    assert ground_clearance(pts, terrain) == pytest.approx(_brute_surface(pts, terrain), abs=1e-12)


def test_surface_matches_brute_force_for_the_robot_underside_on_rough_ground():
    from tracktrav.robot.geometry import underside_samples
    from tracktrav.robot.loading import load_robot
    from tracktrav.transforms import matrix_from_rpy

    terrain = generators.rough(2.0, 0.05, roughness=0.05, rng=np.random.default_rng(5)).crop(0.2, -0.1, 0.55)
    samples, _ = underside_samples(load_robot("talos"), 0.04)
    world = samples @ matrix_from_rpy(0.1, -0.2, 0.7).T + np.array([0.2, -0.1, 0.12])
    assert ground_clearance(world, terrain) == pytest.approx(_brute_surface(world, terrain), abs=1e-12)


def test_surface_point_with_no_known_square_within_max_radius_gives_nan():
    heights = np.zeros((21, 21))
    heights[:, :10] = np.nan  # squares with x < 0 have an unknown corner
    terrain = Terrain(heights, 0.05, (-0.5, -0.5))
    left = np.array([[-0.4, 0.0, 0.1]])
    assert ground_clearance(left, terrain) == pytest.approx(np.hypot(0.4, 0.1), abs=1e-12)
    assert np.isnan(ground_clearance(left, terrain, max_radius=0.2))
    assert ground_clearance([[0.2, 0.0, 0.1]], terrain, max_radius=0.2) == pytest.approx(0.1, abs=1e-12)


def test_surface_kernel_returns_nan_for_unknown_heights_and_no_points():
    assert np.isnan(directed_hausdorff_surface(np.zeros((3, 3)), grid_from_heights(np.full((4, 4), np.nan), (0.0, 0.0), 0.1)))
    assert np.isnan(directed_hausdorff_surface(np.zeros((0, 3)), grid_from_heights(np.zeros((4, 4)), (0.0, 0.0), 0.1)))


@numba.njit(cache=False)
def _surface_from_njit(points, grid):
    return directed_hausdorff_surface(points, grid)


def test_surface_kernel_is_callable_from_njit_code():
    terrain = generators.rough(2.0, 0.05, roughness=0.02, rng=np.random.default_rng(2))
    pts = np.column_stack([np.linspace(-0.3, 0.3, 40), np.zeros(40), np.full(40, 0.1)])
    got = _surface_from_njit(pts, grid_of(terrain))
    assert got == ground_clearance(pts, terrain)


# ----------------------------------------------------------------------------------- numba
@numba.njit(cache=False)
def _batch_from_njit(points, grid, shifts):
    out = np.empty(len(shifts))
    moved = np.empty_like(points)
    for k in range(len(shifts)):
        for p in range(points.shape[0]):
            moved[p, 0] = points[p, 0] + shifts[k]
            moved[p, 1] = points[p, 1]
            moved[p, 2] = points[p, 2]
        out[k] = directed_hausdorff_grid(moved, grid)
    return out


def test_kernel_is_callable_from_njit_code():
    rng = np.random.default_rng(2)
    terrain = generators.rough(2.0, 0.05, roughness=0.02, rng=rng)
    pts = np.column_stack([rng.uniform(-0.3, 0.3, (50, 2)), np.full(50, 0.1)])
    shifts = np.array([0.0, 0.1, -0.2])
    got = _batch_from_njit(pts, grid_of(terrain), shifts)
    for k, s in enumerate(shifts):
        assert got[k] == _cells(pts + [s, 0.0, 0.0], terrain)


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


def test_bad_m_vic_is_rejected():
    with pytest.raises(InputError, match=r"m_vic must be 'surface' or 'cells', got 'mesh'"):
        ground_clearance(np.zeros((2, 3)), _flat(), m_vic="mesh")


@pytest.mark.parametrize("radius", [0.0, -1.0, "far"])
def test_bad_max_radius_is_rejected(radius):
    with pytest.raises(InputError, match=r"max_radius"):
        ground_clearance(np.zeros((2, 3)), _flat(), max_radius=radius)


# ----------------------------------------------------------------------------------- real terrain
def test_real_heightmap_matches_brute_force(data_file):
    """grid_map's demo heightmap (ANYbotics/grid_map, grid_map_demos/data/terrain.png, BSD-3-Clause)."""
    pytest.importorskip("PIL")
    from tracktrav.robot.geometry import underside_samples
    from tracktrav.robot.loading import load_robot
    from tracktrav.terrain.io.image import read_heightmap
    from tracktrav.transforms import matrix_from_rpy

    terrain = read_heightmap(data_file("gridmap/terrain.png"), height_range=(0.0, 1.0), resolution=0.05)
    rng = np.random.default_rng(21)
    samples, _ = underside_samples(load_robot("talos"), 0.04)
    for _ in range(3):
        x, y = rng.uniform(-8, 8, 2)
        patch = terrain.crop(x, y, 0.6)
        z = float(np.nanmax(patch.heights)) + 0.07
        world = samples @ matrix_from_rpy(0.0, 0.0, rng.uniform(-np.pi, np.pi)).T + np.array([x, y, z])
        assert ground_clearance(world, patch) == pytest.approx(_brute_surface(world, patch), abs=1e-12)
        assert _cells(world, patch) == pytest.approx(_brute(world, patch), abs=1e-12)
