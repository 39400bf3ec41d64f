"""The DEM's triangulated surface (`tracktrav.terrain.surface`, `Terrain.height_at/gradient_at`)
against independent oracles: MuJoCo's own height field (rays cast straight down), exact planes,
the barycentric interpolation of each triangle written out here, and brute-force footprint checks."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from conftest import normal_at
from tracktrav.terrain.dem import Terrain
from tracktrav.terrain.surface import (FOOTPRINT_OFF_MAP, FOOTPRINT_OK, FOOTPRINT_UNKNOWN, footprint_code, grid_of,
                                       grid_from_heights, heights_and_gradients, surface_height,
                                       surface_height_gradient)


def random_dem(rng, rows=23, cols=31, resolution=0.05, amplitude=0.3):
    heights = amplitude * rng.random((rows, cols))
    origin = np.array([rng.uniform(-3, 3), rng.uniform(-3, 3)])
    return Terrain(heights, resolution, origin)


def mujoco_hfield(terrain: Terrain):
    """A MuJoCo model whose height field spans the terrain's cell centres with exact heights.

    MuJoCo maps hfield row r to y = -size_y + 2 size_y r / (nrow - 1) (row 0 at -y) and column c
    likewise along x; the elevation is data * size_z + (geom z). Data are normalised to [0, 1].
    """
    rows, cols = terrain.shape
    hx, hy = (cols - 1) * terrain.resolution / 2, (rows - 1) * terrain.resolution / 2
    lo = float(np.nanmin(terrain.heights))
    zrange = float(np.nanmax(terrain.heights)) - lo
    cx = float(terrain.origin[0] + hx)
    cy = float(terrain.origin[1] + hy)
    xml = f"""<mujoco>
<asset><hfield name="h" nrow="{rows}" ncol="{cols}" size="{hx!r} {hy!r} {zrange!r} 0.1"/></asset>
<worldbody><geom name="ground" type="hfield" hfield="h" pos="{cx!r} {cy!r} {lo!r}"/></worldbody>
</mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    model.hfield_data[:] = ((terrain.heights - lo) / zrange).ravel()
    return model, mujoco.MjData(model)


def ray_down(model, data, x, y, top):
    geomid = np.zeros(1, np.int32)
    dist = mujoco.mj_ray(model, data, np.array([x, y, top]), np.array([0.0, 0.0, -1.0]), None, 1, -1, geomid)
    return top - dist if dist >= 0 else np.nan


def test_height_at_matches_mujoco_ray_on_the_hfield():
    rng = np.random.default_rng(7)
    terrain = random_dem(rng)
    model, data = mujoco_hfield(terrain)
    mujoco.mj_forward(model, data)
    x0, x1, y0, y1 = terrain.bounds
    # stay a hair inside the border (MuJoCo's hfield side walls)
    x = rng.uniform(x0 + 1e-6, x1 - 1e-6, 300)
    y = rng.uniform(y0 + 1e-6, y1 - 1e-6, 300)
    top = float(np.nanmax(terrain.heights)) + 1.0
    expected = np.array([ray_down(model, data, a, b, top) for a, b in zip(x, y)])
    assert np.isfinite(expected).all()
    np.testing.assert_allclose(terrain.height_at(x, y), expected, atol=1e-6, rtol=0)


def test_height_at_matches_mujoco_ray_near_cell_diagonals():
    """Points close to each cell's diagonal (either side) tell the two triangulations apart."""
    rng = np.random.default_rng(8)
    terrain = random_dem(rng, rows=12, cols=14, resolution=0.1, amplitude=0.5)
    model, data = mujoco_hfield(terrain)
    mujoco.mj_forward(model, data)
    rows, cols = terrain.shape
    j = rng.integers(0, cols - 1, 200)
    i = rng.integers(0, rows - 1, 200)
    t = rng.uniform(0.05, 0.95, 200)
    off = rng.choice([-1e-3, 1e-3], 200)
    x = terrain.origin[0] + (j + t + off) * terrain.resolution
    y = terrain.origin[1] + (i + t - off) * terrain.resolution
    top = float(terrain.heights.max()) + 1.0
    expected = np.array([ray_down(model, data, a, b, top) for a, b in zip(x, y)])
    np.testing.assert_allclose(terrain.height_at(x, y), expected, atol=1e-6, rtol=0)


