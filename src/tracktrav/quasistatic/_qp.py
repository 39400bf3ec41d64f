"""A small dense quadratic program with a diagonal Hessian, solved exactly (numba kernel).

    minimise  1/2 x^T diag(h) x + g^T x   subject to   A x >= b

The dual active-set method of Goldfarb and Idnani (Math. Programming 27, 1983): start at the
unconstrained minimum, add the most violated constraint, step in the primal and dual spaces, drop
a constraint whose multiplier would turn negative, repeat. It is finite, needs no feasible start,
never holds more active constraints than variables, and touches each constraint row once per
added constraint: for the 3-8 variables of a pose solve it costs O(m n) per activation.
"""

from __future__ import annotations

import math

import numba
import numpy as np

#: a constraint counts as violated below -FEAS_TOL (the rows are scaled to metres of gap).
FEAS_TOL = 1e-10
#: cap on activations (each adds or drops one constraint).
MAX_ACTIVATIONS = 200

OK, INFEASIBLE, CAPPED = 0, 1, 2


@numba.njit(cache=True, nogil=True)
def _cholesky_solve(M, k, rhs, out, work):
    """Solve M[:k, :k] out = rhs for symmetric positive definite M (M is copied into work)."""
    for i in range(k):
        for j in range(k):
            work[i, j] = M[i, j]
    for j in range(k):
        s = work[j, j]
        for p in range(j):
            s -= work[j, p] * work[j, p]
        if s <= 1e-300:
            return False
        work[j, j] = math.sqrt(s)
        for i in range(j + 1, k):
            s = work[i, j]
            for p in range(j):
                s -= work[i, p] * work[j, p]
            work[i, j] = s / work[j, j]
    for i in range(k):
        s = rhs[i]
        for p in range(i):
            s -= work[i, p] * out[p]
        out[i] = s / work[i, i]
    for i in range(k - 1, -1, -1):
        s = out[i]
        for p in range(i + 1, k):
            s -= work[p, i] * out[p]
        out[i] = s / work[i, i]
    return True


@numba.njit(cache=True, nogil=True)
def solve_qp(h, g, A, b, m, x, active, lam, warm, n_warm):
    """Solve the QP of the module docstring over the first ``m`` rows of ``A``, ``b``.

    Parameters
    ----------
    h : ndarray (n,), the Hessian's diagonal (> 0).
    g : ndarray (n,), the linear term.
    A : ndarray (>= m, n), b : ndarray (>= m,): the constraint rows.
    m : int, rows in use.
    x : ndarray (n,), receives the solution.
    active : ndarray (n,), int64, receives the active rows (the first ``k`` entries).
    lam : ndarray (n,), receives their multipliers (>= 0).
    warm, n_warm : rows to try first (for example the previous solve's active rows), in order:
        each still violated is added before any scan for the most violated row. The solution is
        the same (the QP's is unique); only the work to reach it changes.

    Returns
    -------
    (status, k, activations): status OK, INFEASIBLE (no x satisfies the rows) or CAPPED
    (`MAX_ACTIVATIONS` reached; x is the last iterate), k the number of active rows.
    """
    n = h.shape[0]
    hinv = np.empty(n)
    for a in range(n):
        hinv[a] = 1.0 / h[a]
        x[a] = -g[a] * hinv[a]
    M = np.empty((n, n))  # N^T H^-1 N of the active rows
    work = np.empty((n, n))
    rhs = np.empty(n)
    r = np.empty(n)
    z = np.empty(n)
    k = np.int64(0)  # (not a literal: numba would compile _cholesky_solve for k = 0 apart)
    w = 0
    for it in range(MAX_ACTIVATIONS):
        p, w = _next_violated(A, b, m, x, n, warm, n_warm, w)
        if p < 0:
            return OK, k, it
        lam_p = 0.0
        while True:
            # r: change of the active multipliers, z: primal step, per unit of lam_p
            for t in range(k):
                s = 0.0
                for a in range(n):
                    s += A[active[t], a] * hinv[a] * A[p, a]
                rhs[t] = s
            if k > 0 and not _cholesky_solve(M, k, rhs, r, work):
                return INFEASIBLE, k, it
            for a in range(n):
                s = A[p, a]
                for t in range(k):
                    s -= A[active[t], a] * r[t]
                z[a] = hinv[a] * s
            zn = 0.0
            for a in range(n):
                zn += z[a] * A[p, a]
            s_p = -b[p]
            for a in range(n):
                s_p += A[p, a] * x[a]
            # full step (row p becomes active) and partial step (an active multiplier reaches 0);
            # with n rows active the new one depends on them (z is round-off): no full step
            t_full = -s_p / zn if (zn > 1e-14 and k < n) else math.inf
            t_part = math.inf
            drop = -1
            for t in range(k):
                if r[t] > 1e-14 and lam[t] / r[t] < t_part:
                    t_part = lam[t] / r[t]
                    drop = t
            step = min(t_full, t_part)
            if step == math.inf:
                return INFEASIBLE, k, it
            if t_full < math.inf:
                for a in range(n):
                    x[a] += step * z[a]
            for t in range(k):
                lam[t] -= step * r[t]
            lam_p += step
            if t_full <= t_part:
                active[k] = p
                lam[k] = lam_p
                k += 1
                break
            # drop the row whose multiplier reached zero, keep the others in order
            for t in range(drop, k - 1):
                active[t] = active[t + 1]
                lam[t] = lam[t + 1]
            k -= 1
            _active_gram(A, active, k, hinv, M)
        _active_gram(A, active, k, hinv, M)
    return CAPPED, k, MAX_ACTIVATIONS


@numba.njit(cache=True, nogil=True)
def _next_violated(A, b, m, x, n, warm, n_warm, w):
    """The row of ``A x >= b`` to add next (over the first ``n`` columns), and the next warm index:
    the first warm row from ``w`` still violated, else the most violated of the first ``m``
    (violation in metres of gap); -1 when none is violated by more than `FEAS_TOL`."""
    p = -1
    while p < 0 and w < n_warm:  # a warm row that is still violated
        i = warm[w]
        w += 1
        s = -b[i]
        for a in range(n):
            s += A[i, a] * x[a]
        if s < -FEAS_TOL:
            p = i
    if p < 0:  # the most violated row, its violation measured in metres of gap
        worst = -FEAS_TOL
        for i in range(m):
            s = -b[i]
            for a in range(n):
                s += A[i, a] * x[a]
            if s < worst:
                worst = s
                p = i
    return p, w


@numba.njit(cache=True, nogil=True)
def _active_gram(A, active, k, hinv, M):
    """M[:k, :k] = N^T H^-1 N for the active rows N."""
    n = hinv.shape[0]
    for t in range(k):
        for u in range(t + 1):
            s = 0.0
            for a in range(n):
                s += A[active[t], a] * hinv[a] * A[active[u], a]
            M[t, u] = s
            M[u, t] = s
