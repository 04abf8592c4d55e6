"""Compiled per-tick arithmetic of the allocator (numba, cached on disk).

At 250 Hz on a 6x4 problem numpy's per-call cost outweighed the sums; these loops do the
weighted least-squares set-up and its unconstrained answer. The allocator (allocator.py)
keeps the problem statement, the QP and the active-set refinement.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def row_transform(ax, ay, az, S):
    """S (6x6) into S: torques unchanged, force split into the collective axis a (unit) and two
    lateral directions (orthonormal, so lateral weights do not depend on the basis choice)."""
    if abs(ax) < 0.9:  # e1 = a x helper, helper = x unless a is nearly along x
        e0, e1, e2 = 0.0, az, -ay
    else:
        e0, e1, e2 = -az, 0.0, ax
    k = 1.0 / math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
    e0, e1, e2 = e0 * k, e1 * k, e2 * k
    f0, f1, f2 = ay * e2 - az * e1, az * e0 - ax * e2, ax * e1 - ay * e0
    S[:, :] = 0.0
    S[0, 0] = S[1, 1] = S[2, 2] = 1.0
    S[3, 3], S[3, 4], S[3, 5] = ax, ay, az
    S[4, 3], S[4, 4], S[4, 5] = e0, e1, e2
    S[5, 3], S[5, 4], S[5, 5] = f0, f1, f2


@njit(cache=True)
def _lu_solve(A, b, x):
    """x = A^-1 b by Gaussian elimination with partial pivoting; False if A is singular."""
    n = A.shape[0]
    M = A.copy()
    y = b.copy()
    for c in range(n):
        p = c
        for r in range(c + 1, n):
            if abs(M[r, c]) > abs(M[p, c]):
                p = r
        if M[p, c] == 0.0:
            return False
        if p != c:
            for k in range(n):
                M[c, k], M[p, k] = M[p, k], M[c, k]
            y[c], y[p] = y[p], y[c]
        for r in range(c + 1, n):
            f = M[r, c] / M[c, c]
            for k in range(c, n):
                M[r, k] -= f * M[c, k]
            y[r] -= f * y[c]
    for r in range(n - 1, -1, -1):
        s = y[r]
        for k in range(r + 1, n):
            s -= M[r, k] * x[k]
        x[r] = s / M[r, r]
    return True


@njit(cache=True)
def weighted_least_squares(B, wrench, sqrt_w, axis, G, h, GtG, Gth, t_unc):
    """G = W^1/2 S B, h = W^1/2 S w (S from the force axis), the normal equations GtG, Gth, and
    their solution t_unc with one step of iterative refinement on the weighted residual (the
    normal equations square G's condition number). Returns False when GtG is singular."""
    ax, ay, az = axis[0], axis[1], axis[2]
    k = 1.0 / math.sqrt(ax * ax + ay * ay + az * az)
    S = np.empty((6, 6))
    row_transform(ax * k, ay * k, az * k, S)
    m, n = B.shape
    for r in range(6):
        sw = sqrt_w[r]
        s = 0.0
        for j in range(6):
            s += S[r, j] * wrench[j]
        h[r] = sw * s
        for i in range(n):
            s = 0.0
            for j in range(6):
                s += S[r, j] * B[j, i]
            G[r, i] = sw * s
    for i in range(n):
        s = 0.0
        for r in range(6):
            s += G[r, i] * h[r]
        Gth[i] = s
        for j in range(n):
            s = 0.0
            for r in range(6):
                s += G[r, i] * G[r, j]
            GtG[i, j] = s
    return _refined_solve(GtG, Gth, G, h, 0.0, np.zeros(n), np.ones(n), t_unc)


@njit(cache=True)
def well_conditioned(GtG):
    """The normal matrix is well conditioned enough for the residual-only (lexicographic)
    answer: smallest eigenvalue above 1e-11 of the largest (numpy's eigvalsh, one call)."""
    ev = np.linalg.eigvalsh(GtG)
    return ev[0] > 1e-11 * ev[-1]


@njit(cache=True)
def _masked_system(M, free, fixed, A):
    """A = M (free free') + diag(fixed): fixed variables become identity rows."""
    n = M.shape[0]
    for i in range(n):
        for j in range(n):
            A[i, j] = M[i, j] * (free[i] * free[j]) + (fixed[i] if i == j else 0.0)


@njit(cache=True)
def _refined_solve(A, rhs, G, h, lam, t_pref, free, t):
    """t = A^-1 rhs, plus one step of iterative refinement on the weighted residual
    (free rows only); False if A is singular."""
    n = A.shape[0]
    if not _lu_solve(A, rhs, t):
        return False
    r = np.empty(G.shape[0])
    for k in range(G.shape[0]):
        s = h[k]
        for i in range(n):
            s -= G[k, i] * t[i]
        r[k] = s
    g, dt = np.empty(n), np.empty(n)
    for i in range(n):
        s = 0.0
        for k in range(G.shape[0]):
            s += G[k, i] * r[k]
        g[i] = free[i] * (s - lam * (t[i] - t_pref[i]))
    if not _lu_solve(A, g, dt):
        return False
    for i in range(n):
        t[i] += dt[i]
    return True


@njit(cache=True)
def solve_fixed(G, h, M, b, lam, t_pref, fixed_at_zero, t):
    """The optimum of the normal equations (M, b) with the `fixed_at_zero` rotors held at 0,
    the others free, into t; False if singular or not finite."""
    n = M.shape[0]
    fixed, free = np.empty(n), np.empty(n)
    for i in range(n):
        fixed[i] = 1.0 if fixed_at_zero[i] else 0.0
        free[i] = 1.0 - fixed[i]
    A, rhs = np.empty((n, n)), np.empty(n)
    _masked_system(M, free, fixed, A)
    for i in range(n):
        rhs[i] = free[i] * b[i]
    if not _refined_solve(A, rhs, G, h, lam, t_pref, free, t):
        return False
    s = 0.0
    for i in range(n):
        s += t[i]
    return math.isfinite(s)


@njit(cache=True)
def active_set(G, h, M, b, lam, t_max, t_pref, x0, tol_b, tscale, gscale, t):
    """Exact primal active-set iterations on the box 0 <= t <= t_max seeded with x0's active
    set, into t; True when the KKT conditions hold to round-off (else t = x0)."""
    n = M.shape[0]
    lower, upper = np.empty(n, dtype=np.bool_), np.empty(n, dtype=np.bool_)
    for i in range(n):
        lower[i] = x0[i] <= tol_b or t_max[i] <= 0
        upper[i] = (not lower[i]) and x0[i] >= t_max[i] - tol_b
    fixed, free, tb = np.empty(n), np.empty(n), np.empty(n)
    A, rhs = np.empty((n, n)), np.empty(n)
    for _ in range(2 * n + 2):
        for i in range(n):
            fixed[i] = 1.0 if (lower[i] or upper[i]) else 0.0
            free[i] = 1.0 - fixed[i]
            tb[i] = t_max[i] if upper[i] else 0.0
        _masked_system(M, free, fixed, A)
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += M[i, j] * (fixed[j] * tb[j])
            rhs[i] = free[i] * (b[i] - s) + fixed[i] * tb[i]
        if not _refined_solve(A, rhs, G, h, lam, t_pref, free, t):
            break
        k, worst = -1, 1e-12 * tscale  # fix the worst violator at its bound and retry
        for i in range(n):
            over = (max(-t[i], 0.0) + max(t[i] - t_max[i], 0.0)) * free[i]
            if over > worst:
                k, worst = i, over
        if k >= 0:
            if t[k] < 0:
                lower[k] = True
            else:
                upper[k] = True
            continue
        k, worst = -1, gscale  # a bound that pushes the wrong way: release it
        for i in range(n):
            g = 0.0
            for j in range(n):
                g += M[i, j] * t[j]
            g -= b[i]  # gradient of the (lexicographic) objective
            wrong = (max(-g, 0.0) if (lower[i] and t_max[i] > 0) else 0.0) + (max(g, 0.0) if upper[i] else 0.0)
            if wrong > worst:
                k, worst = i, wrong
        if k >= 0:
            lower[k] = upper[k] = False
            continue
        return True
    for i in range(n):
        t[i] = x0[i]
    return False
