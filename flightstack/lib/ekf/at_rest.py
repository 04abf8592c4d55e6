"""Vehicle at rest (as PX4 ekf2's vehicle_at_rest) and what the estimator fuses then.

At rest = the land detector says landed (a flight-software topic, never truth) and the IMU
has shown no motion for REST_US: every sample's bias-corrected rate under MOVING_GYRO and
its specific force within MOVING_ACCEL of gravity. A touchdown bounce, a vehicle rocking on
its legs or rotors spinning down restart the wait; leaving "landed" ends it at once.

While at rest, every ZVU_PERIOD_US:
* zero velocity is fused (each NED axis, observation noise M4_EKF_ZVU_NOISE), so the
  estimate stops integrating accelerometer noise and bias and GPS positions average in;
* if no GPS position has been fused for HOLD_AFTER_US (GPS lost or refused), the position
  where the vehicle came to rest is fused too (PX4's "fake position" on the ground): the
  estimate stays put and its horizontal covariance stays bounded.
"""
from __future__ import annotations

import math

import numpy as np

from flightstack.lib.ekf.filter import GRAVITY, IP, IV, N_STATES, InertialEkf

MOVING_GYRO = 0.2  # rad/s
MOVING_ACCEL = 1.0  # m/s^2 of specific force off gravity
REST_US = 1_000_000
ZVU_PERIOD_US = 200_000  # 5 Hz, as ekf2
HOLD_AFTER_US = 1_000_000
HOLD_NOISE = 0.5  # m, as ekf2's on-ground fake position

_H = [np.eye(N_STATES)[k] for k in range(N_STATES)]


class AtRest:
    def __init__(self) -> None:
        self.landed = False  # until the land detector says otherwise
        self.at_rest = False
        self.zvu_fused = 0  # zero-velocity updates, for the log and the tests
        self.hold_fused = 0
        self._still_since_us: int | None = None
        self._last_fuse_us: int | None = None
        self._hold_N: tuple[float, float] | None = None

    def on_land(self, landed: bool) -> None:
        self.landed = bool(landed)
        if not self.landed:
            self._stop()

    def forget_hold(self) -> None:
        """The position was reset: hold the new one."""
        self._hold_N = None

    def _stop(self) -> None:
        self.at_rest = False
        self._still_since_us = None
        self._hold_N = None

    def on_imu(self, t_us: int, accel_B, w_B) -> bool:
        """One IMU sample (specific force as measured, bias-corrected rate); returns at_rest."""
        ax, ay, az = accel_B
        wx, wy, wz = w_B
        moving = (wx * wx + wy * wy + wz * wz > MOVING_GYRO * MOVING_GYRO
                  or abs(math.sqrt(ax * ax + ay * ay + az * az) - GRAVITY) > MOVING_ACCEL)
        if moving or not self.landed:
            self._stop()
            return False
        if self._still_since_us is None:
            self._still_since_us = t_us
        self.at_rest = t_us - self._still_since_us >= REST_US
        return self.at_rest

    def fuse(self, ekf: InertialEkf, t_us: int, zvu_var: float, hold: bool) -> None:
        """Zero velocity (and the rest position when `hold`), at most every ZVU_PERIOD_US.
        Not gated: the vehicle is known to be still, a wrong velocity is what is corrected."""
        if not self.at_rest or (self._last_fuse_us is not None and t_us - self._last_fuse_us < ZVU_PERIOD_US):
            return
        self._last_fuse_us = t_us
        if self._hold_N is None:
            self._hold_N = (ekf.p[0], ekf.p[1])
        for k in range(3):
            ekf.fuse_scalar(t_us, -ekf.v[k], _H[IV + k], zvu_var, math.inf)
        self.zvu_fused += 1
        if hold:
            for k in range(2):
                ekf.fuse_scalar(t_us, self._hold_N[k] - ekf.p[k], _H[IP + k], HOLD_NOISE ** 2, math.inf)
            self.hold_fused += 1
