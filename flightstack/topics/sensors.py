"""Sensor samples (sitl -> estimator) and the plant's ground truth (SITL only:
no flight-stack module reads it)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SensorImu:
    timestamp_us: int
    timestamp_sample_us: int
    accel_B: np.ndarray  # specific force, m/s^2: the mean over the sample interval
    gyro_B: np.ndarray  # rad/s: the mean over the sample interval
    accel_clipping: int = 0  # axes that hit the accelerometer's range in the interval: x 1, y 2, z 4


@dataclass(frozen=True)
class SensorGps:
    timestamp_us: int
    timestamp_sample_us: int
    lat_deg: float
    lon_deg: float
    alt_m: float  # AMSL
    v_N: np.ndarray  # m/s
    fix_type: int = 3  # 0 none, 3 = 3-D fix (GPS_RAW_INT)
    eph_m: float = 0.5
    epv_m: float = 0.8
    satellites: int = 12


@dataclass(frozen=True)
class SensorBaro:
    timestamp_us: int
    timestamp_sample_us: int
    alt_m: float  # pressure altitude AMSL
    pressure_pa: float = 101325.0
    temperature_c: float = 20.0


@dataclass(frozen=True)
class SensorMag:
    timestamp_us: int
    timestamp_sample_us: int
    mag_B: np.ndarray  # gauss


@dataclass(frozen=True)
class JointEncoders:
    timestamp_us: int
    timestamp_sample_us: int
    phi: np.ndarray  # sagittal angles [4], rad
    psi: np.ndarray  # frontal angles [4], rad
    phi_rate: np.ndarray  # rad/s
    psi_rate: np.ndarray


@dataclass(frozen=True)
class GroundTruth:
    timestamp_us: int
    p_N: np.ndarray
    v_N: np.ndarray
    q_NB: np.ndarray
    w_B: np.ndarray
    a_N: np.ndarray
    phi: np.ndarray
    psi: np.ndarray
    phi_rate: np.ndarray
    psi_rate: np.ndarray
    T: np.ndarray  # actual rotor thrusts after lag and faults, N
    effectiveness: np.ndarray  # true 1 - loss per rotor
    in_contact: bool = False
