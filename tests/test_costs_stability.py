"""Angle stability A (paper eq. 3): support polygon, 3D tip-over axes and force angles (Papadopoulos & Rey 1996)."""

from __future__ import annotations

import dataclasses

import numba
import numpy as np
import pytest
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from tracktrav.costs import StabilityResult, angle_stability, support_polygon, tipover_angles
from tracktrav.costs.stability import angle_stability_kernel
from tracktrav.geometry.hull import support_polygon_kernel
from tracktrav.errors import InputError
from tracktrav.transforms import rot_x

L, W, H = 0.6, 0.5, 0.2  # rectangle of contacts (x, y) and COM height used below


def _rectangle(z=0.0, extra=True, rng=None):
    """Corners of an L x W rectangle centred on the origin, plus edge and interior points (shuffled)."""
    corners = np.array([[-L / 2, -W / 2], [L / 2, -W / 2], [L / 2, W / 2], [-L / 2, W / 2]])
    pts = [corners]
    if extra:
        pts += [np.array([[0.0, -W / 2], [0.1, W / 2], [L / 2, 0.05], [-L / 2, -0.1]]),  # on the edges
                np.array([[0.0, 0.0], [0.1, -0.1], [-0.2, 0.15]])]  # inside
    xy = np.vstack(pts)
    out = np.column_stack([xy, np.full(len(xy), z)])
    if rng is not None:
        out = out[rng.permutation(len(out))]
    return out


def _signed_area(poly):
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


# ----------------------------------------------------------------------------------- support polygon
def test_rectangle_polygon_is_its_corners_counter_clockwise_from_the_lowest_x():
    poly = support_polygon(_rectangle(z=0.1, rng=np.random.default_rng(0)))
    expected = np.array([[-L / 2, -W / 2, 0.1], [L / 2, -W / 2, 0.1], [L / 2, W / 2, 0.1], [-L / 2, W / 2, 0.1]])
    np.testing.assert_array_equal(poly, expected)


@pytest.mark.parametrize("seed", range(5))
def test_polygon_matches_scipy_hull_and_is_ccw(seed):
    rng = np.random.default_rng(seed)
    pts = np.column_stack([rng.normal(0, 0.3, (40, 2)), rng.normal(0, 0.05, 40)])
    poly = support_polygon(pts)
    hull = ConvexHull(pts[:, :2])  # 2D hulls come counter-clockwise
    assert _signed_area(poly) > 0
    assert {tuple(p) for p in poly} == {tuple(p) for p in pts[hull.vertices]}
    # same cyclic order as scipy's
    start = int(np.flatnonzero((pts[hull.vertices] == poly[0]).all(axis=1))[0])
    np.testing.assert_array_equal(poly, np.roll(pts[hull.vertices], -start, axis=0))


def test_polygon_keeps_the_real_heights():
    pts = _rectangle(extra=False)
    pts[2, 2] = 0.15  # one corner raised: the contacts are not coplanar
    poly = support_polygon(pts)
    assert poly.shape == (4, 3)
    assert poly[2, 2] == 0.15 and (poly[[0, 1, 3], 2] == 0.0).all()


def test_duplicates_closer_than_a_millimetre_are_merged():
    rng = np.random.default_rng(1)
    pts = _rectangle(extra=False)
    jitter = rng.uniform(-0.0007, 0.0007, pts.shape)
    jitter[:, 2] = np.abs(jitter[:, 2])  # above the originals: the lowest of each pair stands for it
    noisy = np.vstack([pts + jitter, pts])
    np.testing.assert_array_equal(support_polygon(noisy), support_polygon(pts))


def test_a_vertical_stack_of_contacts_counts_once_by_its_lowest():
    pts = _rectangle(extra=False)
    stacked = np.vstack([pts[:2], pts[2] + [0.0003, 0.0, 0.05], pts[2], pts[3], pts[0] + [0.0, 0.0, 0.08]])
    np.testing.assert_array_equal(support_polygon(stacked), support_polygon(pts))


