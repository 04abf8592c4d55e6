"""The estimator around the EKF: sample checks, ground alignment, fusion logic, health.

    est = Estimator(EstimatorConfig(), LocalProjection())
    state, status = est.step(now_us, samples)   # samples: Sensor*/JointEncoders/VehicleLandDetected

`process(samples)` runs the filter only (the benchmarked part); `outputs(now_us)` builds the
topics. `state` is None until ground alignment is done. Samples are handled in sample-time
order; a measurement is fused against the buffered state at its sample time.
"""
from __future__ import annotations

import math

import numpy as np

from flightstack.lib.ekf.align import GroundAlignment
from flightstack.lib.ekf.at_rest import HOLD_AFTER_US, AtRest
from flightstack.lib.ekf.config import EstimatorConfig
from flightstack.lib.ekf.filter import IBA, IBH, IP, ITH, IV, N_STATES, InertialEkf
from flightstack.lib.ekf.states import estimator_states
from flightstack.lib.geo import LocalProjection
from flightstack.lib.rotation import wrap_pi
from flightstack.topics import (EstimatorStates, EstimatorStatus, JointEncoders, SensorBaro, SensorGps,
                                SensorImu, SensorMag, VehicleLandDetected, VehicleState)


# Plausibility limits: a sample outside them is treated like a non-finite one.
ACCEL_MAX = 300.0  # m/s^2 (about 30 g)
GYRO_MAX = 40.0  # rad/s (about 2300 deg/s)
MAG_MAX = 4.0  # gauss
GPS_TIMEOUT_US = 1_000_000
IMU_TIMEOUT_US = 100_000
CONVERGE_HOLD_US = 1_000_000
TILT_STD_MAX = math.radians(3.0)
YAW_STD_MAX = math.radians(5.0)
TEST_RATIO_TAU_S = 1.0
TEST_RATIO_CONVERGED = 0.5


