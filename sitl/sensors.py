"""Sensor models: truth in, noisy / biased / delayed flightstack.topics samples out.

Each sensor samples the ground truth at its own rate (first sample at t = 0), adds white
noise (std per sample), a bias that performs a random walk (std growth per sqrt(s)), and
delivers the sample `latency` later: `timestamp_sample_us` is the true sample time,
`timestamp_us` the delivery time. The IMU sits at the base link origin (the plant's
reference point), so it measures that point's acceleration. Like a real IMU (which samples
at kHz behind an anti-alias filter and hands out delta velocities and angles), it reports
the mean specific force and rate over its sample interval, integrated from every truth it
is given, each clipped to the sensor's range: a 1 ms touchdown spike then counts for its
true velocity change instead of being held for a whole IMU period or missed. All randomness comes from the
Generator passed in and is drawn in a fixed order, so one seed gives identical samples.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from flightstack.lib.geo import LocalProjection
from flightstack.topics import GroundTruth, JointEncoders, SensorBaro, SensorGps, SensorImu, SensorMag
from sitl.topic_build import frozen_builder

_new_imu = frozen_builder(SensorImu)  # 250 Hz each: skip the dataclass __init__
_new_encoders = frozen_builder(JointEncoders)

SENSORS = ("imu", "gps", "baro", "mag", "encoders")
FAILABLE = ("gyro", "accel", "imu", "gps", "baro", "mag", "encoders")


@dataclass(frozen=True)
class SensorConfig:
    """Rates (Hz), white-noise std per sample, bias (initial std and random walk per
    sqrt(s)), latency (s). `scale` multiplies every noise, bias and drift term (0 = ideal)."""

    scale: float = 1.0
    g: float = 9.81
    # IMU
    imu_rate_hz: float = 250.0
    imu_latency_s: float = 0.0
    gyro_noise_rad_s: float = 0.003
    gyro_bias_init_rad_s: float = 0.002
    gyro_bias_rw_rad_s: float = 1e-5
    accel_noise_m_s2: float = 0.03
    accel_bias_init_m_s2: float = 0.02
    accel_bias_rw_m_s2: float = 1e-4
    accel_range_m_s2: float = 156.9  # +-16 g
    gyro_range_rad_s: float = 34.9  # +-2000 deg/s
    # GPS
    gps_rate_hz: float = 10.0
    gps_latency_s: float = 0.1
    gps_pos_noise_h_m: float = 0.05
    gps_pos_noise_v_m: float = 0.08
    gps_vel_noise_m_s: float = 0.03
    gps_satellites: int = 12
    # Barometer
    baro_rate_hz: float = 50.0
    baro_latency_s: float = 0.0
    baro_noise_m: float = 0.05
    baro_bias_init_m: float = 0.1
    baro_drift_rw_m: float = 0.005
    # Magnetometer (Zurich-like field, NED, gauss)
    mag_rate_hz: float = 50.0
    mag_latency_s: float = 0.0
    mag_noise_gauss: float = 0.002
    mag_field_N: tuple[float, float, float] = (0.21, 0.015, 0.43)
    # Joint encoders
    encoder_rate_hz: float = 250.0
    encoder_latency_s: float = 0.0
    encoder_noise_rad: float = 0.0005
    encoder_rate_noise_rad_s: float = 0.01

    def rate_hz(self, sensor: str) -> float:
        return getattr(self, f"{sensor}_rate_hz" if sensor != "encoders" else "encoder_rate_hz")

    def latency_s(self, sensor: str) -> float:
        return getattr(self, f"{sensor}_latency_s" if sensor != "encoders" else "encoder_latency_s")


def pressure_pa(alt_m: float) -> float:
    """ISA troposphere, as PX4's baro simulation."""
    return 101325.0 * (1.0 - 2.25577e-5 * alt_m) ** 5.25588


