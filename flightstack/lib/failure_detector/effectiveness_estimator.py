"""Online rotor-effectiveness estimation from the body-acceleration residual.

Whole-robot Newton-Euler with the legs as moving masses (the ROM's "plant" mass model), with
every term measured: accelerometer f (specific force at the base origin O), gyro w, joint
angles and rates. Per IMU sample

    F = m (f + d/dt Pi + w x Pi),             Pi = w x c + c_dot
    tau_c = d/dt H + w x H + gamma w,          H = I_c w + sum m_j (r_j - c) x (r_j_dot - c_dot)

(d/dt in body coordinates, by differencing consecutive samples), and the model is linear in
the effectiveness eta of the four rotors:

    y = [tau_c; F] = B_c(phi, psi) diag(T_applied) eta

with T_applied the commands through the rotors' first-order lag. y and the regressor go
through the same low-pass filter (it removes the differentiated gyro noise, not the
relation), then a Kalman filter with random-walk states tracks eta (RLS with forgetting by
covariance inflation; a rotor without thrust gets no information and its covariance grows
to a cap, so its estimate holds). With the defaults a step in effectiveness is tracked in
about 50 ms at 250 Hz with 0.003 rad/s gyro noise.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flightstack.lib.allocation.effectiveness import cross
from flightstack.lib.allocation.posture import PostureTerms
from flightstack.model.m4 import SPIN, M4Model


@dataclass(frozen=True)
class EstimatorConfig:
    lpf_hz: float = 8.0  # second-order Butterworth on y and the regressor
    q_per_sqrt_s: float = 0.08  # random-walk std of eta per sqrt(s)
    sigma_torque_Nm: float = 0.05  # measurement std after filtering
    sigma_force_N: float = 0.5
    p_init: float = 0.02  # initial variance of eta
    p_max: float = 0.25  # covariance cap (unexcited rotors)
    eta_min: float = 0.0
    eta_max: float = 1.3
    # Model uncertainty turned into measurement noise, so fast manoeuvres (where a wrong
    # rotor time constant or inertia shows most) move the estimate less than steady flight:
    # rotor lag error ~ tau_unc * tau * dT/dt per rotor, inertia error ~ inertia_unc * dH/dt,
    # reaction-moment error ~ k_moment_unc * sum_i SPIN_i k T_i n_i (zero in a balanced hover).
    tau_unc: float = 0.5
    inertia_unc: float = 0.2
    k_moment_unc: float = 0.15  # the rotors' shared reaction-moment coefficient
    mass_model: str = "plant"
    # IMU white noise (the EKF's EKF2_GYR_NOISE / EKF2_ACC_NOISE) for the raw-sample
    # covariance, inflated by raw_noise_scale for vibration and unmodelled terms.
    gyro_noise_rad_s: float = 0.003
    accel_noise_m_s2: float = 0.03
    raw_noise_scale: float = 2.0


class _Biquad:
    """Second-order Butterworth low-pass over an array of channels (direct form II)."""

    def __init__(self, fc_hz: float, fs_hz: float, shape):
        k = math.tan(math.pi * min(fc_hz, 0.45 * fs_hz) / fs_hz)
        q = math.sqrt(2.0)
        norm = 1.0 / (1.0 + q * k + k * k)
        self.b0 = k * k * norm
        self.b1 = 2 * self.b0
        self.a1 = 2 * (k * k - 1) * norm
        self.a2 = (1 - q * k + k * k) * norm
        self.z1 = np.zeros(shape)
        self.z2 = np.zeros(shape)
        self.primed = False

    def __call__(self, x: np.ndarray) -> np.ndarray:
        if not self.primed:
            # Start at steady state on the first sample (no start-up transient).
            self.z1 = self.z2 = x / (1.0 + self.a1 + self.a2)
            self.primed = True
        w = x - self.a1 * self.z1 - self.a2 * self.z2
        y = self.b0 * w + self.b1 * self.z1 + self.b0 * self.z2
        self.z2 = self.z1
        self.z1 = w
        return y


class EffectivenessEstimator:
    def __init__(self, model: M4Model, rate_hz: float = 250.0, config: EstimatorConfig = EstimatorConfig(),
                 posture: PostureTerms | None = None):
        self.model = model
        self.rate_hz = rate_hz
        self.config = config
        self._alpha_motor_tau = model.motor_time_constant_s
        self._spin_k = np.asarray(SPIN, dtype=float) * model.k_moment
        self.eta = np.ones(4)
        self.P = np.eye(4) * config.p_init
        self.T_applied = np.zeros(4)
        self._R = np.diag(np.array([config.sigma_torque_Nm] * 3 + [config.sigma_force_N] * 3) ** 2)
        self.innovation = np.zeros(6)
        self.nis = 0.0
        self.updates = 0
        self.raw = None  # (y, Phi, R) of the newest sample, unfiltered
        # Mass properties and B about the centre of mass, shared with the mixer when given.
        self.posture = posture if posture is not None else PostureTerms(model, config.mass_model)
        self._reset_signal()

    def _reset_signal(self) -> None:
        fs = self.rate_hz
        self._lp_y = _Biquad(self.config.lpf_hz, fs, 6)
        self._lp_H = _Biquad(self.config.lpf_hz, fs, (6, 4))
        self._lp_J = _Biquad(self.config.lpf_hz, fs, (6, 4))
        self._lp_dH = _Biquad(self.config.lpf_hz, fs, 3)
        self._lp_k = _Biquad(self.config.lpf_hz, fs, 3)
        self._prev = None
        self.raw = None

    def jump(self, i: int, eta_i: float, var: float) -> None:
        """A sudden change of rotor i found elsewhere: move the estimate there at once and
        restart the filters, whose memory still holds the healthy rotor."""
        self.eta[i] = float(np.clip(eta_i, self.config.eta_min, self.config.eta_max))
        self.P[i, :] = 0.0
        self.P[:, i] = 0.0
        self.P[i, i] = var
        self._reset_signal()

    def reset(self, eta: np.ndarray | None = None) -> None:
        """New flight: healthy prior, fresh filters."""
        self.eta = np.ones(4) if eta is None else np.asarray(eta, dtype=float).copy()
        self.P = np.eye(4) * self.config.p_init
        self.T_applied = np.zeros(4)
        self._reset_signal()

    def pause(self) -> None:
        """Stop learning (on ground, disarmed): keep eta, forget the signal history."""
        self._reset_signal()

    def propagate_motors(self, T_cmd: np.ndarray, dt_s: float) -> None:
        """Advance the rotor-lag model by dt with command T_cmd held (the plant's ZOH)."""
        T_cmd = np.clip(np.nan_to_num(np.asarray(T_cmd, dtype=float), nan=0.0), 0.0, self.model.limits.thrust_max_N)
        a = 1.0 - math.exp(-dt_s / self._alpha_motor_tau)
        self.T_applied = self.T_applied + a * (T_cmd - self.T_applied)

    def _sample_terms(self, accel_B, gyro_B, phi, psi, phi_rate):
        """Measured [tau_c; F] pieces at one sample and the regressor B_c diag(T)."""
        term = self.posture.at(phi, psi)
        mp, B_c = term.mass, term.B_c
        w = gyro_B
        rdot = mp.point_dr_dphi * phi_rate[mp.point_leg][:, None]
        cdot = (mp.point_mass_kg[:, None] * rdot).sum(axis=0) / mp.mass_kg
        Pi = cross(w, mp.com_B) + cdot
        rel = cross(mp.point_r_B - mp.com_B, rdot - cdot)
        H = mp.inertia_com_B @ w + (mp.point_mass_kg[:, None] * rel).sum(axis=0)
        return dict(m=mp.mass_kg, f=accel_B, w=w, Pi=Pi, H=H, B_c=B_c, I=mp.inertia_com_B)

    def step(self, dt_s: float, accel_B: np.ndarray, gyro_B: np.ndarray, phi: np.ndarray, psi: np.ndarray,
             phi_rate: np.ndarray) -> np.ndarray:
        """One IMU sample (after propagate_motors for the same instant); returns eta."""
        c = self.config
        cur = self._sample_terms(np.asarray(accel_B, float), np.asarray(gyro_B, float),
                                 np.asarray(phi, float), np.asarray(psi, float), np.asarray(phi_rate, float))
        cur["T"] = self.T_applied.copy()
        prev, self._prev = self._prev, cur
        if prev is None or dt_s <= 0:
            return self.eta
        # Midpoint of the differencing interval for every non-differenced term.
        w = 0.5 * (cur["w"] + prev["w"])
        Pi = 0.5 * (cur["Pi"] + prev["Pi"])
        H = 0.5 * (cur["H"] + prev["H"])
        f = 0.5 * (cur["f"] + prev["f"])
        m = cur["m"]
        F = m * (f + (cur["Pi"] - prev["Pi"]) / dt_s + cross(w, Pi))
        dH = (cur["H"] - prev["H"]) / dt_s
        tau = dH + cross(w, H) + self.model.gamma_damping * w
        y_raw = np.concatenate([tau, F])
        T_mid = 0.5 * (cur["T"] + prev["T"])
        B_mid = 0.5 * (cur["B_c"] + prev["B_c"])
        Phi_raw = B_mid * T_mid[None, :]
        # Model-uncertainty noise (rotor lag, inertia, reaction moment).
        dT = (cur["T"] - prev["T"]) / dt_s
        J_raw = B_mid * (c.tau_unc * self._alpha_motor_tau * dT)[None, :]
        dH_raw = c.inertia_unc * dH
        v_raw = c.k_moment_unc * (B_mid[3:6] * (self._spin_k * T_mid)[None, :]).sum(axis=1)
        # The unfiltered sample, for the sudden-loss test: its own sensor noise plus the
        # model terms unfiltered.
        R_raw = J_raw @ J_raw.T
        R_raw[0:3, 0:3] += np.diag(dH_raw * dH_raw) + np.outer(v_raw, v_raw)
        R_raw[np.diag_indices(6)] += self._raw_var(mp_inertia=cur["I"], m=m, dt_s=dt_s)
        self.raw = (y_raw, Phi_raw, R_raw)
        # The slow path: everything through the same low-pass filter.
        y = self._lp_y(y_raw)
        Phi = self._lp_H(Phi_raw)
        J = self._lp_J(J_raw)
        dH_f = self._lp_dH(dH_raw)
        v_k = self._lp_k(v_raw)
        R = self._R + J @ J.T
        R[0:3, 0:3] += np.diag(dH_f * dH_f) + np.outer(v_k, v_k)
        self._update(dt_s, y, Phi, R)
        return self.eta

    def _raw_var(self, mp_inertia: np.ndarray, m: float, dt_s: float) -> np.ndarray:
        """Per-sample variance of [tau; F] from IMU white noise: the gyro differenced over dt
        (torque = I dw/dt), the accelerometer times the mass."""
        c = self.config
        tau_sd = np.abs(np.diag(mp_inertia)) * c.gyro_noise_rad_s * math.sqrt(2.0) / dt_s
        f_sd = np.full(3, m * c.accel_noise_m_s2)
        return np.concatenate([tau_sd, f_sd]) ** 2 * c.raw_noise_scale ** 2

    def _update(self, dt_s: float, y: np.ndarray, Phi: np.ndarray, R: np.ndarray) -> None:
        c = self.config
        P = self.P + np.eye(4) * (c.q_per_sqrt_s ** 2 * dt_s)
        r = y - Phi @ self.eta
        S = Phi @ P @ Phi.T + R
        Sinv_r = np.linalg.solve(S, r)
        self.nis = float(r @ Sinv_r)  # normalised innovation squared (diagnostics)
        self.innovation = r
        K = P @ Phi.T  # times S^-1 below
        self.eta = np.clip(self.eta + K @ Sinv_r, c.eta_min, c.eta_max)
        P = P - K @ np.linalg.solve(S, Phi @ P)
        P = 0.5 * (P + P.T)
        # A rotor without thrust gets no information and its variance grows: cap it.
        d = np.clip(np.diag(P), 1e-8, c.p_max)
        scale = np.sqrt(d / np.maximum(np.diag(P), 1e-12))
        self.P = P * np.outer(scale, scale)
        self.updates += 1