def test_two_distinct_points_make_a_segment_with_two_axes():
    pts = np.array([[0.3, 0.0, 0.0], [-0.3, 0.0, 0.0], [0.3, 0.0, 0.0002]])
    poly = support_polygon(pts)
    np.testing.assert_array_equal(poly, [[-0.3, 0.0, 0.0], [0.3, 0.0, 0.0]])
    d, h = 0.04, 0.2
    angles = tipover_angles(poly, [0.0, d, h])
    # p0 -> p1 runs along +x: the COM on its left (+y) is inside; p1 -> p0 sees it outside
    np.testing.assert_allclose(angles, [np.arctan(d / h), -np.arctan(d / h)], rtol=0, atol=1e-14)


def test_collinear_contacts_make_a_segment_of_the_extremes():
    pts = np.column_stack([np.linspace(-0.3, 0.3, 7), np.zeros(7), np.zeros(7)])
    np.testing.assert_array_equal(support_polygon(pts), pts[[0, -1]])


@pytest.mark.parametrize("pts", [np.zeros((0, 3)), [], [[0.1, 0.2, 0.3]], [[0.1, 0.2, 0.3], [0.1, 0.2, 0.3005]]])
def test_fewer_than_two_distinct_points_give_an_empty_polygon(pts):
    assert support_polygon(pts).shape == (0, 3)
    res = angle_stability(pts, [0.0, 0.0, 0.5])
    assert np.isnan(res.A)
    assert res.angles.shape == (0,) and res.polygon.shape == (0, 3) and res.min_index == -1


# ----------------------------------------------------------------------------------- flat-ground oracle
@pytest.mark.parametrize("com_xy", [(0.0, 0.0), (0.1, -0.05), (-0.25, 0.2), (0.29, 0.24)])
def test_flat_ground_angles_are_atan_of_distance_over_height(com_xy):
    cx, cy = com_xy
    z0 = -0.4
    res = angle_stability(_rectangle(z=z0, rng=np.random.default_rng(2)), [cx, cy, z0 + H])
    # axes from the lowest-x corner counter-clockwise: bottom (y = -W/2), right, top, left
    d = np.array([cy + W / 2, L / 2 - cx, W / 2 - cy, cx + L / 2])
    expected = np.arctan(d / H)
    np.testing.assert_allclose(res.angles, expected, rtol=0, atol=1e-14)
    assert res.min_index == int(np.argmin(expected))
    assert res.A == pytest.approx(1 - np.sin(expected.min()), abs=1e-14)
    assert 0 < res.A < 1


def test_com_outside_an_edge_gives_a_negative_angle_and_a_above_one():
    res = angle_stability(_rectangle(), [L / 2 + 0.05, 0.0, H])
    assert res.angles[1] == pytest.approx(-np.arctan(0.05 / H), abs=1e-14)
    assert res.min_index == 1 and res.A > 1
    assert res.A == pytest.approx(1 + np.sin(np.arctan(0.05 / H)), abs=1e-14)


def test_com_right_above_an_edge_is_the_tipping_point():
    res = angle_stability(_rectangle(), [0.0, W / 2, H])
    assert res.angles[2] == pytest.approx(0.0, abs=1e-15) and res.A == pytest.approx(1.0, abs=1e-15)


@pytest.mark.parametrize("seed", range(4))
def test_irregular_polygon_angles_match_the_point_to_line_distance(seed):
    rng = np.random.default_rng(10 + seed)
    # a random convex polygon (points on an ellipse) and points inside it
    t = np.sort(rng.uniform(0, 2 * np.pi, 7))
    rim = np.column_stack([0.4 * np.cos(t), 0.25 * np.sin(t)])
    inner = rim[rng.integers(0, 7, 10)] * rng.uniform(0, 0.9, (10, 1))
    pts = np.column_stack([np.vstack([rim, inner]), np.zeros(17)])
    com = np.array([*(rim.mean(axis=0) * 0.5), 0.3])
    res = angle_stability(pts[rng.permutation(17)], com)
    poly = res.polygon[:, :2]
    e = np.roll(poly, -1, axis=0) - poly
    # signed distance of the COM from each edge line, positive inside (left of a CCW edge)
    d = (e[:, 0] * (com[1] - poly[:, 1]) - e[:, 1] * (com[0] - poly[:, 0])) / np.linalg.norm(e, axis=1)
    assert len(poly) == 7 and _signed_area(poly) > 0
    np.testing.assert_allclose(res.angles, np.arctan(d / com[2]), rtol=0, atol=1e-13)


