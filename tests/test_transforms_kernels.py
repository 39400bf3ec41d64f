"""`tracktrav.transforms` against independent constructions: the numba rotation kernel and its
derivatives (central finite differences of `matrix_from_rpy`), the orientation that lays the base
on a plane (built here from the plane's normal and the heading, not from the code's formula),
round trips rpy <-> matrix <-> quaternion, and `wrap_angle`'s range."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracktrav.transforms import (_rpy_from_plane, matrix_from_quat, matrix_from_rpy, quat_from_matrix,
                                  rotation_rpy_kernel, rpy_from_matrix, rpy_from_plane, wrap_angle)


def axis_angle(axis, angle):
    """Rodrigues' formula: an independent rotation about a unit axis."""
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def test_matrix_from_rpy_is_intrinsic_zyx():
    rng = np.random.default_rng(0)
    for _ in range(50):
        r, p, y = rng.uniform(-math.pi, math.pi), rng.uniform(-1.5, 1.5), rng.uniform(-math.pi, math.pi)
        expected = axis_angle([0, 0, 1], y) @ axis_angle([0, 1, 0], p) @ axis_angle([1, 0, 0], r)
        np.testing.assert_allclose(matrix_from_rpy(r, p, y), expected, atol=1e-14)


def test_rotation_kernel_and_its_derivatives():
    rng = np.random.default_rng(1)
    R, dR_r, dR_p = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    h = 1e-6
    for _ in range(200):
        r, p, y = rng.uniform(-math.pi, math.pi), rng.uniform(-1.5, 1.5), rng.uniform(-math.pi, math.pi)
        rotation_rpy_kernel(r, p, y, R, dR_r, dR_p)
        np.testing.assert_allclose(R, matrix_from_rpy(r, p, y), atol=1e-14)
        fd_r = (matrix_from_rpy(r + h, p, y) - matrix_from_rpy(r - h, p, y)) / (2 * h)
        fd_p = (matrix_from_rpy(r, p + h, y) - matrix_from_rpy(r, p - h, y)) / (2 * h)
        np.testing.assert_allclose(dR_r, fd_r, atol=1e-8)
        np.testing.assert_allclose(dR_p, fd_p, atol=1e-8)


def lay_on_plane(a, b, yaw):
    """Independent construction: z' = the plane's upward normal, x' = the line where the plane
    meets the vertical plane of the heading (climbing the plane's rise along the heading), y' = z' x x'."""
    n = np.array([-a, -b, 1.0]) / math.sqrt(a * a + b * b + 1)
    c, s = math.cos(yaw), math.sin(yaw)
    x = np.array([c, s, a * c + b * s])
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(n, x), n])


@pytest.mark.parametrize("kernel", [rpy_from_plane, _rpy_from_plane])
def test_rpy_from_plane_lays_the_base_on_the_plane(kernel):
    rng = np.random.default_rng(2)
    for _ in range(300):
        a, b = rng.normal(0, 0.6, 2)
        yaw = rng.uniform(-math.pi, math.pi)
        roll, pitch = kernel(a, b, yaw)
        R = matrix_from_rpy(roll, pitch, yaw)
        n = np.array([-a, -b, 1.0]) / math.sqrt(a * a + b * b + 1)
        np.testing.assert_allclose(R[:, 2], n, atol=1e-12)  # the base's z is the plane normal
        # the base's x lies on the plane, in the vertical plane of the heading, pointing ahead
        assert R[:, 0] @ n == pytest.approx(0.0, abs=1e-12)
        ahead = np.array([math.cos(yaw), math.sin(yaw)])
        side = np.array([-math.sin(yaw), math.cos(yaw)])
        assert R[:2, 0] @ side == pytest.approx(0.0, abs=1e-12)
        assert R[:2, 0] @ ahead > 0
        np.testing.assert_allclose(R, lay_on_plane(a, b, yaw), atol=1e-12)


