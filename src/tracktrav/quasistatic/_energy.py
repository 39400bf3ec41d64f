"""The potential energy U(theta) of the quasi-static model and its gradient (numba kernel): gravity on
every body plus the bogies' springs (the objective of `tracktrav.quasistatic._support`).
"""

from __future__ import annotations

import math

import numba

from ._kinematics import to_base

GRAVITY = 9.81


@numba.njit(cache=True, nogil=True)
def potential(robot, theta, R, dRr, dRp, cq, sq, grad, pb):
    """U(theta) of the module docstring, J; its gradient goes to ``grad``."""
    n = theta.shape[0]
    ns = n - 3
    for a in range(n):
        grad[a] = 0.0
    U = 0.0
    for j in range(robot.mass.shape[0]):
        root = robot.mass_root[j]
        v = robot.mass_pos[j]
        to_base(v, root, robot.bogie_pivot, cq, sq, pb)
        mg = robot.mass[j] * GRAVITY
        U += mg * (theta[0] + R[2, 0] * pb[0] + R[2, 1] * pb[1] + R[2, 2] * pb[2])
        grad[0] += mg
        grad[1] += mg * (dRr[2, 0] * pb[0] + dRr[2, 1] * pb[1] + dRr[2, 2] * pb[2])
        grad[2] += mg * (dRp[2, 0] * pb[0] + dRp[2, 1] * pb[1] + dRp[2, 2] * pb[2])
        if root >= 0:
            c, s = cq[root], sq[root]
            d = R[2, 0] * (-s * v[0] + c * v[2]) + R[2, 2] * (-c * v[0] - s * v[2])
            for k in range(ns):
                grad[3 + k] += mg * d * robot.coupling[root, k]
    for b in range(robot.coupling.shape[0]):
        kb = robot.bogie_stiffness[b]
        if kb > 0.0:
            q = math.atan2(sq[b], cq[b])
            U += 0.5 * kb * q * q
            for k in range(ns):
                grad[3 + k] += kb * q * robot.coupling[b, k]
    return U