def barycentric_height(heights, origin, res, x, y):
    """Independent formula: the triangle of the diagonal (i, j)-(i+1, j+1) that holds (x, y), and
    the plane through its three corners."""
    fx, fy = (x - origin[0]) / res, (y - origin[1]) / res
    j, i = min(int(np.floor(fx)), heights.shape[1] - 2), min(int(np.floor(fy)), heights.shape[0] - 2)
    tx, ty = fx - j, fy - i
    if tx >= ty:
        corners = [(0, 0), (1, 0), (1, 1)]  # (dx, dy): 00, 01, 11
    else:
        corners = [(0, 0), (1, 1), (0, 1)]  # 00, 11, 10
    P = np.array([[dx, dy, 1.0] for dx, dy in corners])
    z = np.array([heights[i + dy, j + dx] for dx, dy in corners])
    a, b, c = np.linalg.solve(P, z)
    return a * tx + b * ty + c, a / res, b / res


def test_linear_inside_each_triangle_with_the_main_diagonal():
    rng = np.random.default_rng(3)
    terrain = random_dem(rng, rows=9, cols=11, resolution=0.2)
    x0, x1, y0, y1 = terrain.bounds
    x = rng.uniform(x0, x1, 400)
    y = rng.uniform(y0, y1, 400)
    got = heights_and_gradients(grid_of(terrain), x, y)
    expected = np.array([barycentric_height(terrain.heights, terrain.origin, terrain.resolution, a, b)
                         for a, b in zip(x, y)])
    np.testing.assert_allclose(got, expected, atol=1e-12, rtol=0)
    gx, gy = terrain.gradient_at(x, y)
    np.testing.assert_allclose(gx, expected[:, 1], atol=1e-12)
    np.testing.assert_allclose(gy, expected[:, 2], atol=1e-12)
    # at the cell centres the surface is the DEM
    xs, ys = terrain.xy_grid()
    np.testing.assert_allclose(terrain.height_at(xs, ys), terrain.heights, atol=1e-12)
    # the numba scalars agree with the vectorised ones
    inv = 1.0 / terrain.resolution
    for k in range(20):
        h = surface_height(terrain.heights, terrain.origin[0], terrain.origin[1], inv, x[k], y[k])
        hg = surface_height_gradient(terrain.heights, terrain.origin[0], terrain.origin[1], inv, x[k], y[k])
        assert h == pytest.approx(expected[k, 0], abs=1e-12)
        np.testing.assert_allclose(hg, expected[k], atol=1e-12)


def test_the_surface_is_continuous_across_triangle_edges():
    """A point on the diagonal and on a cell edge gets one height whichever triangle reads it."""
    rng = np.random.default_rng(4)
    terrain = random_dem(rng, rows=6, cols=6, resolution=0.1)
    o, r = terrain.origin, terrain.resolution
    for i in range(5):
        for j in range(5):
            t = rng.uniform(0.1, 0.9)
            a, b = o[0] + (j + t) * r, o[1] + (i + t) * r
            eps = 1e-9
            h_lo = terrain.height_at(a + eps, b - eps)
            h_hi = terrain.height_at(a - eps, b + eps)
            mid = (1 - t) * terrain.heights[i, j] + t * terrain.heights[i + 1, j + 1]
            assert h_lo == pytest.approx(mid, abs=1e-7)
            assert h_hi == pytest.approx(mid, abs=1e-7)


@pytest.mark.parametrize("a, b, c", [(0.0, 0.0, 0.3), (0.3, -0.2, 1.0), (-1.2, 0.7, -2.5)])
def test_exact_on_planes(a, b, c):
    res = 0.05
    origin = np.array([-1.0, 0.5])
    xs = origin[0] + res * np.arange(40)
    ys = origin[1] + res * np.arange(30)
    X, Y = np.meshgrid(xs, ys)
    terrain = Terrain(a * X + b * Y + c, res, origin)
    rng = np.random.default_rng(5)
    x = rng.uniform(xs[0], xs[-1], 500)
    y = rng.uniform(ys[0], ys[-1], 500)
    np.testing.assert_allclose(terrain.height_at(x, y), a * x + b * y + c, atol=1e-12)
    gx, gy = terrain.gradient_at(x, y)
    np.testing.assert_allclose(gx, a, atol=1e-11)
    np.testing.assert_allclose(gy, b, atol=1e-11)
    n = np.array([-a, -b, 1.0]) / math.sqrt(a * a + b * b + 1)
    np.testing.assert_allclose(normal_at(terrain, x, y), np.broadcast_to(n, (500, 3)), atol=1e-11)


