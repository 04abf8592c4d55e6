"""The estimator's outputs: the state every controller flies on, its health and its states."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flightstack.topics._fields import _nan, _z


@dataclass(frozen=True)
class VehicleState:
    """The estimate every controller flies on (or SITL truth with --truth-state)."""

    timestamp_us: int
    timestamp_sample_us: int
    p_N: np.ndarray
    v_N: np.ndarray
    q_NB: np.ndarray
    w_B: np.ndarray  # bias-corrected body rates
    a_N: np.ndarray = _z(3)  # kinematic acceleration estimate, m/s^2
    phi: np.ndarray = _z(4)
    psi: np.ndarray = _z(4)
    phi_rate: np.ndarray = _z(4)
    psi_rate: np.ndarray = _z(4)
    attitude_valid: bool = True
    velocity_valid: bool = True
    position_valid: bool = True


@dataclass(frozen=True)
class EstimatorStatus:
    timestamp_us: int
    converged: bool = False
    attitude_valid: bool = False
    velocity_valid: bool = False
    position_valid: bool = False
    height_valid: bool = False
    pos_horiz_std_m: float = float("inf")
    pos_vert_std_m: float = float("inf")
    vel_std_m_s: float = float("inf")
    # Normalised innovation test ratios (1.0 = on the gate), as ESTIMATOR_STATUS.
    vel_test_ratio: float = 0.0
    pos_test_ratio: float = 0.0
    hgt_test_ratio: float = 0.0
    mag_test_ratio: float = 0.0
    gyro_bias_B: np.ndarray = _z(3)
    accel_bias_B: np.ndarray = _z(3)
    rejected_count: int = 0  # measurements refused by gating or as non-finite
    gps_fix: int = 0


@dataclass(frozen=True)
class EstimatorStates:
    """The filter's states and error variances in PX4's estimator_states layout (24 slots,
    NaN where this filter has no such state). states: 0-3 q_NB (w, x, y, z), 4-6 v_N m/s,
    7-9 p_N m, 10-12 gyro bias rad/s (body), 13-15 accel bias m/s^2 (body), 16-23 unused
    (PX4: earth and body magnetic field, wind). covariances: the error-state variance of the
    same slot (0-2: attitude error as a NED rotation vector, rad^2; 3 unused). The baro
    offset, which PX4 keeps apart (estimator_baro_bias), is baro_offset_m and its variance."""

    timestamp_us: int
    timestamp_sample_us: int
    states: np.ndarray = _nan(24)
    covariances: np.ndarray = _nan(24)
    n_states: int = 16  # error states of this filter
    baro_offset_m: float = 0.0
    baro_offset_var_m2: float = float("nan")
    in_air: bool = True  # as the land detector last said
    at_rest: bool = False  # landed and still: zero velocity is being fused
    zvu_count: int = 0  # zero-velocity updates fused so far


@dataclass(frozen=True)
class Wind:
    """The horizontal wind as the failure detector learns it from the drag in its force
    residual (PX4's `wind`): NED north / east, m/s, and their variances, (m/s)^2."""

    timestamp_us: int
    timestamp_sample_us: int
    windspeed_north: float = 0.0
    windspeed_east: float = 0.0
    variance_north: float = float("inf")
    variance_east: float = float("inf")