class Estimator(GroundAlignment):
    def __init__(self, config: EstimatorConfig = EstimatorConfig(), projection: LocalProjection = LocalProjection()):
        self.projection = projection
        self.ekf = InertialEkf(config.noise())
        self.configure(config)
        self.aligned = False
        self._align_reset(0)
        self._align_first_us = None
        self.gps_aiding = False
        self.last_gps_sample_us = -10**18
        self.last_gps_hpos_fused_us = -10**18
        self.last_gps_vel_fused_us = -10**18
        self.gps_fix = 0
        self.aligned_us = 0
        self.converged_since_us = None
        self._pos_ok = self._vel_ok = False
        self.joints: JointEncoders | None = None
        self.rest = AtRest()
        self.last_imu_us = None
        self.last_clip_us = -10**18  # IMU sample time of the last clipped accelerometer sample
        self.counts = {"nonfinite": 0, "stale": 0, "gps_pos": 0, "gps_hgt": 0, "gps_vel": 0,
                       "baro": 0, "mag": 0, "gps_quality": 0}
        self.resets = {"gps_pos": 0, "gps_vel": 0}
        self.ratio = {"pos": 0.0, "vel": 0.0, "hgt": 0.0, "mag": 0.0}
        self.ratio_lp = {"pos": 0.0, "vel": 0.0, "hgt": 0.0, "mag": 0.0}
        self._lp_t = {}

    def configure(self, config: EstimatorConfig) -> None:
        self.cfg = config
        self.ekf.set_noise(config.noise())
        self._decl = math.radians(config.mag_decl_deg)
        self._H_gps = np.zeros((6, N_STATES))
        for i in range(3):
            self._H_gps[i, IP + i] = 1.0
            self._H_gps[3 + i, IV + i] = 1.0
        self._r_baro = config.baro_noise ** 2
        self._H_mag = np.zeros(N_STATES)

    # ---- public ------------------------------------------------------------------------------
    @property
    def rejected_count(self) -> int:
        return sum(v for k, v in self.counts.items() if k != "gps_quality")

    def step(self, now_us: int, samples) -> tuple[VehicleState | None, EstimatorStatus]:
        self.process(samples)
        return self.outputs(now_us)

    def process(self, samples) -> None:
        for s in sorted(samples, key=_order):
            t = type(s)
            if t is SensorImu:
                self._on_imu(s)
            elif t is SensorGps:
                self._on_gps(s)
            elif t is SensorBaro:
                self._on_baro(s)
            elif t is SensorMag:
                self._on_mag(s)
            elif t is JointEncoders:
                self._on_joints(s)
            elif t is VehicleLandDetected:
                self.rest.on_land(s.landed)

    # ---- IMU ---------------------------------------------------------------------------------
    def _on_imu(self, s: SensorImu) -> None:
        a, w = s.accel_B, s.gyro_B
        ax, ay, az = float(a[0]), float(a[1]), float(a[2])
        wx, wy, wz = float(w[0]), float(w[1]), float(w[2])
        # NaN fails every comparison, so "not (x < max)" rejects it with the implausible ones
        if not (ax * ax + ay * ay + az * az < ACCEL_MAX * ACCEL_MAX
                and wx * wx + wy * wy + wz * wz < GYRO_MAX * GYRO_MAX):
            self.counts["nonfinite"] += 1
            return
        t = s.timestamp_sample_us
        if self.last_imu_us is not None and t <= self.last_imu_us:
            self.counts["stale"] += 1
            return
        self.last_imu_us = t
        if not self.aligned:
            self._align_imu(t, (ax, ay, az), (wx, wy, wz))
            return
        ekf = self.ekf
        ekf.predict(t, (ax, ay, az), (wx, wy, wz), s.accel_clipping)
        if s.accel_clipping:
            self.last_clip_us = t
        if not math.isfinite(sum(ekf.p) + sum(ekf.v) + sum(ekf.q)):
            # cannot happen from checked input; if it ever does, never publish it: start over
            self.counts["nonfinite"] += 1
            self._realign()
            return
        if self.rest.on_imu(t, (ax, ay, az), ekf.w_B):
            no_gps_pos = not self.gps_aiding or t - self.last_gps_hpos_fused_us > HOLD_AFTER_US
            self.rest.fuse(ekf, t, self.cfg.zvu_noise ** 2, hold=no_gps_pos)

    # ---- GPS ---------------------------------------------------------------------------------
    def _gps_noise(self, g: SensorGps) -> tuple[float, float]:
        cfg = self.cfg
        return max(g.eph_m, cfg.gps_p_noise), max(g.epv_m, 1.5 * cfg.gps_p_noise)

    def _on_gps(self, g: SensorGps) -> None:
        if not math.isfinite(g.lat_deg + g.lon_deg + g.alt_m + g.eph_m + g.epv_m + sum(g.v_N.tolist())):
            self.counts["nonfinite"] += 1
            return
        self.gps_fix = int(g.fix_type)
        self.last_gps_sample_us = g.timestamp_sample_us
        cfg = self.cfg
        if (g.fix_type < 3 or g.satellites < cfg.req_nsats or g.eph_m > cfg.req_eph
                or g.epv_m > cfg.req_epv):
            self.counts["gps_quality"] += 1
            return
        ts = g.timestamp_sample_us - int(cfg.gps_delay_ms * 1000)
        if not self.aligned:
            self._al_gps = g
            return
        ekf = self.ekf
        z_p = np.array(self.projection.to_ned(g.lat_deg, g.lon_deg, g.alt_m))
        z_v = np.asarray(g.v_N, float)
        eph, epv = self._gps_noise(g)
        st = ekf.state_at(ts)
        if st is None:
            self.counts["stale"] += 1
            return
        p_s, v_s, _ = st
        if ts < self.last_clip_us:
            # taken before a clipping: it knows nothing of the velocity change lost there, and
            # fused with today's covariance it would cancel the uncertainty the clipping added
            return
        if not self.gps_aiding:  # first GPS (or after a realign without one): jump to it
            ekf.reset_position(z_p + (np.array(ekf.p) - p_s), eph ** 2, idx=(0, 1))
            ekf.reset_velocity(z_v + (np.array(ekf.v) - v_s), cfg.gps_v_noise ** 2 * np.ones(3))
            self.gps_aiding = True
            self.last_gps_hpos_fused_us = self.last_gps_vel_fused_us = ts
            return
        y = np.concatenate((z_p - p_s, z_v - v_s))
        rv = cfg.gps_v_noise ** 2
        Rd = [eph * eph, eph * eph, epv * epv, rv, rv, rv]
        yl, d = y.tolist(), ekf.P.diagonal().tolist()  # position and velocity lead the state
        r = [yl[i] * yl[i] / (d[i] + Rd[i]) for i in range(6)]
        gp, gv = cfg.gps_p_gate ** 2, cfg.gps_v_gate ** 2
        r_pos, r_hgt, r_vel = max(r[0], r[1]) / gp, r[2] / gp, max(r[3], r[4], r[5]) / gv
        self._set_ratio("pos", r_pos, ts)
        self._set_ratio("vel", r_vel, ts)
        ok_pos, ok_hgt, ok_vel = r_pos <= 1.0, r_hgt <= 1.0, r_vel <= 1.0
        if ok_pos:
            self.last_gps_hpos_fused_us = ts
        else:
            self.counts["gps_pos"] += 1
        if not ok_hgt:
            self.counts["gps_hgt"] += 1
        if ok_vel:
            self.last_gps_vel_fused_us = ts
        else:
            self.counts["gps_vel"] += 1
        if ok_pos and ok_hgt and ok_vel:
            ekf.fuse(ts, y, self._H_gps, np.diag(Rd), gate=None)
        else:
            rows = [0, 1] * ok_pos + [2] * ok_hgt + [3, 4, 5] * ok_vel
            if rows:
                ekf.fuse(ts, y[rows], self._H_gps[rows], np.diag([Rd[i] for i in rows]), gate=None)
        # consistently refused while fresh: the filter is wrong, not the GPS (PX4 does the same)
        reset_us = cfg.gps_reset_s * 1e6
        if not ok_pos and ts - self.last_gps_hpos_fused_us > reset_us:
            ekf.reset_position(z_p + (np.array(ekf.p) - p_s), eph ** 2, idx=(0, 1))
            self.rest.forget_hold()
            self.resets["gps_pos"] += 1
            self.last_gps_hpos_fused_us = ts
        if not ok_vel and ts - self.last_gps_vel_fused_us > reset_us:
            ekf.reset_velocity(z_v + (np.array(ekf.v) - v_s), rv * np.ones(3))
            self.resets["gps_vel"] += 1
            self.last_gps_vel_fused_us = ts

    # ---- baro --------------------------------------------------------------------------------
    def _on_baro(self, b: SensorBaro) -> None:
        if not _finite(b.alt_m):
            self.counts["nonfinite"] += 1
            return
        if not self.aligned:
            self._al_baro += b.alt_m
            self._al_nbaro += 1
            return
        ts = b.timestamp_sample_us - int(self.cfg.baro_delay_ms * 1000)
        st = self.ekf.state_at(ts)
        if st is None:
            self.counts["stale"] += 1
            return
        h = b.alt_m - self.projection.ref_alt_m
        y = h - (-float(st[0][2]) + self.ekf.bh)
        ok, ratio = self.ekf.fuse_scalar(ts, y, _H_BARO, self._r_baro, self.cfg.baro_gate)
        self._set_ratio("hgt", ratio, ts)
        if not ok:
            self.counts["baro"] += 1

    # ---- magnetometer (heading only) ---------------------------------------------------------
    def _on_mag(self, m: SensorMag) -> None:
        mb = m.mag_B
        mx, my, mz = mb.tolist()
        if not mx * mx + my * my + mz * mz < MAG_MAX * MAG_MAX:  # also refuses NaN
            self.counts["nonfinite"] += 1
            return
        if not self.aligned:
            self._al_mag += mb
            self._al_nmag += 1
            return
        ts = m.timestamp_sample_us - int(self.cfg.mag_delay_ms * 1000)
        if ts >= self.ekf.t_us:
            q = self.ekf.q
        else:
            st = self.ekf.state_at(ts)
            if st is None:
                self.counts["stale"] += 1
                return
            q = st[2].tolist()
        m_N = _rotate(q, mb.tolist())
        h = math.hypot(m_N[0], m_N[1])
        if h < 0.02:  # no horizontal field: no heading
            return
        y = wrap_pi(self._decl - math.atan2(m_N[1], m_N[0]))
        # y is the azimuth error of the field seen through the estimated attitude; with the
        # NED attitude error it depends on tilt too, by the field's dip (tan I ~ 2 here). H
        # says so, but the update is heading-only: tilt gets no correction from the field,
        # and neither does the accelerometer bias. The field sees heading plus dip-scaled
        # tilt and cannot tell them apart; the bias is, in level flight, the same error as a
        # tilt (g x tilt = -R b_a), so a bias moved by the field would carry heading errors
        # into the attitude (measured: airborne tilt error 0.37 -> 0.23 deg, stage 2).
        h2 = h * h
        Hm = self._H_mag
        Hm[ITH:ITH + 3] = (-m_N[0] * m_N[2] / h2, -m_N[1] * m_N[2] / h2, 1.0)
        ok, ratio = self.ekf.fuse_scalar(ts, y, Hm, (self.cfg.mag_noise / h) ** 2, self.cfg.hdg_gate,
                                         frozen=_MAG_FROZEN)
        self._set_ratio("mag", ratio, ts)
        if not ok:
            self.counts["mag"] += 1

    def _on_joints(self, j: JointEncoders) -> None:
        if not math.isfinite(sum(j.phi.tolist()) + sum(j.psi.tolist()) + sum(j.phi_rate.tolist())
                             + sum(j.psi_rate.tolist())):
            self.counts["nonfinite"] += 1
            return
        self.joints = j

    def _set_ratio(self, key: str, r: float, t_us: int) -> None:
        self.ratio[key] = r
        dt = (t_us - self._lp_t.get(key, t_us)) * 1e-6
        self._lp_t[key] = t_us
        a = min(1.0, max(0.0, dt) / TEST_RATIO_TAU_S)
        self.ratio_lp[key] += a * (min(r, 10.0) - self.ratio_lp[key])

    # ---- outputs -----------------------------------------------------------------------------
    def states(self, now_us: int) -> EstimatorStates | None:
        """The filter's states and variances (PX4 estimator_states); None before alignment."""
        if not self.aligned:
            return None
        return estimator_states(self.ekf, now_us, not self.rest.landed, self.rest.at_rest, self.rest.zvu_fused)

    def stds(self) -> tuple[float, float, float, float, float]:
        """(horizontal position, vertical position, velocity, tilt, yaw) 1-sigma."""
        P = self.ekf.P
        return (math.sqrt(P[0, 0] + P[1, 1]), math.sqrt(P[2, 2]),
                math.sqrt(P[3, 3] + P[4, 4] + P[5, 5]), math.sqrt(P[6, 6] + P[7, 7]), math.sqrt(P[8, 8]))

    def outputs(self, now_us: int) -> tuple[VehicleState | None, EstimatorStatus]:
        cfg = self.cfg
        fix = self.gps_fix if now_us - self.last_gps_sample_us < GPS_TIMEOUT_US else 0
        if not self.aligned:
            return None, EstimatorStatus(timestamp_us=now_us, rejected_count=self.rejected_count, gps_fix=fix)
        ekf = self.ekf
        eph, epv, evh, tilt_sd, yaw_sd = self.stds()
        imu_ok = now_us - ekf.t_us <= IMU_TIMEOUT_US  # no IMU: nothing is propagated any more
        att_ok = imu_ok and tilt_sd < TILT_STD_MAX
        # validity with hysteresis: lost above the threshold, back below 80 % of it
        self._vel_ok = imu_ok and self.gps_aiding and evh < cfg.evh_max * (1.0 if self._vel_ok else 0.8)
        self._pos_ok = imu_ok and self.gps_aiding and eph < cfg.eph_max * (1.0 if self._pos_ok else 0.8)
        vel_ok, pos_ok = self._vel_ok, self._pos_ok
        hgt_ok = imu_ok and epv < cfg.epv_max
        # Converged (for the arming checks): every estimate valid, heading known and the
        # filtered innovation test ratios low, for CONVERGE_HOLD_US. It then latches until
        # the filter is re-initialised or the attitude is lost: a transient (a GPS outlier, an
        # outage) shows in the validity flags and test ratios, not as "not converged".
        if self.converged_since_us == -1:
            converged = att_ok
        else:
            healthy = (att_ok and vel_ok and pos_ok and hgt_ok and yaw_sd < YAW_STD_MAX
                       and max(self.ratio_lp.values()) < TEST_RATIO_CONVERGED)
            if not healthy:
                self.converged_since_us = None
            elif self.converged_since_us is None:
                self.converged_since_us = now_us
            converged = healthy and now_us - self.converged_since_us >= CONVERGE_HOLD_US
            if converged:
                self.converged_since_us = -1  # latched
        j = self.joints
        z4 = np.zeros(4)
        state = VehicleState(
            timestamp_us=now_us, timestamp_sample_us=ekf.t_us,
            p_N=np.array(ekf.p), v_N=np.array(ekf.v), q_NB=np.array(ekf.q),
            w_B=np.array(ekf.w_B), a_N=np.array(ekf.a_N),
            phi=j.phi.copy() if j else z4, psi=j.psi.copy() if j else z4,
            phi_rate=j.phi_rate.copy() if j else z4, psi_rate=j.psi_rate.copy() if j else z4,
            attitude_valid=att_ok, velocity_valid=vel_ok, position_valid=pos_ok)
        status = EstimatorStatus(
            timestamp_us=now_us, converged=converged, attitude_valid=att_ok, velocity_valid=vel_ok,
            position_valid=pos_ok, height_valid=hgt_ok, pos_horiz_std_m=eph, pos_vert_std_m=epv,
            vel_std_m_s=evh, vel_test_ratio=self.ratio["vel"], pos_test_ratio=self.ratio["pos"],
            hgt_test_ratio=self.ratio["hgt"], mag_test_ratio=self.ratio["mag"],
            gyro_bias_B=np.array(ekf.bg), accel_bias_B=np.array(ekf.ba),
            rejected_count=self.rejected_count, gps_fix=fix)
        return state, status


_MAG_FROZEN = np.r_[ITH:ITH + 2, IBA:IBA + 3]  # tilt and accelerometer bias
_H_BARO = np.zeros(N_STATES)  # baro height = -p_z + offset
_H_BARO[IP + 2], _H_BARO[IBH] = -1.0, 1.0


def _order(s) -> tuple[int, int]:
    # IMU first at equal sample times, so a measurement sees the state at its own time
    t = type(s)
    return (s.timestamp_us if t is VehicleLandDetected else s.timestamp_sample_us, 0 if t is SensorImu else 1)


def _rotate(q, v) -> tuple[float, float, float]:
    """R(q) v for a unit quaternion, in plain floats (faster than numpy for one vector)."""
    w, x, y, z = q
    vx, vy, vz = v
    # t = 2 q_vec x v;  v' = v + w t + q_vec x t
    tx, ty, tz = 2 * (y * vz - z * vy), 2 * (z * vx - x * vz), 2 * (x * vy - y * vx)
    return (vx + w * tx + y * tz - z * ty, vy + w * ty + z * tx - x * tz, vz + w * tz + x * ty - y * tx)


def _finite(*xs: float) -> bool:
    return all(math.isfinite(x) for x in xs)
