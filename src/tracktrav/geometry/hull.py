"""The support polygon's convex hull (numba kernel): contacts seen from above, merged within
`MERGE_DISTANCE`, ordered counter-clockwise (Andrew's monotone chain), each vertex keeping its 3D
position. Its numpy twin is `scipy.spatial.ConvexHull` in tests/test_costs_stability.py; the
angle stability A (`tracktrav.costs.stability`) and the compiled robot (`robot.compiled`) read it.
"""

from __future__ import annotations

import math

import numba
import numpy as np


#: Contacts closer than this (metres, seen from above) are one support point: the lowest of them.
MERGE_DISTANCE = 1e-3
#: Turns (m^2, twice the signed triangle area) at or below this count as collinear in the hull.
_COLLINEAR = 1e-12


@numba.njit(cache=True, nogil=True, inline="always")
def _before(contacts, a, b):
    """Whether contact a sorts before contact b by (x, y, z)."""
    if contacts[a, 0] != contacts[b, 0]:
        return contacts[a, 0] < contacts[b, 0]
    if contacts[a, 1] != contacts[b, 1]:
        return contacts[a, 1] < contacts[b, 1]
    return contacts[a, 2] < contacts[b, 2]


@numba.njit(cache=True, nogil=True, inline="always")
def _turn(contacts, o, a, b):
    """z of (a - o) x (b - o) in the horizontal plane: > 0 for a left (counter-clockwise) turn."""
    return ((contacts[a, 0] - contacts[o, 0]) * (contacts[b, 1] - contacts[o, 1])
            - (contacts[a, 1] - contacts[o, 1]) * (contacts[b, 0] - contacts[o, 0]))


@numba.njit(cache=True, nogil=True)
def support_polygon_kernel(contacts, n_contacts, out_index):
    """Support polygon of the first ``n_contacts`` contacts (numba kernel).

    Contacts with a non-finite coordinate are skipped; a contact within `MERGE_DISTANCE` of an
    earlier one horizontally is merged with it, the lower of the two standing for both (a near-
    vertical axis between them would have no meaningful force angle). Andrew's monotone chain on (x, y); collinear points are dropped.
    Cost O(K^2) in the number of contacts K (insertion sort, duplicate scan); one scratch array.

    Parameters
    ----------
    contacts : ndarray of shape (K, 3), float64, metres, world frame
    n_contacts : int
        How many leading rows of ``contacts`` to use (rows beyond are ignored, e.g. padding).
    out_index : ndarray of shape (>= n_contacts,), int64
        Receives the polygon's vertices as row indices into ``contacts``, counter-clockwise seen
        from above, starting at the smallest (x, y).

    Returns
    -------
    int: the number M of vertices written. 2 = a segment (two distinct support points or all
    collinear), 0 = fewer than two distinct support points.
    """
    n = min(n_contacts, contacts.shape[0])
    if n <= 0:
        return 0
    work = np.empty(3 * n + 1, np.int64)  # [0, n): kept contacts, sorted; [n, 3n + 1): hull stack
    kept = 0
    for c in range(n):
        x, y, z = contacts[c, 0], contacts[c, 1], contacts[c, 2]
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
            continue
        duplicate = False
        for q in range(kept):
            o = work[q]
            dx, dy = x - contacts[o, 0], y - contacts[o, 1]
            if dx * dx + dy * dy < MERGE_DISTANCE * MERGE_DISTANCE:
                duplicate = True
                if z < contacts[o, 2]:
                    work[q] = c  # a stack seen from above: the lowest contact supports
                break
        if not duplicate:
            work[kept] = c
            kept += 1
    for s in range(1, kept):  # insertion sort by (x, y, z)
        v = work[s]
        t = s - 1
        while t >= 0 and _before(contacts, v, work[t]):
            work[t + 1] = work[t]
            t -= 1
        work[t + 1] = v
    if kept < 2:
        return 0
    base = n
    k = 0
    for s in range(kept):  # lower chain
        while k >= 2 and _turn(contacts, work[base + k - 2], work[base + k - 1], work[s]) <= _COLLINEAR:
            k -= 1
        work[base + k] = work[s]
        k += 1
    lower = k + 1
    for s in range(kept - 2, -1, -1):  # upper chain
        while k >= lower and _turn(contacts, work[base + k - 2], work[base + k - 1], work[s]) <= _COLLINEAR:
            k -= 1
        work[base + k] = work[s]
        k += 1
    m = k - 1  # the last point repeats the first
    if m == 2:
        a, b = work[base], work[base + 1]
        dx, dy = contacts[b, 0] - contacts[a, 0], contacts[b, 1] - contacts[a, 1]
        if dx * dx + dy * dy < MERGE_DISTANCE * MERGE_DISTANCE:
            return 0  # a vertical stack of contacts: no horizontal extent
    if m < 2:
        return 0
    for s in range(m):
        out_index[s] = work[base + s]
    return m
