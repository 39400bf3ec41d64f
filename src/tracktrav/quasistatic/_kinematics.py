"""Kinematics of the quasi-static model (numba kernels): the base's frame at theta = (z, roll, pitch,
s...), the bogies' angles, and root-frame points moved into the base frame.

theta and the root frames are those of `tracktrav.quasistatic._support` (the support solve);
`tracktrav.robot.compiled` lays out the robot's arrays.
"""

from __future__ import annotations

import math

import numba

from ..transforms import rotation_rpy_kernel


@numba.njit(cache=True, nogil=True, inline="always")
def bogie_trig(theta, coupling, cq, sq):
    """cos and sin of each bogie angle q = coupling @ theta[3:]."""
    for b in range(coupling.shape[0]):
        q = 0.0
        for k in range(coupling.shape[1]):
            q += coupling[b, k] * theta[3 + k]
        cq[b] = math.cos(q)
        sq[b] = math.sin(q)


@numba.njit(cache=True, nogil=True, inline="always")
def to_base(v, root, pivot, cq, sq, out):
    """Root-frame point v -> base frame: the chassis keeps it, bogie b maps it to pivot_b + Ry(q_b) v."""
    if root < 0:
        out[0], out[1], out[2] = v[0], v[1], v[2]
    else:
        c, s = cq[root], sq[root]
        out[0] = pivot[root, 0] + c * v[0] + s * v[2]
        out[1] = pivot[root, 1] + v[1]
        out[2] = pivot[root, 2] - s * v[0] + c * v[2]


@numba.njit(cache=True, nogil=True)
def set_frame(theta, x, y, yaw, coupling, frame):
    """Fill ``frame`` = (R, dRr, dRp, T, cq, sq) for theta = (z, roll, pitch, s...).

    R, dRr, dRp : (3, 3) base2world rotation and its derivatives by roll and pitch; T : (3,) the
    base origin in the world; cq, sq : (max(nb, 1),) cos and sin of the bogie angles.
    """
    R, dRr, dRp, T, cq, sq = frame
    rotation_rpy_kernel(theta[1], theta[2], yaw, R, dRr, dRp)
    T[0], T[1], T[2] = x, y, theta[0]
    bogie_trig(theta, coupling, cq, sq)


@numba.njit(cache=True, nogil=True, inline="always")
def sample_in_base(pts, roots, piv, cq, sq, i):
    """Sample i in the base frame: its root-frame point, turned by its bogie's angle about the pivot."""
    v0, v1, v2 = pts[i, 0], pts[i, 1], pts[i, 2]
    root = roots[i]
    if root < 0:
        return v0, v1, v2
    c, s = cq[root], sq[root]
    return piv[root, 0] + c * v0 + s * v2, piv[root, 1] + v1, piv[root, 2] - s * v0 + c * v2
