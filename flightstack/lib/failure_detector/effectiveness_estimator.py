"""Online rotor-effectiveness estimation from the body-acceleration residual.

Whole-robot Newton-Euler with the legs as moving masses (the ROM's "plant" mass model), with
every term measured: accelerometer f (specific force at the base origin O), gyro w, joint
angles and rates. Per IMU sample

    F = m (f + d/dt Pi + w x Pi),             Pi = w x c + c_dot
    tau_c = d/dt H + w x H + gamma w,          H = I_c w + sum m_j (r_j - c) x (r_j_dot - c_dot)

(d/dt in body coordinates, by differencing consecutive samples), and the model is linear in
the effectiveness eta of the four rotors:

    y = [tau_c; F] - D = B_c(phi, psi) diag(T_applied) eta

with D the drag wrench the model predicts (flightstack.model.drag: body drag and each rotor's
drag, at the estimated air-relative velocity, the wind as the detector learns it in wind.py),
so flight at speed or in wind does not read as lost thrust, and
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

from flightstack.lib.allocation.posture import PostureTerms
from flightstack.lib.failure_detector import kernels
from flightstack.lib.finite import all_finite
from flightstack.model.drag import drag_wrench_B, rotor_drag_coeff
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
    # IMU white noise (the EKF's EKF2_GYR_NOISE / EKF2_ACC_NOISE) for the raw-sample
    # covariance, inflated by raw_noise_scale for vibration and unmodelled terms.
    gyro_noise_rad_s: float = 0.003
    accel_noise_m_s2: float = 0.03
    raw_noise_scale: float = 2.0
    # Drag (flightstack.model.drag, AERO) taken out of the residual, at the estimated
    # air-relative velocity: without it, drag at speed reads as lost thrust (M4_FD_DRAG_EN).
    drag: bool = True


def _butterworth(fc_hz: float, fs_hz: float) -> np.ndarray:
    """(b0, b1, a1, a2) of a second-order Butterworth low-pass (direct form II, b2 = b0)."""
    k = math.tan(math.pi * min(fc_hz, 0.45 * fs_hz) / fs_hz)
    q = math.sqrt(2.0)
    norm = 1.0 / (1.0 + q * k + k * k)
    b0 = k * k * norm
    return np.array([b0, 2 * b0, 2 * (k * k - 1) * norm, (1 - q * k + k * k) * norm])


class EffectivenessEstimator:
    def __init__(self, model: M4Model, rate_hz: float = 250.0, config: EstimatorConfig = EstimatorConfig(),
                 posture: PostureTerms | None = None):
        self.model = model
        self.rate_hz = rate_hz
        self.config = config
        self._alpha_motor_tau = model.motor_time_constant_s
        self._spin_k = np.asarray(SPIN, dtype=float) * model.k_moment
        self._unc = np.array([config.tau_unc, config.inertia_unc, config.k_moment_unc])
        self._noise = np.array([config.gyro_noise_rad_s, config.accel_noise_m_s2, config.raw_noise_scale])
        self._kf = np.array([config.q_per_sqrt_s, config.p_max, config.eta_min, config.eta_max])
        self._coef = _butterworth(config.lpf_hz, rate_hz)
        self._c_rotor = rotor_drag_coeff(model)
        self._no_drag = np.zeros(6)
        self.eta = np.ones(4)
        self.P = np.eye(4) * config.p_init
        self.T_applied = np.zeros(4)
        self._R = np.diag(np.array([config.sigma_torque_Nm] * 3 + [config.sigma_force_N] * 3) ** 2)
        self.innovation = np.zeros(6)
        self.nis = 0.0
        self.updates = 0
        self.raw = None  # (y, Phi, R) of the newest sample, unfiltered
        # Mass properties and B about the centre of mass, shared with the mixer when given.
        self.posture = posture if posture is not None else PostureTerms(model)
        self._reset_signal()

    def _reset_signal(self) -> None:
        # One low-pass state over every filtered channel (y, Phi, J, dH, v: kernels.N_CH),
        # primed on the first sample after a reset (no start-up transient).
        self._z1 = np.zeros(kernels.N_CH)
        self._z2 = np.zeros(kernels.N_CH)
        self._primed = np.zeros(1, dtype=np.bool_)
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
        if self._prev is not None or self.raw is not None:  # else nothing to forget (the filters
            self._reset_signal()  # only move on a sample after one with a history)

    def propagate_motors(self, T_cmd: np.ndarray, dt_s: float, thrust_scale: float = 1.0) -> None:
        """Advance the rotor-lag model by dt with command T_cmd held (the plant's ZOH), each
        rotor bounded by its maximum at the battery's present voltage (thrust_scale of the
        rated one, m4.battery_thrust_scale): a rotor asked for more than the pack can give is
        saturated, not failed."""
        T_cmd = np.asarray(T_cmd, dtype=float)
        if not all_finite(T_cmd):
            T_cmd = np.nan_to_num(T_cmd, nan=0.0)
        t_max = self.model.limits.thrust_max_N * thrust_scale
        a = 1.0 - math.exp(-dt_s / self._alpha_motor_tau)
        # Four rotors: the same elementwise arithmetic in plain floats (numpy's per-call cost
        # was most of this function's).
        self.T_applied = np.array([min(Ta + a * (min(max(Tc, 0.0), t_max) - Ta), t_max)
                                   for Ta, Tc in zip(self.T_applied.tolist(), T_cmd.tolist())])

    def believed_thrust(self, eta=None) -> list[float]:
        """Each rotor's delivered thrust as believed: T_applied times eta (clipped to 0..1)."""
        eta = self.eta if eta is None else eta
        return [t * min(max(e, 0.0), 1.0) for t, e in zip(self.T_applied.tolist(), eta.tolist())]

    def _drag(self, term, v_air_B) -> np.ndarray:
        """The drag wrench (moment about the centre of mass, force; body axes) the model
        predicts at this posture and air-relative velocity, each rotor at its believed
        delivered thrust T_applied eta."""
        if v_air_B is None or not self.config.drag:
            return self._no_drag
        T = self.believed_thrust()
        v = v_air_B if isinstance(v_air_B, list) else np.asarray(v_air_B, float).tolist()
        return np.array(drag_wrench_B(v, term.rotor_n_B.tolist(), term.rotor_r_B.tolist(), T,
                                      term.mass.com_B.tolist(), self._c_rotor))

    def _sample_terms(self, accel_B, gyro_B, phi, psi, phi_rate, v_air_B=None):
        """Measured pieces at one sample: (f, w, Pi, H, B_c, T, diag I_c, m, drag wrench)."""
        term = self.posture.at(phi, psi)
        mp = term.mass
        Pi, H = np.empty(3), np.empty(3)
        kernels.sample_terms(mp.mass_kg, mp.com_B, mp.inertia_com_B, mp.point_mass_kg, mp.point_r_B,
                             mp.point_dr_dphi, mp.point_leg, gyro_B, phi_rate, Pi, H)
        return (accel_B, gyro_B, Pi, H, term.B_c, self.T_applied.copy(), mp.inertia_com_B.diagonal().copy(),
                mp.mass_kg, self._drag(term, v_air_B))

    def step(self, dt_s: float, accel_B: np.ndarray, gyro_B: np.ndarray, phi: np.ndarray, psi: np.ndarray,
             phi_rate: np.ndarray, v_air_B: np.ndarray | None = None) -> np.ndarray:
        """One IMU sample (after propagate_motors for the same instant); returns eta.
        v_air_B: the estimated air-relative velocity in body axes (None: no drag term).

        Per sample (midpoints of the differencing interval for every non-differenced term):
        y = [dH/dt + w x H + gamma w ; m (f + dPi/dt + w x Pi)] - drag wrench, Phi = B_c diag(T); model
        uncertainty as measurement noise (rotor lag J = B_c tau_unc tau dT/dt, inertia
        inertia_unc dH/dt, reaction moment k_moment_unc sum_i SPIN_i k T_i n_i); the raw
        sample (with IMU white noise) kept for the sudden-loss test; then everything through
        the same low-pass and a Kalman update of eta (kernels.residual_and_update)."""
        cur = self._sample_terms(np.asarray(accel_B, float), np.asarray(gyro_B, float),
                                 np.asarray(phi, float), np.asarray(psi, float), np.asarray(phi_rate, float),
                                 v_air_B)
        prev, self._prev = self._prev, cur
        if prev is None or dt_s <= 0:
            return self.eta.copy()
        y_raw, Phi_raw, R_raw = np.empty(6), np.empty((6, 4)), np.empty((6, 6))
        nis = kernels.residual_and_update(
            dt_s, cur[7], self.model.gamma_damping, cur[0], prev[0], cur[1], prev[1], cur[2], prev[2],
            cur[3], prev[3], cur[4], prev[4], cur[5], prev[5], cur[8], prev[8], cur[6], self._alpha_motor_tau, self._spin_k,
            self._unc, self._noise, self._kf, self._coef, self._z1, self._z2, self._primed, self._R,
            self.eta, self.P, y_raw, Phi_raw, R_raw, self.innovation)
        self.raw = (y_raw, Phi_raw, R_raw)
        if math.isfinite(nis):
            self.nis = nis
            self.updates += 1
        return self.eta.copy()