@pytest.mark.parametrize("slope_deg", [0.0, 5.0, 20.0, 40.0, 60.0])
@pytest.mark.parametrize("yaw_deg", [0.0, 37.0, -120.0, 180.0])
def test_facing_up_a_slope_gives_pitch_minus_slope(slope_deg, yaw_deg):
    s, yaw = math.radians(slope_deg), math.radians(yaw_deg)
    # a plane rising along the heading: z = tan(s) (x cos yaw + y sin yaw)
    a, b = math.tan(s) * math.cos(yaw), math.tan(s) * math.sin(yaw)
    roll, pitch = rpy_from_plane(a, b, yaw)
    assert pitch == pytest.approx(-s, abs=1e-12)
    assert roll == pytest.approx(0.0, abs=1e-12)
    # facing across it, the slope rising to the left: the left side is higher
    roll, pitch = rpy_from_plane(a, b, yaw - math.pi / 2)
    assert pitch == pytest.approx(0.0, abs=1e-12)
    R = matrix_from_rpy(roll, pitch, yaw - math.pi / 2)
    assert R[2, 1] == pytest.approx(math.sin(s), abs=1e-12)  # the base's left axis climbs
    assert roll == pytest.approx(s, abs=1e-12)


def test_round_trips_rpy_matrix_quaternion():
    rng = np.random.default_rng(3)
    for _ in range(300):
        r, p, y = rng.uniform(-math.pi, math.pi), rng.uniform(-1.55, 1.55), rng.uniform(-math.pi, math.pi)
        R = matrix_from_rpy(r, p, y)
        np.testing.assert_allclose(rpy_from_matrix(R), (r, p, y), atol=1e-9)
        q = quat_from_matrix(R)
        assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-14)
        np.testing.assert_allclose(matrix_from_quat(q), R, atol=1e-12)
        # the quaternion rotates like the matrix: v' = q v q*, Hamilton product
        w, v = q[0], q[1:]
        u = rng.normal(size=3)
        rotated = u + 2 * w * np.cross(v, u) + 2 * np.cross(v, np.cross(v, u))
        np.testing.assert_allclose(rotated, R @ u, atol=1e-12)
    # a non-unit quaternion is normalised
    np.testing.assert_allclose(matrix_from_quat([2.0, 0, 0, 0]), np.eye(3), atol=1e-15)


@pytest.mark.parametrize("roll, pitch, yaw", [(0.0, 0.2, math.pi), (0.0, -0.3, math.pi), (1e-17, 0.2, math.pi),
                                              (0.3, 0.0, math.pi), (math.pi, 0.4, 0.0), (0.0, 0.5, -math.pi)])
def test_quaternion_round_trip_of_half_turns(roll, pitch, yaw):
    """Rz(pi) Ry(p) (facing -x on a slope) is a half-turn about a tilted axis: trace -1, w = 0."""
    R = matrix_from_rpy(roll, pitch, yaw)
    np.testing.assert_allclose(matrix_from_quat(quat_from_matrix(R)), R, atol=1e-9)


def test_quaternion_of_half_turns_about_any_axis():
    """A half-turn (trace -1, w = 0) about a general axis: the signs of x, y, z cannot come from
    the antisymmetric part (zero up to round-off), only from the symmetric one."""
    rng = np.random.default_rng(4)
    axes = [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [1, -2, 3]] + list(rng.normal(size=(20, 3)))
    errors = {}
    for axis in axes:
        R = axis_angle(axis, math.pi)
        key = tuple(float(v) for v in np.round(axis, 3))
        errors[key] = float(np.abs(matrix_from_quat(quat_from_matrix(R)) - R).max())
    bad = {k: v for k, v in errors.items() if v > 1e-9}
    assert not bad, f"{len(bad)} of {len(axes)} half-turns come back wrong (axis: max |dR|): {bad}"


def test_wrap_angle_range():
    a = np.concatenate([np.linspace(-20, 20, 4001), [math.pi, -math.pi, 3 * math.pi, -3 * math.pi, 0.0]])
    w = wrap_angle(a)
    assert np.all(w > -math.pi) and np.all(w <= math.pi)
    k = (a - w) / (2 * math.pi)
    np.testing.assert_allclose(k, np.round(k), atol=1e-12)  # differs by whole turns
    assert wrap_angle(math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert wrap_angle(0.5) == pytest.approx(0.5)
    assert wrap_angle(-0.5) == pytest.approx(-0.5)
