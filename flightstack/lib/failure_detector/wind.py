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

from dataclasses import dataclass

import numpy as np

from flightstack.lib.failure_detector import kernels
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
        self.nis = 0.0
        self.reset()

    def reset(self) -> None:
        self.w_N = np.zeros(2)
        self.P = np.eye(2) * self.config.std_init_m_s ** 2

    def air_velocity_N(self, v_N) -> list[float]:
        """v_N - w (three components, the wind horizontal)."""
        w0, w1 = self.w_N.tolist()
        return [float(v_N[0]) - w0, float(v_N[1]) - w1, float(v_N[2])]

    def step(self, dt_s: float, y_raw: np.ndarray, Phi_raw: np.ndarray, R_raw: np.ndarray, eta: np.ndarray,
             P_eta: np.ndarray, q_NB: np.ndarray, v_air_B, T_believed: np.ndarray, n_B: np.ndarray) -> None:
        """One sample: y_raw / Phi_raw / R_raw the detector's raw residual terms (moment; force,
        drag at v_air_B taken out), eta / P_eta its effectiveness estimate before the sample."""
        c = self.config
        nis = kernels.wind_update(dt_s, y_raw, Phi_raw, R_raw, eta, P_eta, c.sigma_force_N,
                                  np.asarray(q_NB, dtype=float), np.asarray(v_air_B, dtype=float), T_believed, n_B,
                                  self._cda, self._rho, self._c_rotor, c.q_m_s_per_sqrt_s, c.max_m_s, self.w_N, self.P)
        if nis == nis:
            self.nis = nis