def test_nan_outside_and_on_triangles_with_an_unknown_corner():
    rng = np.random.default_rng(6)
    h = rng.random((8, 10))
    h[3, 4] = np.nan
    terrain = Terrain(h, 0.1, (0.0, 0.0))
    # outside the cell-centre bounds, a hair out and far out
    x = np.array([-1e-9, 0.9 + 1e-9, 0.5, 0.5, -50.0, np.nan])
    y = np.array([0.3, 0.3, -1e-9, 0.7 + 1e-9, 0.2, 0.2])
    assert np.isnan(terrain.height_at(x, y)).all()
    gx, gy = terrain.gradient_at(x, y)
    assert np.isnan(gx).all() and np.isnan(gy).all()
    assert np.isnan(normal_at(terrain, x, y)).all()
    # on the border itself it is known
    assert np.isfinite(terrain.height_at(np.array([0.0, 0.9, 0.9]), np.array([0.0, 0.0, 0.7]))).all()
    # each of the six triangles around the unknown vertex (i=3, j=4) is NaN; neighbours beyond are not
    cx, cy = 0.4, 0.3
    for dx, dy in [(0.03, 0.01), (0.01, 0.03), (-0.03, -0.01), (-0.01, -0.03), (0.05, -0.02), (-0.05, 0.02)]:
        assert np.isnan(terrain.height_at(cx + dx, cy + dy)), (dx, dy)
    # triangles that do not have (3, 4) as a corner stay known
    for px, py in [(0.32, 0.38),   # cell (3, 3), above its diagonal
                   (0.48, 0.22),   # cell (2, 4), below its diagonal
                   (0.25, 0.25), (0.55, 0.35), (0.45, 0.45 + 0.1)]:
        assert np.isfinite(terrain.height_at(px, py)), (px, py)


