"""Compiled per-sample arithmetic of the failure detector (numba, cached on disk).

The detector runs at 250 Hz on 6x4 matrices: in numpy nearly all of its time was per-call
overhead, not arithmetic. These kernels do the same sums in loops over plain arrays; the
classes around them (effectiveness_estimator.py, sudden_loss.py) keep the state and the API.
Each formula is written once, here; the docstrings of those classes explain them.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

N_CH = 60  # filtered channels: y (6), Phi (6x4), J (6x4), dH (3), v (3)


@njit(cache=True)
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True)
def sample_terms(mass, com, I_c, pm, pr, pdr, pleg, w, phi_rate, Pi, H):
    """Pi = w x c + c_dot and H = I_c w + sum m_j (r_j - c) x (r_j_dot - c_dot), into Pi, H."""
    n = pm.shape[0]
    cd0 = cd1 = cd2 = 0.0
    for p in range(n):
        q = phi_rate[pleg[p]]
        cd0 += pm[p] * pdr[p, 0] * q
        cd1 += pm[p] * pdr[p, 1] * q
        cd2 += pm[p] * pdr[p, 2] * q
    cd0 /= mass
    cd1 /= mass
    cd2 /= mass
    x0, x1, x2 = _cross(w[0], w[1], w[2], com[0], com[1], com[2])
    Pi[0], Pi[1], Pi[2] = x0 + cd0, x1 + cd1, x2 + cd2
    for k in range(3):
        H[k] = I_c[k, 0] * w[0] + I_c[k, 1] * w[1] + I_c[k, 2] * w[2]
    for p in range(n):
        q = phi_rate[pleg[p]]
        r0, r1, r2 = _cross(pr[p, 0] - com[0], pr[p, 1] - com[1], pr[p, 2] - com[2],
                            pdr[p, 0] * q - cd0, pdr[p, 1] * q - cd1, pdr[p, 2] * q - cd2)
        H[0] += pm[p] * r0
        H[1] += pm[p] * r1
        H[2] += pm[p] * r2


@njit(cache=True)
def cholesky(S, L):
    """Lower-triangular L with L L' = S into L; False when S is not positive definite."""
    n = S.shape[0]
    for i in range(n):
        for j in range(i + 1):
            s = S[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                if not s > 0.0:
                    return False
                L[i, i] = math.sqrt(s)
            else:
                L[i, j] = s / L[j, j]
    return True


@njit(cache=True)
def cholesky_solve(S, B, L, X):
    """X = S^-1 B for symmetric positive-definite S (n x n), B (n x m), L scratch (n x n).
    Returns False (X untouched) when S is not positive definite."""
    if not cholesky(S, L):
        return False
    n = S.shape[0]
    m = B.shape[1]
    for c in range(m):
        for i in range(n):  # forward: L z = b
            s = B[i, c]
            for k in range(i):
                s -= L[i, k] * X[k, c]
            X[i, c] = s / L[i, i]
        for i in range(n - 1, -1, -1):  # back: L' x = z
            s = X[i, c]
            for k in range(i + 1, n):
                s -= L[k, i] * X[k, c]
            X[i, c] = s / L[i, i]
    return True


@njit(cache=True)
def _add_model_cov(ch, R):
    """R += J J' + diag(dH^2) + v v' (the last two on the torque block), from the channels."""
    for a in range(6):
        for b in range(6):
            s = 0.0
            for i in range(4):
                s += ch[30 + 4 * a + i] * ch[30 + 4 * b + i]
            if a < 3 and b < 3:
                s += ch[57 + a] * ch[57 + b]
                if a == b:
                    s += ch[54 + a] * ch[54 + a]
            R[a, b] += s


@njit(cache=True)
def residual_and_update(dt, m, gamma, cur_f, prv_f, cur_w, prv_w, cur_Pi, prv_Pi, cur_H, prv_H,
                        cur_B, prv_B, cur_T, prv_T, cur_D, prv_D, I_diag, motor_tau, spin_k, unc, noise, kf, coef,
                        z1, z2, primed, R_base, eta, P, y_raw, Phi_raw, R_raw, innov):
    """One IMU sample of the slow path, in place: the raw residual terms (y_raw, Phi_raw,
    R_raw, for the sudden-loss test; cur_D / prv_D the modelled drag wrench, moment about the
    centre of mass and force, taken out of y), the low-pass filters (z1, z2: N_CH channels) and the
    Kalman update of eta and P. unc = (tau_unc, inertia_unc, k_moment_unc); noise = (gyro,
    accel, raw scale); kf = (q_per_sqrt_s, p_max, eta_min, eta_max); coef = (b0, b1, a1, a2).
    Returns the normalised innovation squared (NaN if S was not positive definite)."""
    w0, w1, w2 = 0.5 * (cur_w[0] + prv_w[0]), 0.5 * (cur_w[1] + prv_w[1]), 0.5 * (cur_w[2] + prv_w[2])
    P0, P1, P2 = 0.5 * (cur_Pi[0] + prv_Pi[0]), 0.5 * (cur_Pi[1] + prv_Pi[1]), 0.5 * (cur_Pi[2] + prv_Pi[2])
    H0, H1, H2 = 0.5 * (cur_H[0] + prv_H[0]), 0.5 * (cur_H[1] + prv_H[1]), 0.5 * (cur_H[2] + prv_H[2])
    c0, c1, c2 = _cross(w0, w1, w2, P0, P1, P2)
    for k, ck in ((0, c0), (1, c1), (2, c2)):
        f = 0.5 * (cur_f[k] + prv_f[k])
        y_raw[3 + k] = m * (f + (cur_Pi[k] - prv_Pi[k]) / dt + ck) - 0.5 * (cur_D[3 + k] + prv_D[3 + k])
    x = np.empty(N_CH)
    h0, h1, h2 = _cross(w0, w1, w2, H0, H1, H2)
    wm = (w0, w1, w2)
    for k, hk in ((0, h0), (1, h1), (2, h2)):
        dH = (cur_H[k] - prv_H[k]) / dt
        y_raw[k] = dH + hk + gamma * wm[k] - 0.5 * (cur_D[k] + prv_D[k])
        x[54 + k] = unc[1] * dH  # dH_raw
    for i in range(4):
        T_mid = 0.5 * (cur_T[i] + prv_T[i])
        jt = unc[0] * motor_tau * (cur_T[i] - prv_T[i]) / dt
        for r in range(6):
            b = 0.5 * (cur_B[r, i] + prv_B[r, i])
            Phi_raw[r, i] = b * T_mid
            x[30 + 4 * r + i] = b * jt  # J_raw
    for r in range(3):
        s = 0.0
        for i in range(4):
            s += 0.5 * (cur_B[3 + r, i] + prv_B[3 + r, i]) * spin_k[i] * 0.5 * (cur_T[i] + prv_T[i])
        x[57 + r] = unc[2] * s  # v_raw
    for r in range(6):
        x[r] = y_raw[r]
        for i in range(4):
            x[6 + 4 * r + i] = Phi_raw[r, i]
    # Raw covariance: the model terms plus IMU white noise.
    R_raw[:, :] = 0.0
    _add_model_cov(x, R_raw)
    sc = noise[2] * noise[2]
    for k in range(3):
        sd = abs(I_diag[k]) * noise[0] * math.sqrt(2.0) / dt
        R_raw[k, k] += sd * sd * sc
        sd = m * noise[1]
        R_raw[3 + k, 3 + k] += sd * sd * sc
    # The slow path: everything through the same second-order low-pass.
    b0, b1, a1, a2 = coef[0], coef[1], coef[2], coef[3]
    if not primed[0]:
        for k in range(N_CH):
            z1[k] = x[k] / (1.0 + a1 + a2)
            z2[k] = z1[k]
        primed[0] = True
    xf = np.empty(N_CH)
    for k in range(N_CH):
        wk = x[k] - a1 * z1[k] - a2 * z2[k]
        xf[k] = b0 * wk + b1 * z1[k] + b0 * z2[k]
        z2[k] = z1[k]
        z1[k] = wk
    Phi = np.empty((6, 4))
    for r in range(6):
        for i in range(4):
            Phi[r, i] = xf[6 + 4 * r + i]
    R = R_base.copy()
    _add_model_cov(xf, R)
    # Kalman update with random-walk states.
    q = kf[0] * kf[0] * dt
    for i in range(4):
        P[i, i] += q
    for r in range(6):
        s = xf[r]
        for i in range(4):
            s -= Phi[r, i] * eta[i]
        innov[r] = s
    PhiP = np.empty((6, 4))  # Phi P
    for r in range(6):
        for j in range(4):
            s = 0.0
            for i in range(4):
                s += Phi[r, i] * P[i, j]
            PhiP[r, j] = s
    S = np.empty((6, 6))
    for a in range(6):
        for b in range(6):
            s = R[a, b]
            for j in range(4):
                s += PhiP[a, j] * Phi[b, j]
            S[a, b] = s
    rhs = np.empty((6, 5))
    for r in range(6):
        rhs[r, 0] = innov[r]
        for j in range(4):
            rhs[r, 1 + j] = PhiP[r, j]
    sol = np.empty((6, 5))
    if not cholesky_solve(S, rhs, np.zeros((6, 6)), sol):
        return math.nan
    nis = 0.0
    for r in range(6):
        nis += innov[r] * sol[r, 0]
    # K = P Phi' (times S^-1): eta += K S^-1 r, P -= K S^-1 Phi P; P Phi' = (Phi P)'.
    for i in range(4):
        s = 0.0
        for r in range(6):
            s += PhiP[r, i] * sol[r, 0]
        eta[i] = min(max(eta[i] + s, kf[2]), kf[3])
    Pn = np.empty((4, 4))
    for i in range(4):
        for j in range(4):
            s = 0.0
            for r in range(6):
                s += PhiP[r, i] * sol[r, 1 + j]
            Pn[i, j] = P[i, j] - s
    for i in range(4):
        for j in range(4):
            P[i, j] = 0.5 * (Pn[i, j] + Pn[j, i])
    # A rotor without thrust gets no information and its variance grows: cap it.
    sc4 = np.empty(4)
    for i in range(4):
        d = min(max(P[i, i], 1e-8), kf[1])
        sc4[i] = math.sqrt(d / max(P[i, i], 1e-12))
    for i in range(4):
        for j in range(4):
            P[i, j] *= sc4[i] * sc4[j]
    return nis


@njit(cache=True)
def whiten(r, Phi, S, a, b):
    """a = Phi' S^-1 r, b = diag(Phi' S^-1 Phi) into a, b; returns r' S^-1 r (NaN when S is not
    positive definite)."""
    n = S.shape[0]
    L = np.zeros((n, n))
    if not cholesky(S, L):
        return math.nan
    m = Phi.shape[1]
    rw = np.empty(n)
    for i in range(n):
        s = r[i]
        for k in range(i):
            s -= L[i, k] * rw[k]
        rw[i] = s / L[i, i]
    nis = 0.0
    for i in range(n):
        nis += rw[i] * rw[i]
    pw = np.empty(n)
    for c in range(m):
        for i in range(n):
            s = Phi[i, c]
            for k in range(i):
                s -= L[i, k] * pw[k]
            pw[i] = s / L[i, i]
        sa = sb = 0.0
        for i in range(n):
            sa += pw[i] * rw[i]
            sb += pw[i] * pw[i]
        a[c] = sa
        b[c] = sb
    return nis


@njit(cache=True)
def whiten_into_window(r, Phi, S, A, Bw, NIS):
    """whiten(r, Phi, S) into the window's newest row (rows: samples, newest last), the older
    rows shifted one back; returns the sample's nis, the window untouched when it is NaN."""
    n = Phi.shape[1]
    a, b = np.empty(n), np.empty(n)
    nis = whiten(r, Phi, S, a, b)
    if not math.isfinite(nis):
        return nis
    K = A.shape[0]
    for k in range(K - 1):
        NIS[k] = NIS[k + 1]
        for i in range(n):
            A[k, i] = A[k + 1, i]
            Bw[k, i] = Bw[k + 1, i]
    NIS[K - 1] = nis
    for i in range(n):
        A[K - 1, i] = a[i]
        Bw[K - 1, i] = b[i]
    return nis


@njit(cache=True)
def glr_best(A, Bw, NIS, count, loss_min, explain_max_per_dof, held):
    """The best sudden-loss candidate over every change point in the window (rows: samples,
    newest last, the last `count` valid) and rotor: (rotor, loss, g), rotor -1 when none.
    Suffix sums from the newest sample back: a, b, nis over the last k samples; g = a^2 / b,
    loss = -a / b; a candidate loses at least loss_min, is not held, and explains the residual
    (nis - g <= explain_max_per_dof * 6 k). The loss returned leaves out the suffix's oldest
    sample when it has more than one: the IMU averages over its interval, so the sample the
    loss happened in shows only part of it."""
    K, n = A.shape
    a = np.zeros(n)
    b = np.zeros(n)
    a_prev = np.zeros(n)  # the suffix one sample shorter
    b_prev = np.zeros(n)
    nis = 0.0
    best_i, best_g, best_loss = -1, -math.inf, 0.0
    for k in range(1, count + 1):
        row = K - k
        nis += NIS[row]
        for i in range(n):
            a_prev[i], b_prev[i] = a[i], b[i]
            a[i] += A[row, i]
            b[i] += Bw[row, i]
        for i in range(n):
            if not b[i] > 1e-9 or held[i]:
                continue
            g = a[i] * a[i] / b[i]
            d = -a[i] / b[i]  # a loss makes the residual negative along Phi_i
            if d >= loss_min and nis - g <= explain_max_per_dof * 6 * k and g > best_g:
                after = -a_prev[i] / b_prev[i] if k > 1 and b_prev[i] > 1e-9 else d
                best_i, best_g, best_loss = i, g, max(d, after)
    return best_i, best_loss, best_g