def test_gravity_scale_does_not_matter():
    poly = support_polygon(_rectangle())
    np.testing.assert_allclose(tipover_angles(poly, [0.05, 0.02, H], gravity=(0, 0, -9.81)),
                               tipover_angles(poly, [0.05, 0.02, H]), rtol=0, atol=1e-15)


# ----------------------------------------------------------------------------------- 3D axes
def test_raised_corner_gives_3d_axes_whose_angle_turns_the_com_over_the_axis():
    pts = _rectangle(extra=False)
    pts[2, 2] = 0.12  # front-left corner up: two axes climb
    com = np.array([0.03, -0.02, H])
    res = angle_stability(pts, com)
    poly = res.polygon
    g = np.array([0.0, 0.0, -1.0])
    for i, gamma in enumerate(res.angles):
        p, q = poly[i], poly[(i + 1) % 4]
        a = (q - p) / np.linalg.norm(q - p)
        # turning the robot by gamma about its axis brings the COM straight above that axis
        moved = Rotation.from_rotvec(a * gamma).apply(com - p) + p
        lever = (np.eye(3) - np.outer(a, a)) @ (p - moved)
        force = (np.eye(3) - np.outer(a, a)) @ g
        assert np.linalg.norm(np.cross(lever, force)) == pytest.approx(0.0, abs=1e-12)
        assert lever @ force > 0
    assert res.angles.min() > 0
    # the climbing axes differ from the flat-ground value, the others do not
    flat = np.arctan(np.array([-0.02 + W / 2, L / 2 - 0.03, W / 2 + 0.02, 0.03 + L / 2]) / H)
    assert res.angles[0] == pytest.approx(flat[0], abs=1e-14) and res.angles[3] == pytest.approx(flat[3], abs=1e-14)
    assert abs(res.angles[1] - flat[1]) > 1e-3 and abs(res.angles[2] - flat[2]) > 1e-3


def test_tilting_everything_equals_tilting_gravity_the_other_way():
    rng = np.random.default_rng(3)
    pts = np.column_stack([rng.normal(0, 0.3, (12, 2)), rng.normal(0, 0.03, 12)])
    com = np.array([0.02, -0.01, 0.25])
    R = rot_x(0.2)  # small enough that the projected hull keeps its vertices
    poly = support_polygon(pts)
    got = tipover_angles(poly @ R.T, R @ com)
    np.testing.assert_allclose(got, tipover_angles(poly, com, gravity=R.T @ [0, 0, -1]), rtol=0, atol=1e-13)


def test_a_grows_with_cross_slope_and_passes_one_when_the_com_leaves():
    base = _rectangle(z=0.0)
    com = np.array([0.0, 0.0, H])
    tilts = np.radians(np.arange(0, 61, 5))
    values = []
    for phi in tilts:
        R = rot_x(phi)  # left side up: the robot stands across a slope of phi
        values.append(angle_stability(base @ R.T, R @ com).A)
    values = np.array(values)
    assert np.all(np.diff(values) > 0)
    # the downhill side (y = -W/2) is the weakest axis: gamma = atan(W / 2H) - phi
    np.testing.assert_allclose(values, 1 - np.sin(np.arctan(W / 2 / H) - tilts), rtol=0, atol=1e-13)
    tip = np.arctan(W / 2 / H)  # about 51.3 degrees
    assert (values[tilts < tip] < 1).all() and (values[tilts > tip] > 1).all()


# ----------------------------------------------------------------------------------- result, kernel
def test_result_is_a_frozen_dataclass():
    res = angle_stability(_rectangle(), [0.0, 0.0, H])
    assert isinstance(res, StabilityResult)
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.A = 0.0


@numba.njit(cache=False)
def _batch_from_njit(contact_sets, counts, coms):
    n, k_max = contact_sets.shape[0], contact_sets.shape[1]
    a_out = np.empty(n)
    axes_out = np.empty(n, np.int64)
    angles = np.empty((n, k_max))
    index = np.empty((n, k_max), np.int64)
    for s in range(n):
        a_out[s], axes_out[s] = angle_stability_kernel(contact_sets[s], counts[s], coms[s], angles[s], index[s])
    return a_out, axes_out, angles, index


