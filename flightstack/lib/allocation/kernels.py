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
    if not _lu_solve(GtG, Gth, t_unc):
        return False
    res = np.empty(6)
    for r in range(6):
        s = h[r]
        for i in range(n):
            s -= G[r, i] * t_unc[i]
        res[r] = s
    g = np.empty(n)
    for i in range(n):
        s = 0.0
        for r in range(6):
            s += G[r, i] * res[r]
        g[i] = s
    dt = np.empty(n)
    if not _lu_solve(GtG, g, dt):
        return False
    for i in range(n):
        t_unc[i] += dt[i]
    return True
