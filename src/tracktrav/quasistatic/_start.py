"""The start pose of the support solve (numba kernels): level with the least-squares plane of the
known cells under the robot, bogies at zero."""

from __future__ import annotations

import math

import numba
import numpy as np

from ..terrain.features import add_plane_moments
from ..transforms import _rpy_from_plane


@numba.njit(cache=True, nogil=True)
def initial_orientation(grid, x, y, yaw, reach):
    """(roll, pitch) of the least-squares plane of the known cells within ``reach`` of (x, y)."""
    heights = grid.heights
    rows, cols = heights.shape
    r0, c0 = grid.row0, grid.col0  # i, j count in the grid's frame (`TerrainGrid`)
    fx = (x - grid.origin_x) * grid.inv_res
    fy = (y - grid.origin_y) * grid.inv_res
    rc = reach * grid.inv_res
    s = np.zeros(9)  # n, sx, sy, sxx, sxy, syy, sh, sxh, syh (cell units, relative to the state)
    for i in range(max(r0, int(math.ceil(fy - rc))), min(r0 + rows - 1, int(math.floor(fy + rc))) + 1):
        dy = i - fy
        for j in range(max(c0, int(math.ceil(fx - rc))), min(c0 + cols - 1, int(math.floor(fx + rc))) + 1):
            dx = j - fx
            h = heights[i - r0, j - c0]
            if dx * dx + dy * dy > rc * rc or h != h:
                continue
            add_plane_moments(s, dx, dy, h)
    # normal equations of h = c + a dx + b dy, solved by Cramer's rule (3 x 3)
    m00, m01, m02, m11, m12, m22 = s[0], s[1], s[2], s[3], s[4], s[5]
    det = m00 * (m11 * m22 - m12 * m12) - m01 * (m01 * m22 - m12 * m02) + m02 * (m01 * m12 - m11 * m02)
    if s[0] < 3.0 or abs(det) < 1e-12:
        return 0.0, 0.0
    r0, r1, r2 = s[6], s[7], s[8]
    a = (m00 * (r1 * m22 - m12 * r2) - r0 * (m01 * m22 - m12 * m02) + m02 * (m01 * r2 - r1 * m02)) / det
    b = (m00 * (m11 * r2 - r1 * m12) - m01 * (m01 * r2 - r1 * m02) + r0 * (m01 * m12 - m11 * m02)) / det
    return _rpy_from_plane(a * grid.inv_res, b * grid.inv_res, yaw)


@numba.njit(cache=True, nogil=True)
def start_pose(robot, grid, x, y, yaw, roll0, theta):
    """The usual start of `support_solve` into theta: level with the best-fit plane under the
    robot (plus ``roll0`` rad of roll), bogies at zero."""
    for a in range(theta.shape[0]):
        theta[a] = 0.0
    theta[1], theta[2] = initial_orientation(grid, x, y, yaw, robot.base_radius)
    theta[1] += roll0
