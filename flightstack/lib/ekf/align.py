"""Ground alignment of the estimator (a mixin of Estimator): while the vehicle is still, the
mean specific force gives the tilt, the mean field the heading, the mean rate the gyro bias,
baro and GPS the position; the initial covariance carries how those errors are correlated."""
from __future__ import annotations

import math

import numpy as np

from flightstack.lib.ekf.filter import GRAVITY, IBA, IBG, IBH, IP, ITH, IV, N_STATES
from flightstack.lib.rotation import euler_to_quat, quat_to_dcm, wrap_pi
from flightstack.topics import SensorGps

ALIGN_TIME_US = 1_000_000


class GroundAlignment:
    def _align_reset(self, t_us: int) -> None:
        self._al_t0 = t_us
        self._al_n = 0
        self._al_acc = np.zeros(3)
        self._al_gyr = np.zeros(3)
        self._al_mag = np.zeros(3)
        self._al_nmag = 0
        self._al_baro = 0.0
        self._al_nbaro = 0
        self._al_gps: SensorGps | None = None

    def _realign(self) -> None:
        self.aligned = False
        self.gps_aiding = False
        self._align_reset(self.last_imu_us or 0)
        self._align_first_us = None

    def _align_imu(self, t, acc, gyr) -> None:
        if self._align_first_us is None:
            self._align_first_us = t
            self._align_reset(t)
        still = (abs(math.sqrt(acc[0] ** 2 + acc[1] ** 2 + acc[2] ** 2) - GRAVITY) < 1.5
                 and math.sqrt(gyr[0] ** 2 + gyr[1] ** 2 + gyr[2] ** 2) < 0.2)
        if not still:  # only a still vehicle aligns: the mean specific force is then -g
            self._align_reset(t)
            return
        self._al_n += 1
        self._al_acc += acc
        self._al_gyr += gyr
        if t - self._al_t0 >= ALIGN_TIME_US and self._al_n >= 50 and self._al_nmag > 0:
            self._align(t)
            self.ekf.w_B = [g - b for g, b in zip(gyr, self.ekf.bg)]

    def _align(self, t_us: int) -> None:
        """Tilt from the mean specific force, heading from the mean field, gyro bias from the
        mean rate; the initial covariance carries how those errors are correlated."""
        cfg = self.cfg
        f = self._al_acc / self._al_n
        roll = math.atan2(-f[1], -f[2])
        pitch = math.atan2(f[0], math.hypot(f[1], f[2]))
        q_tilt = euler_to_quat(roll, pitch, 0.0)
        k = np.zeros(2)  # heading error per tilt error (NED x, y), through the field's dip
        if self._al_nmag > 0:
            m_h = quat_to_dcm(q_tilt) @ (self._al_mag / self._al_nmag)
            yaw = wrap_pi(self._decl - math.atan2(m_h[1], m_h[0]))
            h = max(math.hypot(m_h[0], m_h[1]), 0.02)
            yaw_sd = cfg.mag_noise / h / math.sqrt(self._al_nmag) + math.radians(0.05)
            c, s_ = math.cos(yaw), math.sin(yaw)
            m_N = np.array([c * m_h[0] - s_ * m_h[1], s_ * m_h[0] + c * m_h[1], m_h[2]])
            k = np.array([m_N[0] * m_N[2], m_N[1] * m_N[2]]) / h ** 2
        else:
            yaw, yaw_sd = 0.0, math.pi
        q = euler_to_quat(roll, pitch, yaw)
        R = quat_to_dcm(q)
        bg = np.clip(self._al_gyr / self._al_n, -0.2, 0.2)
        P = np.zeros(N_STATES)
        gps = self._al_gps
        p = np.zeros(3)
        if self._al_nbaro:
            p[2] = -(self._al_baro / self._al_nbaro - self.projection.ref_alt_m)
        P[IP:IP + 3] = (100.0 ** 2, 100.0 ** 2, (3 * cfg.baro_noise) ** 2 + 0.25)
        if gps is not None:
            p = np.array(self.projection.to_ned(gps.lat_deg, gps.lon_deg, gps.alt_m))
            eph, epv = self._gps_noise(gps)
            P[IP:IP + 3] = (eph ** 2, eph ** 2, epv ** 2)
            self.gps_aiding = True
        bh = 0.0
        if self._al_nbaro:
            bh = self._al_baro / self._al_nbaro - self.projection.ref_alt_m + p[2]
        P[IV:IV + 3] = 0.1 ** 2
        gb_sd = max(cfg.gyr_noise / math.sqrt(self._al_n), 1e-4)
        P[IBG:IBG + 3] = gb_sd ** 2
        P[IBH] = (3 * cfg.baro_noise) ** 2 + 1.0
        self.ekf.initialise(t_us, p, np.zeros(3), q, bg, np.zeros(3), bh, P)
        # Attitude and accel bias errors from independent sources s = [db_a (3), levelling
        # noise (2), heading noise (1)]: a body accel bias tilts the levelled attitude by
        # b/g, and the heading from the field inherits tilt errors through the dip.
        tilt_sd = math.radians(0.05)
        J = np.zeros((6, 6))
        J[3:6, 0:3] = np.eye(3)  # db_a
        J[0:2, 0:3] = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]) @ R / GRAVITY
        J[0:2, 3:5] = np.eye(2)
        J[2, :] = k @ J[0:2, :]
        J[2, 5] = 1.0
        Ps = np.diag([cfg.abias_init ** 2] * 3 + [tilt_sd ** 2] * 2 + [yaw_sd ** 2])
        idx = [ITH, ITH + 1, ITH + 2, IBA, IBA + 1, IBA + 2]
        self.ekf.kf.P[np.ix_(idx, idx)] = J @ Ps @ J.T
        self.aligned = True
        self.aligned_us = t_us
        self.converged_since_us = None
        self._pos_ok = self._vel_ok = False
        if gps is not None:
            self.last_gps_hpos_fused_us = self.last_gps_vel_fused_us = gps.timestamp_sample_us
