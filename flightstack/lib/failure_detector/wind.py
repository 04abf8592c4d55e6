"""Horizontal wind from the failure detector's force residual (PX4's EKF2 learns wind from
multirotor drag the same way: the accelerometer's in-plane specific force).

The detector takes the drag it models out of its residual, at the air-relative velocity
v_N - w. With the wind unknown, the drag of a steady wind reads as lost thrust: a moment the
rotors' effectiveness then explains, so an intact rotor gets flagged. The rotors' thrust acts
almost along the body's z axis, so the body x/y force residual is mostly drag, and drag is
what learns the wind here: a two-state Kalman filter with a random-walk wind
(`q_m_s_per_sqrt_s`, gust-like), measured through the drag's Jacobian (the rotors' linear
drag makes the wind observable even in a hover, where the body's quadratic drag has none).
The effectiveness estimate's uncertainty enters the measurement noise through the rotors'
in-plane thrust, so the moments after a loss, while the estimate is settling, move the wind
little.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from flightstack.model.m4 import AERO, AeroCoefficients


@dataclass(frozen=True)
class WindConfig:
    enabled: bool = True  # M4_FD_WIND_EN (only with the drag model)
    q_m_s_per_sqrt_s: float = 1.0  # random-walk std of the wind (M4_FD_WIND_Q)
    sigma_force_N: float = 3.0  # per-sample std of the in-plane force model (M4_FD_WIND_SIG)
    std_init_m_s: float = 3.0  # prior std at the start of a flight
    max_m_s: float = 25.0  # the estimate's bound (beyond it the vehicle cannot fly anyway)


class WindEstimator:
    """w_N (north, east, m/s) and its covariance; step() once per IMU sample while learning."""

    def __init__(self, c_rotor: float, config: WindConfig = WindConfig(), coeffs: AeroCoefficients = AERO):
        self.config = config
        self._c_rotor = float(c_rotor)
        self._cda = np.asarray(coeffs.body_cda_m2, dtype=float)
        self._rho = float(coeffs.air_density_kg_m3)
        self.reset()

    def reset(self) -> None:
        self.w_N = np.zeros(2)
        self.P = np.eye(2) * self.config.std_init_m_s ** 2

    def air_velocity_N(self, v_N) -> list[float]:
        """v_N - w (three components, the wind horizontal)."""
        w0, w1 = self.w_N.tolist()
        return [float(v_N[0]) - w0, float(v_N[1]) - w1, float(v_N[2])]

    def step(self, dt_s: float, y_raw: np.ndarray, Phi_raw: np.ndarray, R_raw: np.ndarray, eta: np.ndarray,
             P_eta: np.ndarray, R_NB: np.ndarray, v_air_B, T_believed: np.ndarray, n_B: np.ndarray) -> None:
        """One sample: y_raw / Phi_raw / R_raw the detector's raw residual terms (moment; force,
        drag at v_air_B taken out), eta / P_eta its effectiveness estimate before the sample,
        R_NB the attitude (rotation.quat_to_dcm)."""
        c = self.config
        wind_update(dt_s, y_raw, Phi_raw, R_raw, eta, P_eta, c.sigma_force_N, R_NB, np.asarray(v_air_B, dtype=float),
                    T_believed, n_B, self._cda, self._rho, self._c_rotor, c.q_m_s_per_sqrt_s, c.max_m_s,
                    self.w_N, self.P)


@njit(cache=True)
def wind_update(dt, y_raw, Phi_raw, R_raw, eta, P_eta, sigma_F, R, v_air_B, T, n_B, cda, rho, c_rotor,
                q_walk, w_max, w, P):
    """One Kalman update of the horizontal wind w (north, east; m/s) and its covariance P (2x2),
    in place, from the body x/y rows of the detector's raw force residual: r = y - Phi eta, with
    covariance R_raw + Phi P_eta Phi' + sigma_F^2 I (the effectiveness estimate's uncertainty
    through each rotor's in-plane thrust, and the model's). y is the measured force minus the
    thrust and the drag modelled at the air-relative velocity v_air_B = R_BN (v_N - w), R = R_NB:
    r ~ J R_BN (w_hat - w), J = dF_drag/dv_air (body drag -rho CdA_a |v_a| per axis, each rotor
    -c sqrt(T_i) (I - n n')). Returns the normalised innovation squared (NaN when S is singular)."""
    r = np.empty(2)
    R_r = np.empty((2, 2))
    for a in range(2):
        s = y_raw[3 + a]
        for i in range(4):
            s -= Phi_raw[3 + a, i] * eta[i]
        r[a] = s
        for b in range(2):
            s = R_raw[3 + a, 3 + b]
            for i in range(4):
                for j in range(4):
                    s += Phi_raw[3 + a, i] * P_eta[i, j] * Phi_raw[3 + b, j]
            R_r[a, b] = s
        R_r[a, a] += sigma_F * sigma_F
    if not (math.isfinite(r[0]) and math.isfinite(r[1])):
        return math.nan  # a broken sample teaches nothing (and must not poison the estimate)
    J = np.zeros((2, 3))  # body x/y rows of dF/dv_air
    for a in range(2):
        J[a, a] = -rho * cda[a] * abs(v_air_B[a])
    for i in range(T.shape[0]):
        if not T[i] > 0.0:
            continue
        c = -c_rotor * math.sqrt(T[i])
        for a in range(2):
            for b in range(3):
                J[a, b] += c * ((1.0 if a == b else 0.0) - n_B[i, a] * n_B[i, b])
    # H = d r / d w = -J R_BN[:, 0:2] (R_BN = R_NB'), so R_BN[b, j] = R[j, b].
    H = np.empty((2, 2))
    for a in range(2):
        for j in range(2):
            s = 0.0
            for b in range(3):
                s += J[a, b] * R[j, b]
            H[a, j] = -s
    qq = q_walk * q_walk * dt
    P[0, 0] += qq
    P[1, 1] += qq
    HP = np.empty((2, 2))
    for a in range(2):
        for j in range(2):
            HP[a, j] = H[a, 0] * P[0, j] + H[a, 1] * P[1, j]
    S = np.empty((2, 2))
    for a in range(2):
        for b in range(2):
            S[a, b] = R_r[a, b] + HP[a, 0] * H[b, 0] + HP[a, 1] * H[b, 1]
    det = S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]
    if not det > 0.0 or not S[0, 0] > 0.0:
        return math.nan
    Si00, Si01, Si11 = S[1, 1] / det, -S[0, 1] / det, S[0, 0] / det
    e0, e1 = r[0], r[1]  # the residual predicted at w_hat is zero
    z0, z1 = Si00 * e0 + Si01 * e1, Si01 * e0 + Si11 * e1  # S^-1 r
    # K = P H' S^-1 = (H P)' S^-1: w += K r, P -= K H P.
    for j in range(2):
        w[j] += HP[0, j] * z0 + HP[1, j] * z1
    Pn = np.empty((2, 2))
    for i in range(2):
        for j in range(2):
            k0 = HP[0, i] * Si00 + HP[1, i] * Si01
            k1 = HP[0, i] * Si01 + HP[1, i] * Si11
            Pn[i, j] = P[i, j] - (k0 * HP[0, j] + k1 * HP[1, j])
    for i in range(2):
        for j in range(2):
            P[i, j] = 0.5 * (Pn[i, j] + Pn[j, i])
    norm = math.sqrt(w[0] * w[0] + w[1] * w[1])
    if norm > w_max:
        w[0] *= w_max / norm
        w[1] *= w_max / norm
    return e0 * z0 + e1 * z1