class SensorSuite:
    def __init__(self, config: SensorConfig | None = None, rng: np.random.Generator | None = None,
                 projection: LocalProjection | None = None):
        self.config = c = config or SensorConfig()
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.projection = projection or LocalProjection()
        s = c.scale
        self._period_us = {n: int(round(1e6 / c.rate_hz(n))) for n in SENSORS}
        self._latency_us = {n: int(round(1e6 * c.latency_s(n))) for n in SENSORS}
        self._next_us = {n: 0 for n in SENSORS}
        self._last_us = {n: None for n in SENSORS}  # for the bias random walk
        self._pending: deque = deque()  # (deliver_us, seq, message), in delivery order
        self._seq = 0
        self.failed: set[str] = set()
        self._gps_outlier: np.ndarray | None = None
        r = self.rng
        # Biases as float lists: the IMU's 250 Hz path is plain-float arithmetic.
        self._gyro_bias = (r.standard_normal(3) * c.gyro_bias_init_rad_s * s).tolist()
        self._accel_bias = (r.standard_normal(3) * c.accel_bias_init_m_s2 * s).tolist()
        self.baro_bias_m = float(r.standard_normal()) * c.baro_bias_init_m * s
        self._mag_N = np.asarray(c.mag_field_N, dtype=float)
        self._g_N = np.array([0.0, 0.0, c.g])
        self._next_due = 0
        self._imu_sum = [0.0] * 6  # integral of clipped specific force and rate since the last IMU sample
        self._imu_sum_s = 0.0
        self._imu_clip = 0
        self._imu_last_us: int | None = None
        self._g, self._accel_range, self._gyro_range = c.g, c.accel_range_m_s2, c.gyro_range_rad_s
        # Noise std vectors: IMU [accel white, gyro white, gyro walk, accel walk] (walk per
        # sqrt(s)); encoders [angles, rates].
        self._imu_sigma = s * np.array([c.accel_noise_m_s2] * 3 + [c.gyro_noise_rad_s] * 3
                                       + [c.gyro_bias_rw_rad_s] * 3 + [c.accel_bias_rw_m_s2] * 3)
        self._enc_sigma = s * np.array([c.encoder_noise_rad] * 8 + [c.encoder_rate_noise_rad_s] * 8)

    @property
    def gyro_bias_B(self) -> np.ndarray:
        """The gyro's true bias now, rad/s (a copy)."""
        return np.array(self._gyro_bias)

    @property
    def accel_bias_B(self) -> np.ndarray:
        """The accelerometer's true bias now, m/s^2 (a copy)."""
        return np.array(self._accel_bias)

    # ---- failures -----------------------------------------------------------------------
    def set_failed(self, sensor: str, failed: bool = True) -> None:
        """Turn a sensor off (no samples) or back on. gyro/accel/imu all stop SensorImu."""
        if sensor not in FAILABLE:
            raise ValueError(f"unknown sensor {sensor!r}; one of {FAILABLE}")
        if failed:
            self.failed.add(sensor)
        else:
            self.failed.discard(sensor)

    def inject_gps_outlier(self, offset_m) -> None:
        """Offset the next GPS position sample by offset_m (scalar: north; or an NED 3-vector)."""
        off = np.asarray(offset_m, dtype=float)
        self._gps_outlier = np.array([float(off), 0.0, 0.0]) if off.ndim == 0 else off.reshape(3).copy()

    def _off(self, sensor: str) -> bool:
        f = self.failed
        if sensor == "imu":
            return bool(f) and ("imu" in f or "gyro" in f or "accel" in f)
        return sensor in f

    # ---- sampling -----------------------------------------------------------------------
    def sample(self, now_us: int, truth: GroundTruth) -> list:
        """The samples delivered at now_us (taken from `truth`, the state at now_us; the
        IMU integrates every truth it is given between its samples)."""
        self._integrate_imu(now_us, truth)
        if now_us < self._next_due:
            return []
        nxt, failed = self._next_us, self.failed
        for name in SENSORS:
            if now_us >= nxt[name]:
                if not failed or not self._off(name):
                    msg = self._measure(name, now_us, truth)
                    self._pending.append((now_us + self._latency_us[name], self._seq, msg))
                    self._seq += 1
                elif name == "imu":
                    self._imu_sum, self._imu_sum_s, self._imu_clip = [0.0] * 6, 0.0, 0
                nxt[name] += self._period_us[name]
                if nxt[name] <= now_us:
                    nxt[name] = now_us + self._period_us[name]
        out = []
        pend = self._pending
        if pend:
            ready = [item for item in pend if item[0] <= now_us]
            if ready:
                if len(ready) == len(pend):
                    pend.clear()
                else:
                    self._pending = pend = deque(item for item in pend if item[0] > now_us)
                ready.sort()  # by (delivery, seq): seq is unique, so messages are never compared
                out = [_with_delivery(m, t) for t, _, m in ready]
        due = min(nxt.values())
        if pend:
            due = min(due, min(pend)[0])
        self._next_due = due
        return out

    def _integrate_imu(self, now_us: int, t: GroundTruth) -> None:
        """Add the interval since the previous truth: t.a_N and t.w_B hold over it (the
        plant's a_N is its step's mean acceleration). Runs at the plant rate: plain floats."""
        last = self._imu_last_us
        self._imu_last_us = now_us
        if last is None or now_us <= last:
            return
        dt = (now_us - last) * 1e-6
        ax, ay, az = t.a_N.tolist()
        fx, fy, fz = _rotate_inv(t.q_NB.tolist(), (ax, ay, az - self._g))
        wx, wy, wz = t.w_B.tolist()
        fr, wr = self._accel_range, self._gyro_range
        if not (-fr <= fx <= fr and -fr <= fy <= fr and -fr <= fz <= fr):
            for i, x in enumerate((fx, fy, fz)):
                if not -fr <= x <= fr:
                    self._imu_clip |= 1 << i
            fx, fy, fz = (min(fr, max(-fr, x)) for x in (fx, fy, fz))
        if not (-wr <= wx <= wr and -wr <= wy <= wr and -wr <= wz <= wr):
            wx, wy, wz = (min(wr, max(-wr, x)) for x in (wx, wy, wz))
        acc = self._imu_sum
        acc[0] += fx * dt
        acc[1] += fy * dt
        acc[2] += fz * dt
        acc[3] += wx * dt
        acc[4] += wy * dt
        acc[5] += wz * dt
        self._imu_sum_s += dt

    def _imu_mean(self, t: GroundTruth) -> tuple[list, int]:
        """(specific force and rate [6] as floats, clipping) over the interval; the truth
        itself when there is no interval yet (the first sample)."""
        c = self.config
        if self._imu_sum_s > 0.0:
            k = 1.0 / self._imu_sum_s
            a, clip = [x * k for x in self._imu_sum], self._imu_clip
        else:
            ax, ay, az = t.a_N.tolist()
            f = np.array(_rotate_inv(t.q_NB.tolist(), (ax, ay, az - c.g)))
            clip = sum(1 << i for i in range(3) if abs(f[i]) > c.accel_range_m_s2)
            a = np.concatenate((np.clip(f, -c.accel_range_m_s2, c.accel_range_m_s2),
                                np.clip(t.w_B, -c.gyro_range_rad_s, c.gyro_range_rad_s))).tolist()
        self._imu_sum, self._imu_sum_s, self._imu_clip = [0.0] * 6, 0.0, 0
        return a, clip

    def _walk(self, name: str, now_us: int) -> float:
        """sqrt(dt) since this sensor's last sample, for its bias random walk."""
        last = self._last_us[name]
        self._last_us[name] = now_us
        return 0.0 if last is None else math.sqrt((now_us - last) * 1e-6)

    def _measure(self, name: str, now_us: int, t: GroundTruth):
        c, s, r = self.config, self.config.scale, self.rng
        if name == "imu":
            sq = self._walk(name, now_us)
            n = (r.standard_normal(12) * self._imu_sigma).tolist()
            gb, ab = self._gyro_bias, self._accel_bias
            if sq:
                for i in range(3):
                    gb[i] += n[6 + i] * sq
                    ab[i] += n[9 + i] * sq
            m, clip = self._imu_mean(t)  # accel, gyro
            x = np.array([m[0] + ab[0] + n[0], m[1] + ab[1] + n[1], m[2] + ab[2] + n[2],
                          m[3] + gb[0] + n[3], m[4] + gb[1] + n[4], m[5] + gb[2] + n[5]])
            return _new_imu((now_us, now_us, x[0:3], x[3:6], clip))
        if name == "encoders":
            x = np.concatenate((t.phi, t.psi, t.phi_rate, t.psi_rate))
            x += r.standard_normal(16) * self._enc_sigma
            return _new_encoders((now_us, now_us, x[0:4], x[4:8], x[8:12], x[12:16]))
        if name == "baro":
            sq = self._walk(name, now_us) * s
            n = r.standard_normal(2)
            self.baro_bias_m += float(n[1]) * c.baro_drift_rw_m * sq
            alt = self.projection.ref_alt_m - float(t.p_N[2]) + self.baro_bias_m + float(n[0]) * c.baro_noise_m * s
            return SensorBaro(now_us, now_us, alt, pressure_pa(alt), 15.0 - 0.0065 * alt)
        if name == "mag":
            n = r.standard_normal(3)
            mag = np.array(_rotate_inv(t.q_NB.tolist(), c.mag_field_N)) + n * (c.mag_noise_gauss * s)
            return SensorMag(now_us, now_us, mag)
        # gps
        n = r.standard_normal(6)
        h, v = c.gps_pos_noise_h_m * s, c.gps_pos_noise_v_m * s
        p = t.p_N + n[0:3] * np.array([h, h, v])
        if self._gps_outlier is not None:
            p = p + self._gps_outlier
            self._gps_outlier = None
        lat, lon, alt = self.projection.to_geo(float(p[0]), float(p[1]), float(p[2]))
        vel = t.v_N + n[3:6] * (c.gps_vel_noise_m_s * s)
        return SensorGps(now_us, now_us, lat, lon, alt, vel, 3, max(h, 0.01), max(v, 0.01),
                         c.gps_satellites)


def _rotate_inv(q, v) -> tuple[float, float, float]:
    """R(q)^T v for q = (w, x, y, z) (world -> body), in plain floats."""
    w, x, y, z = q
    x, y, z = -x, -y, -z
    vx, vy, vz = v
    cx, cy, cz = y * vz - z * vy, z * vx - x * vz, x * vy - y * vx
    return (vx + 2.0 * (w * cx + y * cz - z * cy),
            vy + 2.0 * (w * cy + z * cx - x * cz),
            vz + 2.0 * (w * cz + x * cy - y * cx))


def _with_delivery(msg, deliver_us: int):
    if msg.timestamp_us == deliver_us:
        return msg
    # Frozen dataclass: rebuild with the delivery time (only for delayed sensors).
    return replace(msg, timestamp_us=deliver_us)