def test_kernel_is_callable_from_njit_code_and_agrees_with_the_public_function():
    rng = np.random.default_rng(6)
    n, k_max = 60, 16
    sets = np.full((n, k_max, 3), np.nan)  # padded beyond each set's count
    counts = rng.integers(0, k_max + 1, n)
    for s in range(n):
        sets[s, :counts[s]] = np.column_stack([rng.normal(0, 0.3, (counts[s], 2)), rng.normal(0, 0.05, counts[s])])
    coms = np.column_stack([rng.normal(0, 0.2, (n, 2)), np.full(n, 0.25)])
    a_out, axes_out, angles, index = _batch_from_njit(sets, counts, coms)
    for s in range(n):
        ref = angle_stability(sets[s, :counts[s]], coms[s])
        m = axes_out[s]
        assert m == len(ref.angles)
        np.testing.assert_array_equal(angles[s, :m], ref.angles)
        np.testing.assert_array_equal(sets[s][index[s, :m]], ref.polygon)
        assert (np.isnan(a_out[s]) and np.isnan(ref.A)) or a_out[s] == ref.A
    m = support_polygon_kernel(sets[0], counts[0], np.empty(k_max, np.int64))
    assert m == axes_out[0]


@numba.njit(cache=False)
def _costs_from_njit(contact_sets, counts, coms):
    """A of each contact set by the kernel called from compiled code, its scratch arrays reused."""
    out = np.empty(contact_sets.shape[0])
    angles = np.empty(contact_sets.shape[1])
    index = np.empty(contact_sets.shape[1], np.int64)
    for s in range(contact_sets.shape[0]):
        out[s], _ = angle_stability_kernel(contact_sets[s, :counts[s]], counts[s], coms[s], angles, index)
    return out


def test_the_kernel_from_compiled_code_gives_a_alone():
    rng = np.random.default_rng(9)
    sets = np.column_stack([rng.normal(0, 0.3, (80, 2)), rng.normal(0, 0.05, 80)]).reshape(10, 8, 3)
    counts = np.array([0, 1, 2, 3, 8, 8, 5, 4, 8, 7])
    coms = np.column_stack([rng.normal(0, 0.1, (10, 2)), np.full(10, 0.3)])
    got = _costs_from_njit(sets, counts, coms)
    for s in range(10):
        ref = angle_stability(sets[s, :counts[s]], coms[s]).A
        assert (np.isnan(got[s]) and np.isnan(ref)) or got[s] == ref


# ----------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("contacts, message", [
    (np.zeros((4, 2)), r"contacts must have shape \(P, 3\).*got shape \(4, 2\)"),
    (np.zeros(3), r"contacts must have shape \(P, 3\).*got shape \(3,\)"),
    ([[0.0, 0.0, np.inf], [1.0, 0.0, 0.0]], r"contacts must be finite.*row 0"),
    ([["a", 0, 0]], r"contacts must be numeric"),
])
def test_bad_contacts_are_rejected(contacts, message):
    with pytest.raises(InputError, match=message):
        angle_stability(contacts, [0.0, 0.0, 0.3])
    with pytest.raises(InputError, match=message):
        support_polygon(contacts)


@pytest.mark.parametrize("com, message", [
    ([0.0, 0.3], r"com must have shape \(3,\).*got shape \(2,\)"),
    ([0.0, 0.0, np.nan], r"com must be finite"),
    ("middle", r"com must be three numbers"),
])
def test_bad_com_is_rejected(com, message):
    with pytest.raises(InputError, match=message):
        angle_stability(_rectangle(), com)
    with pytest.raises(InputError, match=message):
        tipover_angles(support_polygon(_rectangle()), com)


@pytest.mark.parametrize("gravity, message", [
    ((0.0, 0.0, 0.0), r"gravity must be a non-zero vector"),
    ((0.0, -1.0), r"gravity must have shape \(3,\)"),
])
def test_bad_gravity_is_rejected(gravity, message):
    with pytest.raises(InputError, match=message):
        tipover_angles(support_polygon(_rectangle()), [0.0, 0.0, 0.3], gravity=gravity)


def test_bad_polygon_is_rejected():
    with pytest.raises(InputError, match=r"polygon must have shape \(P, 3\)"):
        tipover_angles(np.zeros((4, 2)), [0.0, 0.0, 0.3])
    with pytest.raises(InputError, match=r"polygon has two consecutive vertices closer than 1 mm.*1 and 2"):
        tipover_angles([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], [0.3, 0.3, 0.3])