def test_slope_blocks_bound_the_finite_difference_gradient():
    rng = np.random.default_rng(9)
    rows, cols, res = 37, 45, 0.04
    h = np.cumsum(rng.normal(0, 0.02, (rows, cols)), axis=1) + 0.3 * rng.random((rows, cols))
    h[rng.random((rows, cols)) < 0.03] = np.nan
    grid = grid_from_heights(h, (0.0, 0.0), res)
    B = 8
    assert grid.slope_blocks.shape == (-(-rows // B), -(-cols // B))
    # central finite differences well inside the triangles of random cells
    terrain = Terrain(h, res, (0.0, 0.0))
    n = 4000
    fx = rng.uniform(0, cols - 1, n)
    fy = rng.uniform(0, rows - 1, n)
    x, y = fx * res, fy * res
    eps = 1e-6 * res
    gx = (terrain.height_at(x + eps, y) - terrain.height_at(x - eps, y)) / (2 * eps)
    gy = (terrain.height_at(x, y + eps) - terrain.height_at(x, y - eps)) / (2 * eps)
    slope = np.hypot(gx, gy)
    # the bound of the tile holding any corner of the point's triangle covers that triangle
    i0, j0 = np.minimum(np.floor(fy).astype(int), rows - 2), np.minimum(np.floor(fx).astype(int), cols - 2)
    lower = (fx - j0) >= (fy - i0)  # triangle (00, 01, 11), else (00, 11, 10)
    third_i, third_j = np.where(lower, i0, i0 + 1), np.where(lower, j0 + 1, j0)
    bound = np.full(n, np.inf)
    for ci, cj in ((i0, j0), (i0 + 1, j0 + 1), (third_i, third_j)):
        bound = np.minimum(bound, grid.slope_blocks[ci // B, cj // B])
    ok = np.isfinite(slope)
    assert ok.sum() > 0.7 * n
    assert np.all(slope[ok] <= bound[ok] * (1 + 1e-6) + 1e-9)
    # without unknown cells the largest bound is sqrt(2) x the steepest triangle edge of the DEM
    h_known = np.where(np.isnan(h), 0.0, h)
    full = grid_from_heights(np.nan_to_num(h_known), (0.0, 0.0), res)
    d = max(np.abs(np.diff(h_known, axis=0)).max(), np.abs(np.diff(h_known, axis=1)).max(),
            np.abs(h_known[1:, 1:] - h_known[:-1, :-1]).max())
    assert full.slope_blocks.max() == pytest.approx(math.sqrt(2) * d / res, rel=1e-12)


def brute_footprint(h, origin, res, x, y, reach):
    """The rule written out: every lattice point (cell centre, on the grid or beyond it) within
    reach + sqrt(2) resolution of (x, y) must be a cell of the grid, and a known one."""
    rows, cols = h.shape
    rc = reach + math.sqrt(2) * res
    pad = int(rc / res) + 3
    j = np.arange(-pad, cols + pad)
    i = np.arange(-pad, rows + pad)
    jj, ii = np.meshgrid(j, i)
    near = np.hypot(origin[0] + jj * res - x, origin[1] + ii * res - y) <= rc
    on_grid = (jj >= 0) & (jj < cols) & (ii >= 0) & (ii < rows)
    if (near & ~on_grid).any():
        return FOOTPRINT_OFF_MAP
    hh = np.full(jj.shape, 0.0)
    hh[pad:pad + rows, pad:pad + cols] = h
    if np.isnan(hh[near]).any():
        return FOOTPRINT_UNKNOWN
    return FOOTPRINT_OK


def test_footprint_code_against_brute_force():
    rng = np.random.default_rng(10)
    rows, cols, res = 100, 120, 0.05
    h = rng.random((rows, cols)) * 0.2
    holes = rng.random((rows, cols)) < 0.0006
    h[holes] = np.nan
    origin = (1.0, -2.0)
    grid = grid_from_heights(h, origin, res)
    reach = 0.6
    counts = {FOOTPRINT_OK: 0, FOOTPRINT_OFF_MAP: 0, FOOTPRINT_UNKNOWN: 0}
    for _ in range(600):
        x = origin[0] + rng.uniform(-0.5, (cols - 1) * res + 0.5)
        y = origin[1] + rng.uniform(-0.5, (rows - 1) * res + 0.5)
        code, smax = footprint_code(grid, x, y, reach)
        expected = brute_footprint(h, origin, res, x, y, reach)
        # an exact tie on the disc's edge may go either way; random points do not hit one
        assert code == expected, (x, y, code, expected)
        counts[expected] += 1
        if code == FOOTPRINT_OK:
            assert smax >= 0.0 and math.isfinite(smax)
    assert min(counts.values()) >= 20, counts
    # non-finite positions are off the map
    for x, y in ((np.nan, 0.0), (0.0, np.inf), (1e300, 0.0)):
        assert footprint_code(grid, x, y, reach)[0] == FOOTPRINT_OFF_MAP


def test_footprint_unknown_cell_just_within_and_just_beyond_reach():
    res, reach = 0.05, 0.5
    h = np.zeros((61, 61))
    origin = (0.0, 0.0)
    x = y = 30 * res
    rc = reach + math.sqrt(2) * res
    # an unknown cell on the +x axis at distance just inside / just outside rc
    j_in = 30 + int(math.floor(rc / res))
    h_in = h.copy()
    h_in[30, j_in] = np.nan
    assert footprint_code(grid_from_heights(h_in, origin, res), x, y, reach)[0] == FOOTPRINT_UNKNOWN
    h_out = h.copy()
    h_out[30, j_in + 1] = np.nan
    assert footprint_code(grid_from_heights(h_out, origin, res), x, y, reach)[0] == FOOTPRINT_OK
    # the slope bound of a plane of slope 0.3 along x: sqrt(2) * 0.3
    X, _ = np.meshgrid(np.arange(61) * res, np.arange(61) * res)
    code, smax = footprint_code(grid_from_heights(0.3 * X, origin, res), x, y, reach)
    assert code == FOOTPRINT_OK
    assert smax == pytest.approx(math.sqrt(2) * 0.3, rel=1e-9)
