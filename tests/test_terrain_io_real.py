"""The real files: the noisy plane (binning and the SVM surface), the MARV lidar scan in its base frame,
and the paper's SVM reconstruction on small synthetic clouds."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import real_file

from tracktrav.errors import InputError
from tracktrav.terrain.clouds import dem_from_points
from tracktrav.terrain.features import fit_plane
from tracktrav.terrain.io import import_terrain, load_points
from tracktrav.terrain.io.transforms import transform_from_file
from tracktrav.terrain.reconstruct import dem_from_points_svm, svm_surface

pytest.importorskip("sklearn")
pytest.importorskip("skimage")

PLANE_NOISE = 0.0258  # std (m) of the noisy plane's points about their least-squares plane


def plane_rms(layers, coef):
    x, y = layers.terrain.xy_grid()
    r = layers.terrain.heights - (coef[0] * x + coef[1] * y + coef[2])
    return float(np.sqrt(np.nanmean(r ** 2)))


@pytest.fixture(scope="module")
def noisy_plane():
    pts = load_points(real_file("gridmap/plane_noisy.pcd"))
    design = np.column_stack([pts[:, 0], pts[:, 1], np.ones(len(pts))])
    coef, *_ = np.linalg.lstsq(design, pts[:, 2], rcond=None)
    return pts, coef


def test_noisy_plane_file(noisy_plane):
    pts, coef = noisy_plane
    assert pts.shape == (56423, 3)
    resid = pts[:, 2] - (coef[0] * pts[:, 0] + coef[1] * pts[:, 1] + coef[2])
    assert resid.std() == pytest.approx(PLANE_NOISE, abs=5e-4)


@pytest.mark.parametrize("statistic,limit", [("mean", 0.25), ("median", 0.35)])
def test_noisy_plane_gives_a_plane_within_its_noise(noisy_plane, statistic, limit):
    pts, coef = noisy_plane
    d = dem_from_points(pts, 0.05, statistic=statistic)
    # a cell's mean of ~25 points has std noise / 5; allow for the sparse edge cells
    assert plane_rms(d, coef) < limit * PLANE_NOISE
    x, y = d.terrain.xy_grid()
    fitted = fit_plane(x, y, d.terrain.heights)
    assert np.degrees(abs(fitted.slope - np.arctan(np.hypot(coef[0], coef[1])))) < 0.2


def test_noisy_plane_max_statistic_is_biased_up(noisy_plane):
    pts, coef = noisy_plane
    d = dem_from_points(pts, 0.05, statistic="max")
    x, y = d.terrain.xy_grid()
    bias = np.nanmean(d.terrain.heights - (coef[0] * x + coef[1] * y + coef[2]))
    assert 1.0 * PLANE_NOISE < bias < 2.5 * PLANE_NOISE  # the top of ~25 noisy points: about 1.9 sigma


def test_svm_surface_on_the_noisy_plane(noisy_plane):
    pts, coef = noisy_plane
    d = dem_from_points_svm(pts, 0.05, sigma=0.2, max_points=1500, rng=0)
    assert plane_rms(d, coef) < 0.5 * PLANE_NOISE
    assert d.terrain.unknown_fraction < 0.2


def test_svm_reconstructs_a_synthetic_slope():
    rng = np.random.default_rng(0)
    xy = rng.uniform(-1, 1, size=(1500, 2))
    z = 0.3 * xy[:, 0] + rng.normal(0, 0.01, 1500)  # a 16.7-degree slope rising along +x
    d = dem_from_points_svm(np.column_stack([xy, z]), 0.1, sigma=0.2, nu=0.05, rng=1)
    x, y = d.terrain.xy_grid()
    inner = (np.abs(x) < 0.7) & (np.abs(y) < 0.7)
    err = (d.terrain.heights - 0.3 * x)[inner]
    assert np.isfinite(err).mean() > 0.95
    assert np.sqrt(np.nanmean(err ** 2)) < 0.01
    plane = fit_plane(x[inner], y[inner], d.terrain.heights[inner])
    assert np.degrees(plane.slope) == pytest.approx(np.degrees(np.arctan(0.3)), abs=1.0)
    # the level set is a closed shell around the points: its top lies above them
    top = dem_from_points_svm(np.column_stack([xy, z]), 0.1, sigma=0.2, surface="top", rng=1)
    assert np.nanmean((top.terrain.heights - d.terrain.heights)[inner]) > 0.01


def test_svm_does_not_invent_ground_far_from_the_points():
    rng = np.random.default_rng(2)
    a = np.column_stack([rng.uniform(-2, -1, 400), rng.uniform(-1, 1, 400), np.zeros(400)])
    b = np.column_stack([rng.uniform(1, 2, 400), rng.uniform(-1, 1, 400), np.zeros(400)])
    d = dem_from_points_svm(np.vstack([a, b]), 0.1, sigma=0.3, rng=0)
    x, y = d.terrain.xy_grid()
    assert np.isnan(d.terrain.heights[np.abs(x) < 0.6]).all()  # a 2 m gap between the patches
    assert np.isfinite(d.terrain.heights[(x > 1.2) & (x < 1.8) & (np.abs(y) < 0.8)]).mean() > 0.95


def test_svm_surface_is_deterministic_and_validated():
    rng = np.random.default_rng(3)
    pts = np.column_stack([rng.uniform(0, 1, 300), rng.uniform(0, 1, 300), rng.normal(0, 0.01, 300)])
    s1 = svm_surface(pts, sigma=0.1, max_points=100, rng=5)
    s2 = svm_surface(pts, sigma=0.1, max_points=100, rng=5)
    np.testing.assert_array_equal(s1.vertices, s2.vertices)
    assert s1.n_fitted == 100 and s1.n_support >= 5
    with pytest.raises(InputError, match="nu must lie in \\(0, 1\\]"):
        svm_surface(pts, nu=0.0)
    with pytest.raises(InputError, match="sigma must be > 0"):
        svm_surface(pts, sigma=-1)
    with pytest.raises(InputError, match="surface must be 'mid' or 'top'"):
        dem_from_points_svm(pts, 0.1, surface="bottom")
    with pytest.raises(InputError, match="at least 10 points"):
        svm_surface(pts[:5])


# ------------------------------------------------------------------------ the MARV lidar scan
@pytest.fixture(scope="module")
def marv():
    scan = real_file("monoforce/marv_lidar_scan.npz")
    T = transform_from_file(real_file("monoforce/marv_calibration.yaml"), "T_base_link__os_sensor")
    # min statistic: the ground under the grass; min_range drops the robot's own body
    d = import_terrain(scan, 0.1, transform=T, crop=(-6, 6, -6, 6), statistic="min", min_range=0.7)
    return d, T


def test_scan_ground_near_the_robot_is_level_and_below_the_base(marv):
    d, _ = marv
    x, y = d.terrain.xy_grid()
    r = np.hypot(x, y)
    ring = (r > 0.8) & (r < 1.5) & np.isfinite(d.terrain.heights)
    assert ring.sum() > 150
    plane = fit_plane(x[ring], y[ring], d.terrain.heights[ring])
    assert np.degrees(plane.slope) < 3.0
    assert plane.c == pytest.approx(-0.07, abs=0.03)  # base_footprint is 0.068 m below base_link


def test_scan_unknown_cells_are_where_there_are_no_returns(marv):
    d, _ = marv
    known = np.isfinite(d.terrain.heights)
    np.testing.assert_array_equal(known, d.counts > 0)
    x, y = d.terrain.xy_grid()
    blind = np.hypot(x, y) < 0.55  # the lidar cannot see the ground under the robot
    assert (~known[blind]).mean() > 0.95
    assert 0.2 < d.terrain.unknown_fraction < 0.9


def test_scan_hole_filling_leaves_the_blind_zone_unknown(marv):
    _, T = marv
    d = import_terrain(real_file("monoforce/marv_lidar_scan.npz"), 0.1, transform=T, crop=(-6, 6, -6, 6),
                       statistic="min", min_range=0.7, max_hole=0.3)
    x, y = d.terrain.xy_grid()
    blind = np.hypot(x, y) < 0.4
    assert np.isnan(d.terrain.heights[blind]).all()
    assert d.filled.sum() > 0 and (d.counts[d.filled] == 0).all()


def test_scan_no_return_beams_are_dropped():
    raw = load_points(real_file("monoforce/marv_lidar_scan.npz"))
    assert len(raw) == 91900  # 131072 beams, 39172 without a return
