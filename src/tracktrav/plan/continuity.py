"""Continuity of a move: consecutive rests must be poses the robot can pass between.

A move is evaluated at samples (`tracktrav.plan.lattice`); two rests at neighbouring samples may
still lie on different branches of the stable state (the foot of a wall and its top, a track on
and off a ledge). Between two consecutive samples a and b (the node a move leaves counts as its
first sample) no point of the robot moves more than

    d = ds + R |dyaw|     metres horizontally

(``ds`` driven, ``dyaw`` turned, ``R`` the robot's reach). The two rests are **continuous** when

    |z_b - z_a|                          <= Z_RATE * d + Z_TOL
    |roll_b - roll_a|, |pitch_b - pitch_a| <= ANGLE_STEP            while d > d_min
                                           <= d / r + ANGLE_TOL     once d <= d_min

with Z_RATE = 1 (a 45 degree rise of the base, steeper than any slope a tracked robot climbs),
Z_TOL = 2 cm and ANGLE_TOL = 5 degrees (the DEM's rough ground and the solver's tolerance),
ANGLE_STEP = 10 degrees, and ``r`` the smallest wheel radius of the tracks and flippers (a body
rolling over an edge on a wheel of radius r turns at most 1 / r radians per metre it advances).
A pair that breaks the rule is **refined**: the state halfway between them (x, y and yaw
interpolated, the shorter way round) is evaluated and both halves are checked again, until ``d``
is at most ``d_min`` (half a DEM cell: below it the DEM holds nothing new). A pair still breaking
the rule at that spacing is a jump no motion passes (the foot of a wall and its top; a pitch
flipping faster than the robot can roll over an edge), and the move is refused; so is a move one
of whose refining states is not traversable.
"""

from __future__ import annotations

import math

import numpy as np

#: the steepest rise of the base per metre moved that is not a jump (a 45 degree climb)
Z_RATE = 1.0
#: metres of z and radians of roll or pitch that any pair may differ by (rough ground, solver tolerance)
Z_TOL = 0.02
ANGLE_TOL = math.radians(5.0)
#: radians of roll or pitch between two samples further apart than d_min that are refined
ANGLE_STEP = math.radians(10.0)


def smallest_wheel(robot) -> float:
    """The smallest wheel radius of the robot's tracks and flipper tips, metres."""
    radii = [t.wheel_radius for t in robot.tracks] + [f.radius_tip for f in robot.flippers]
    return float(min(radii))


def _wrap(a: np.ndarray) -> np.ndarray:
    return np.abs(np.angle(np.exp(1j * a)))


def breaks(pose: np.ndarray, a: np.ndarray, b: np.ndarray, d: np.ndarray, wheel: float, d_min: float) -> np.ndarray:
    """(N,) bool: the rests at rows ``a`` and ``b`` of ``pose`` (x, y, z, roll, pitch, yaw), ``d`` metres
    apart (see the module docstring), break the continuity rule."""
    pa, pb = pose[a], pose[b]
    dz = np.abs(pb[:, 2] - pa[:, 2])
    dang = np.maximum(_wrap(pb[:, 3] - pa[:, 3]), _wrap(pb[:, 4] - pa[:, 4]))
    turn = np.where(d > d_min, ANGLE_STEP, d / wheel + ANGLE_TOL)
    with np.errstate(invalid="ignore"):
        return ~((dz <= Z_RATE * d + Z_TOL) & (dang <= turn))


def continuous(evaluator, a: np.ndarray, b: np.ndarray, d: np.ndarray, *, wheel: float, d_min: float) -> np.ndarray:
    """(N,) bool: the robot passes from the state at row ``a[n]`` to the one at ``b[n]``, refining as needed.

    Parameters
    ----------
    evaluator : `tracktrav.plan.evaluate.StateEvaluator` holding both rows (both traversable).
    a, b : (N,) rows. d : (N,) metres any point of the robot moves between them (``ds + reach |dyaw|``).
    wheel : `smallest_wheel`, metres. d_min : refine no finer than this, metres.
    """
    a, b = np.asarray(a, np.int64), np.asarray(b, np.int64)
    d = np.asarray(d, float)
    ok = np.ones(len(a), bool)
    owner = np.arange(len(a))
    bad = breaks(evaluator.pose, a, b, d, wheel, d_min)
    owner, a, b, d = owner[bad], a[bad], b[bad], d[bad]
    while len(owner):
        coarse = d > d_min
        ok[owner[~coarse]] = False  # a jump at the finest spacing: no motion passes it
        keep = coarse & ok[owner]
        owner, a, b, d = owner[keep], a[keep], b[keep], d[keep]
        if not len(owner):
            break
        sa, sb = evaluator.states[a], evaluator.states[b]
        mid = (sa + sb) / 2
        mid[:, 2] = sa[:, 2] + np.angle(np.exp(1j * (sb[:, 2] - sa[:, 2]))) / 2
        m = evaluator.rows(mid)
        ok[owner[~evaluator.traversable[m]]] = False
        owner = np.concatenate([owner, owner])
        a, b = np.concatenate([a, m]), np.concatenate([m, b])
        d = np.concatenate([d, d]) / 2
        keep = ok[owner] & evaluator.traversable[a] & evaluator.traversable[b]
        owner, a, b, d = owner[keep], a[keep], b[keep], d[keep]
        bad = breaks(evaluator.pose, a, b, d, wheel, d_min)
        owner, a, b, d = owner[bad], a[bad], b[bad], d[bad]
    return ok
