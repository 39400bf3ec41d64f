"""Angle stability A (paper eq. 3): force-angle stability (Papadopoulos & Rey 1996) with 3D tip-over axes.

    A = 1 - sin(min_i gamma_i)

The support polygon is the convex hull of the contact points' projections on the horizontal plane,
ordered counter-clockwise seen from above, each vertex keeping its real 3D position (the contacts of
tracks and flippers are not coplanar). Axis i runs from vertex p_i to p_{i+1} with unit direction
a_i, kept in 3D. With the centre of mass c and the unit gravity direction g,

    l_i = (I - a_i a_i^T)(p_i - c)     the tip-over axis normal, from c to the axis
    f_i = (I - a_i a_i^T) g            gravity's component normal to the axis
    gamma_i = atan2(a_i . (l_i x f_i), l_i . f_i)

is the signed angle from l_i to f_i about a_i. With counter-clockwise order, turning about a_i
moves the COM outward-and-down from the inside of the polygon, so gamma_i > 0 when the force line
falls inside (stable: gamma_i is the turn about that axis that would bring the COM straight above
it) and gamma_i < 0 when it falls outside (tipping); this matches the outward edge normal
(a_y, -a_x) test and stays right for tilted axes and for any gravity direction. On flat ground
gamma_i = atan(horizontal distance from the COM to the edge / height of the COM above it).
A is in [0, 1) while every gamma_i > 0 and exceeds 1 once the COM is outside some edge
(it peaks at 2 for min gamma = -90 degrees).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from .._typing import ArrayLike
from ..errors import InputError
from ..geometry.hull import MERGE_DISTANCE, support_polygon_kernel
from ._checks import check_points3, check_vector3

@numba.njit(cache=True, nogil=True)
def tipover_angles_kernel(points, index, m, com, gx, gy, gz, out_angles):
    """Force angles gamma_i of the M axes of a polygon (numba kernel; no allocation).

    Parameters
    ----------
    points : ndarray of shape (K, 3), float64, metres
    index : ndarray of shape (>= m,), int64
        The polygon's vertices as rows of ``points``, counter-clockwise seen from above.
    m : int
        Number of vertices (>= 2; 2 = a segment, axes p0 -> p1 and p1 -> p0).
    com : ndarray of shape (3,), float64, metres
    gx, gy, gz : float
        Gravity direction (any non-zero length).
    out_angles : ndarray of shape (>= m,), float64
        Receives gamma_i in radians for the axis from vertex i to vertex (i + 1) mod m.
    """
    gn = math.sqrt(gx * gx + gy * gy + gz * gz)
    gx, gy, gz = gx / gn, gy / gn, gz / gn
    for i in range(m):
        p = index[i]
        q = index[(i + 1) % m]
        ax = points[q, 0] - points[p, 0]
        ay = points[q, 1] - points[p, 1]
        az = points[q, 2] - points[p, 2]
        an = math.sqrt(ax * ax + ay * ay + az * az)
        ax, ay, az = ax / an, ay / an, az / an
        vx, vy, vz = points[p, 0] - com[0], points[p, 1] - com[1], points[p, 2] - com[2]
        av = ax * vx + ay * vy + az * vz
        lx, ly, lz = vx - av * ax, vy - av * ay, vz - av * az
        ag = ax * gx + ay * gy + az * gz
        fx, fy, fz = gx - ag * ax, gy - ag * ay, gz - ag * az
        cx = ly * fz - lz * fy
        cy = lz * fx - lx * fz
        cz = lx * fy - ly * fx
        out_angles[i] = math.atan2(ax * cx + ay * cy + az * cz, lx * fx + ly * fy + lz * fz)


@numba.njit(cache=True, nogil=True)
def angle_stability_kernel(contacts, n_contacts, com, out_angles, out_index):
    """A of eq. 3 for the first ``n_contacts`` contacts, gravity along world -z (numba kernel).

    Parameters
    ----------
    contacts : ndarray of shape (K, 3), float64, metres, world frame
    n_contacts : int
        Leading rows of ``contacts`` to use.
    com : ndarray of shape (3,), float64, metres
    out_angles : ndarray of shape (>= n_contacts,), float64
        Receives gamma_i (radians) of the M axes.
    out_index : ndarray of shape (>= n_contacts,), int64
        Receives the M polygon vertices as rows of ``contacts`` (see `support_polygon_kernel`).

    Returns
    -------
    (A, M) : (float, int). A is NaN and M = 0 with fewer than two distinct support points.
    """
    m = support_polygon_kernel(contacts, n_contacts, out_index)
    if m < 2:
        return np.nan, 0
    tipover_angles_kernel(contacts, out_index, m, com, 0.0, 0.0, -1.0, out_angles)
    worst = out_angles[0]
    for i in range(1, m):
        if out_angles[i] < worst:
            worst = out_angles[i]
    return 1.0 - math.sin(worst), m


@dataclass(frozen=True, eq=False)
class StabilityResult:
    """Angle stability of one state.

    Attributes
    ----------
    A : float
        1 - sin(min gamma_i); NaN with fewer than two distinct support points ("no support").
    angles : ndarray of shape (M,), radians
        gamma_i of the axis from ``polygon[i]`` to ``polygon[(i + 1) % M]``.
    polygon : ndarray of shape (M, 3), metres
        The support polygon's vertices, counter-clockwise seen from above.
    min_index : int
        Index of the smallest angle (the axis the robot would tip over first); -1 if M = 0.
    """

    A: float
    angles: np.ndarray
    polygon: np.ndarray
    min_index: int


def support_polygon(contacts: ArrayLike) -> np.ndarray:
    """The contact points that form the support polygon.

    Parameters
    ----------
    contacts : array_like of shape (K, 3), metres, world frame
        Robot-terrain contact points (K may be 0).

    Returns
    -------
    ndarray of shape (M, 3), metres: vertices of the convex hull of the contacts' horizontal
    projections, counter-clockwise seen from above, starting at the smallest (x, y), each with its
    real 3D coordinates. Collinear points are dropped. Two
    distinct points (or all collinear) give a segment (M = 2); fewer give M = 0. Contacts closer
    than 1 mm seen from above count once, by the lowest of them.

    Raises
    ------
    InputError
        If ``contacts`` is not a (K, 3) array of finite numbers.
    """
    pts = check_points3(contacts, "contacts")
    index = np.empty(len(pts), np.int64)
    m = support_polygon_kernel(pts, len(pts), index)
    return pts[index[:m]].copy()


def _check_gravity(gravity) -> np.ndarray:
    g = check_vector3(gravity, "gravity")
    if not np.linalg.norm(g) > 0:
        raise InputError(f"gravity must be a non-zero vector (its direction is used), got {tuple(g.tolist())}")
    return g


def tipover_angles(polygon: ArrayLike, com: ArrayLike, gravity: ArrayLike = (0.0, 0.0, -1.0)) -> np.ndarray:
    """Force angles gamma_i of the tip-over axes of an ordered support polygon.

    Parameters
    ----------
    polygon : array_like of shape (M, 3), metres
        Vertices counter-clockwise seen from above (as `support_polygon` returns them).
    com : array_like of shape (3,), metres
        Centre of mass, same frame.
    gravity : array_like of shape (3,), optional
        Direction of the net force through the COM (length ignored). Default world -z.

    Returns
    -------
    ndarray of shape (M,), radians: gamma_i of the axis from vertex i to vertex (i + 1) mod M,
    > 0 when the force line falls inside, < 0 outside. Empty for M < 2.

    Raises
    ------
    InputError
        On bad shapes, non-finite values, zero gravity, or two consecutive vertices closer than 1 mm.
    """
    pts = check_points3(polygon, "polygon")
    c = check_vector3(com, "com")
    g = _check_gravity(gravity)
    m = len(pts)
    if m < 2:
        return np.zeros(0)
    gaps = np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1)
    if (gaps < MERGE_DISTANCE).any():
        i = int(np.flatnonzero(gaps < MERGE_DISTANCE)[0])
        raise InputError(f"polygon has two consecutive vertices closer than 1 mm (vertices {i} and {(i + 1) % m}): "
                         f"pass distinct points, e.g. from support_polygon")
    out = np.empty(m)
    tipover_angles_kernel(pts, np.arange(m, dtype=np.int64), m, c, g[0], g[1], g[2], out)
    return out


def angle_stability(contacts: ArrayLike, com: ArrayLike) -> StabilityResult:
    """Angle stability cost A of the paper's eq. 3, gravity along world -z.

    Parameters
    ----------
    contacts : array_like of shape (K, 3), metres, world frame
        Robot-terrain contact points of tracks and flippers after articulation.
    com : array_like of shape (3,), metres, world frame
        The robot's centre of mass.

    Returns
    -------
    StabilityResult
        A (NaN with fewer than two distinct contacts), the per-axis angles, the ordered polygon and
        the index of the weakest axis.

    Raises
    ------
    InputError
        If ``contacts`` is not a (K, 3) array of finite numbers or ``com`` not 3 finite numbers.
    """
    pts = check_points3(contacts, "contacts")
    c = check_vector3(com, "com")
    k = len(pts)
    angles = np.empty(k)
    index = np.empty(k, np.int64)
    a, m = angle_stability_kernel(pts, k, c, angles, index)
    if m == 0:
        return StabilityResult(float("nan"), np.zeros(0), np.zeros((0, 3)), -1)
    angles = angles[:m].copy()
    return StabilityResult(float(a), angles, pts[index[:m]].copy(), int(np.argmin(angles)))
