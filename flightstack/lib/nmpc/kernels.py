"""Compiled per-tick arithmetic of the NMPC's Python side (numba, cached on disk).

At 100 Hz on a 21-node horizon numpy's per-call cost outweighed the arithmetic of the
reference sampling, the warm-start shift and the plan's clipping. Each kernel repeats
numpy's own operations in numpy's order (np.interp, np.unwrap, np.mod, np.clip), so the
results are the same to the last bit; the numpy code stays beside each caller for the cases
the kernels decline. Each checks its shapes (ValueError: numba does not check bounds). The
signatures are explicit: compiled, or loaded from the cache, at import and never in flight;
an array of another layout (read-only, strided) raises TypeError.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, types

_F1, _F2 = "float64[::1]", "float64[:, ::1]"
_I1 = "int64[::1]"
_RO1 = types.Array(types.float64, 1, "C", readonly=True)  # the OCP's cached input bounds
_TWO_PI = 2 * math.pi


@njit(inline="always", cache=True)
def _mod(a, b):
    """np.mod of two floats (npy_divmod's remainder: the sign of b, +0.0 for an exact zero)."""
    m = np.fmod(a, b)
    if m != 0.0:
        if (b < 0.0) != (m < 0.0):
            m += b
    else:
        m = math.copysign(0.0, b)
    return m


@njit(inline="always", cache=True)
def _interval(x, xp):
    """np.interp's interval of x in strictly increasing xp: -2 for NaN, -1 before xp[0],
    n - 1 from xp[-1] on (held), else the last j with xp[j] <= x."""
    n = xp.size
    if x != x:
        return -2
    if x >= xp[n - 1]:
        return n - 1
    if x < xp[0]:
        return -1
    lo, hi = 0, n
    while lo < hi:
        mid = (lo + hi) >> 1
        if x >= xp[mid]:
            lo = mid + 1
        else:
            hi = mid
    return lo - 1


@njit(inline="always", cache=True)
def _interp_rows(t, xp, F, out):
    """out[k] = np.interp(t[k], xp, F[:, c]) for every column c (xp strictly increasing):
    numpy's slopes, its arithmetic slope (x - xp[j]) + f[j], its exact values at the
    samples and held ends, and its retry from the right end when that gives NaN."""
    n, nc = F.shape
    S = np.empty((max(n - 1, 1), nc))
    for j in range(n - 1):
        dx = xp[j + 1] - xp[j]
        for c in range(nc):
            S[j, c] = (F[j + 1, c] - F[j, c]) / dx
    for k in range(t.size):
        x = t[k]
        j = _interval(x, xp)
        if j == -2:
            out[k, :] = x
        elif j == -1:
            out[k, :] = F[0, :]
        elif j == n - 1 or xp[j] == x:
            out[k, :] = F[j, :]
        else:
            dx0, dx1 = x - xp[j], x - xp[j + 1]
            for c in range(nc):
                r = S[j, c] * dx0 + F[j, c]
                if r != r:
                    r = S[j, c] * dx1 + F[j + 1, c]
                    if r != r and F[j, c] == F[j + 1, c]:
                        r = F[j, c]
                out[k, c] = r


@njit(f"boolean({_F1}, {_F2}, {_F2}, {_F1}, {_F1}, {_F2}, {_F2}, {_F1})", cache=True)
def sample_reference(ts, p, v, yaw, t, P, V, Y):
    """P, V, Y = the reference (ts [n], p [n, 3], v [n, 3], yaw [n]) at times t [m], held
    beyond its ends, yaw unwrapped before interpolation: np.tile for n = 1, else
    np.interp per column and np.interp of np.unwrap(yaw). False (nothing trusted in the
    outputs) unless n = 1 or ts strictly increases and every yaw is finite."""
    n, m = ts.size, t.size
    if p.shape != (n, 3) or v.shape != (n, 3) or yaw.size != n or P.shape != (m, 3) or V.shape != (m, 3) \
            or Y.size != m or n == 0:
        raise ValueError("sample_reference: shapes disagree")
    if n == 1:
        for k in range(m):
            for i in range(3):
                P[k, i], V[k, i] = p[0, i], v[0, i]
            Y[k] = yaw[0]
        return True
    for i in range(n):
        if not math.isfinite(yaw[i]) or (i > 0 and not ts[i] > ts[i - 1]):
            return False
    F = np.empty((n, 7))  # the columns to interpolate: p, v, np.unwrap(yaw)
    F[:, 0:3], F[:, 3:6] = p, v
    F[0, 6] = yaw[0]
    acc = 0.0  # unwrap, period 2 pi: the corrections summed left to right (np.cumsum)
    for i in range(1, n):
        dd = yaw[i] - yaw[i - 1]
        ddmod = _mod(dd + math.pi, _TWO_PI) - math.pi
        if ddmod == -math.pi and dd > 0.0:
            ddmod = math.pi
        ph = 0.0 if abs(dd) < math.pi else ddmod - dd
        acc = ph if i == 1 else acc + ph
        F[i, 6] = yaw[i] + acc
    out = np.empty((m, 7))
    _interp_rows(t, ts, F, out)
    P[:, :], V[:, :], Y[:] = out[:, 0:3], out[:, 3:6], out[:, 6]
    return True


@njit(f"boolean({_F2}, {_F2}, {_F2}, {_F1}, float64, int64, int64, int64)", cache=True)
def fill_xref(X, P, V, Y, yaw0, ip, iv, iy):
    """X[:, ip:ip+3] = P, X[:, iv:iv+3] = V, X[:, iy] = each Y within pi of yaw0
    (yaw0 + np.mod(Y - yaw0 + pi, 2 pi) - pi). False, with the yaw column untouched,
    when some Y is not finite (yaw free there: the caller's numpy path)."""
    m = X.shape[0]
    if P.shape != (m, 3) or V.shape != (m, 3) or Y.size != m or min(ip, iv, iy) < 0 \
            or max(ip + 3, iv + 3, iy + 1) > X.shape[1]:
        raise ValueError("fill_xref: shapes disagree")
    for k in range(m):
        for i in range(3):
            X[k, ip + i] = P[k, i]
            X[k, iv + i] = V[k, i]
    for k in range(m):
        if not math.isfinite(Y[k]):
            return False
    for k in range(m):
        X[k, iy] = yaw0 + _mod(Y[k] - yaw0 + math.pi, _TWO_PI) - math.pi
    return True


@njit(f"void({_F2}, {_F2}, {_F2}, {_F2}, {_I1}, {_I1}, {_F1}, {_I1}, {_I1})", cache=True)
def shift_iterate(X, U, act_u, act_c, jm, j, w, ju, jc):
    """The warm start moved along its time axis: row k of X becomes
    X[jm[k]] + w[k] (X[j[k]] - X[jm[k]]), of U and act_u row ju[k], of act_c row jc[k]."""
    n = X.shape[0]
    if jm.size != n or j.size != n or w.size != n or ju.size != U.shape[0] or ju.size != act_u.shape[0] \
            or jc.size != act_c.shape[0] or U.shape[1] != act_u.shape[1]:
        raise ValueError("shift_iterate: shapes disagree")
    for idx, rows in ((jm, n), (j, n), (ju, U.shape[0]), (jc, act_c.shape[0])):
        for k in range(idx.size):
            if idx[k] < 0 or idx[k] >= rows:
                raise ValueError("shift_iterate: row index out of range")
    Xs = X.copy()
    for k in range(n):
        a, b, wk = jm[k], j[k], w[k]
        for i in range(X.shape[1]):
            x0 = Xs[a, i]
            X[k, i] = x0 + wk * (Xs[b, i] - x0)
    for A, idx in ((U, ju), (act_u, ju), (act_c, jc)):
        As = A.copy()
        for k in range(A.shape[0]):
            for i in range(A.shape[1]):
                A[k, i] = As[idx[k], i]


@njit(f"float64({_F2}, {_F2}, int64, int64)", cache=True)
def max_abs_change(X, X_before, c0, c1):
    """np.abs(X[:, c0:c1] - X_before[:, c0:c1]).max(), NaN if any difference is NaN."""
    if X.shape != X_before.shape or c0 < 0 or c1 > X.shape[1]:
        raise ValueError("max_abs_change: shapes disagree")
    r = 0.0
    for k in range(X.shape[0]):
        for i in range(c0, c1):
            d = abs(X[k, i] - X_before[k, i])
            if d != d:
                return d
            if d > r:
                r = d
    return r


@njit(inline="always", cache=True)
def _clip_to(x, lo, hi):
    """np.clip of one float by bound arrays: max then min, a tie gives the bound (NaN kept)."""
    if x == x:
        x = x if x > lo else lo
        if x == x:
            x = x if x < hi else hi
    return x


@njit(inline="always", cache=True)
def _clip_by(x, lo, hi):
    """np.clip of one float by scalar bounds (numpy's other loop): a tie keeps x."""
    x = x if x != x or x >= lo else lo
    return x if x != x or x <= hi else hi


@njit(types.void(types.float64[:, ::1], _RO1, _RO1), cache=True)
def clip_rows(U, lo, hi):
    """np.clip(U, lo, hi, out=U) for bounds lo, hi [ncols] (read-only) shared by every row."""
    if lo.size != U.shape[1] or hi.size != U.shape[1]:
        raise ValueError("clip_rows: shapes disagree")
    for k in range(U.shape[0]):
        for i in range(U.shape[1]):
            U[k, i] = _clip_to(U[k, i], lo[i], hi[i])


@njit(f"void({_F2}, int64, float64, float64, {_F2})", cache=True)
def clip_columns(U, c0, lo, hi, out):
    """out = np.clip(U[:, c0:c0 + out.shape[1]], lo, hi) for scalar bounds."""
    if out.shape[0] != U.shape[0] or c0 < 0 or c0 + out.shape[1] > U.shape[1]:
        raise ValueError("clip_columns: shapes disagree")
    for k in range(U.shape[0]):
        for i in range(out.shape[1]):
            out[k, i] = _clip_by(U[k, c0 + i], lo, hi)


@njit(f"boolean({_F2}, {_F2}, {_F1})", cache=True)
def horizon_finite(P, V, Y):
    """Every entry of P and V finite and no Y infinite (NaN yaw: free)."""
    for A in (P, V):
        for k in range(A.shape[0]):
            for i in range(A.shape[1]):
                if not math.isfinite(A[k, i]):
                    return False
    for k in range(Y.size):
        if math.isinf(Y[k]):
            return False
    return True


@njit([types.int64(types.UniTuple(types.float64[::1], n), types.float64) for n in (2, 8)], cache=True)
def finite_below(arrays, bound):
    """0 if some entry of the arrays is not finite, else 1 if every |entry| < bound, else -1
    (tuples of 2 or 8 vectors: the solution, the vehicle state)."""
    r = 1
    for a in arrays:
        for i in range(a.size):
            x = a[i]
            if not math.isfinite(x):
                return 0
            if abs(x) >= bound:
                r = -1
    return r
