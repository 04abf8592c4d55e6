"""Typed topics: the only coupling between modules (PX4's msg/*.msg, uORB).

Every topic is a frozen dataclass with `timestamp_us` (publication, simulated clock) and,
where it comes from a measurement, `timestamp_sample_us`. Field names carry frame and unit:
`_N` NED world, `_B` body FRD, `q_NB` quaternion body->NED (w first); SI units unless the
name says otherwise (`_deg`, `_us`, `_pct`). Array fields are numpy arrays: treat them as
read-only once published.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

_EMPTY = np.zeros(0)


def _z(n: int):
    return field(default_factory=lambda: np.zeros(n))


# ---------------------------------------------------------------------------------------
# Sensors (sitl -> estimator)
# ---------------------------------------------------------------------------------------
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


# ---------------------------------------------------------------------------------------
# Estimation
# ---------------------------------------------------------------------------------------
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


def _nan(n: int):
    return field(default_factory=lambda: np.full(n, np.nan))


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


# ---------------------------------------------------------------------------------------
# Planning and control
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ReferenceTrajectory:
    """Navigator -> NMPC: a time-parametrised reference sampled at t_us[k] (k = 0..K-1).

    The NMPC interpolates it onto its own horizon; yaw_rad may be NaN (yaw free)."""

    timestamp_us: int
    t_us: np.ndarray  # absolute sample times
    p_N: np.ndarray  # [K, 3]
    v_N: np.ndarray  # [K, 3]
    yaw_rad: np.ndarray  # [K]
    a_N: np.ndarray = field(default_factory=lambda: _EMPTY)  # optional feed-forward [K, 3]


@dataclass(frozen=True)
class NmpcPlan:
    """NMPC output: first inputs to apply and the predicted trajectory the rate loop tracks."""

    timestamp_us: int
    timestamp_sample_us: int  # time of the state the plan started from
    T: np.ndarray  # thrust each rotor must deliver now [4], N (the mixer makes it commands)
    phi_acc: np.ndarray  # sagittal joint accelerations now [4], rad/s^2
    psi_acc: np.ndarray  # frontal joint accelerations now [4], rad/s^2
    dt_s: float = 0.05  # horizon step
    t_us: np.ndarray = field(default_factory=lambda: _EMPTY)  # predicted sample times [N+1]
    w_B: np.ndarray = field(default_factory=lambda: _EMPTY)  # predicted body rates [N+1, 3]
    euler: np.ndarray = field(default_factory=lambda: _EMPTY)  # predicted roll, pitch, yaw [N+1, 3]
    p_N: np.ndarray = field(default_factory=lambda: _EMPTY)  # predicted position, NED, m [N+1, 3]
    T_plan: np.ndarray = field(default_factory=lambda: _EMPTY)  # planned delivered thrusts [N, 4]
    phi_plan: np.ndarray = field(default_factory=lambda: _EMPTY)  # predicted sagittal angles [N+1, 4]
    psi_plan: np.ndarray = field(default_factory=lambda: _EMPTY)  # predicted frontal angles [N+1, 4]
    status: int = 0  # 0 ok, 1 max iterations, 2 failed (held previous plan), 3 bad input
    solve_time_us: int = 0
    cost: float = 0.0
    iterations: int = 0
    failed_count: int = 0


@dataclass(frozen=True)
class JointCommand:
    """Joint acceleration commands the plant's joint motors follow."""

    timestamp_us: int
    phi_acc: np.ndarray  # [4] rad/s^2
    psi_acc: np.ndarray  # [4] rad/s^2


@dataclass(frozen=True)
class ActuatorMotors:
    """Per-rotor thrust commands. control is normalised [0, 1]; NaN = stopped (PX4)."""

    timestamp_us: int
    T: np.ndarray  # commanded thrust [4], N
    control: np.ndarray  # [4]
    pwm_us: np.ndarray = _z(4)  # 1000..2000, 900 when disarmed/stopped


@dataclass(frozen=True)
class ControlAllocatorStatus:
    timestamp_us: int
    unallocated_torque_B: np.ndarray = _z(3)  # N m
    unallocated_force_B: np.ndarray = _z(3)  # N
    saturated: np.ndarray = field(default_factory=lambda: np.zeros(4, dtype=bool))
    fallback_count: int = 0  # OSQP failures answered by the clipped pseudo-inverse
    ok: bool = True
    handled_motor_failure_mask: int = 0  # rotors removed from allocation (PX4 name), bit i = rotor i+1
    rejected_count: int = 0  # ticks whose non-finite demand or joint measurement was refused (output held)
    thrust_delivered_N: np.ndarray = _z(4)  # what the allocation expects each rotor to deliver, N


@dataclass(frozen=True)
class FailureDetectorStatus:
    timestamp_us: int
    effectiveness: np.ndarray = field(default_factory=lambda: np.ones(4))  # estimated 0..1
    motor_failure_mask: int = 0  # bit i = rotor i+1 flagged
    fd_roll: bool = False
    fd_pitch: bool = False



@dataclass(frozen=True)
class FlightEnvelope:
    """What the vehicle can still do with its rotors as estimated (published on change).

    thrust_ratio: upward force the rotors can hold with every torque balanced / weight (0: no
    static hover exists). The limits cap what the navigator asks once `degraded`."""

    timestamp_us: int
    thrust_ratio: float = 0.0
    climb_max_m_s: float = 0.0
    speed_max_m_s: float = 0.0
    acc_hor_max_m_s2: float = 0.0
    tilt_max_rad: float = 0.0
    effectiveness: np.ndarray = field(default_factory=lambda: np.ones(4))  # the estimate it is for

    @property
    def degraded(self) -> bool:
        return bool(np.any(np.asarray(self.effectiveness) < 1.0))

    @property
    def margin(self) -> float:
        return self.thrust_ratio - 1.0

# ---------------------------------------------------------------------------------------
# Commander, navigator, external commands
# ---------------------------------------------------------------------------------------
class NavState(IntEnum):
    """PX4 vehicle_status.nav_state values we use."""

    MANUAL = 0
    POSCTL = 2
    AUTO_MISSION = 3
    AUTO_LOITER = 4
    AUTO_RTL = 5
    OFFBOARD = 14
    AUTO_TAKEOFF = 17
    AUTO_LAND = 18


class ArmingState(IntEnum):
    DISARMED = 1
    ARMED = 2


class FailsafeAction(IntEnum):
    """Ordered by severity: the most severe active one wins."""

    NONE = 0
    WARN = 1
    HOLD = 2
    RTL = 3
    LAND = 4
    DISARM = 5
    TERMINATE = 6


@dataclass(frozen=True)
class VehicleStatus:
    timestamp_us: int
    nav_state: NavState = NavState.AUTO_LOITER
    arming_state: ArmingState = ArmingState.DISARMED
    failsafe: bool = False
    failsafe_action: FailsafeAction = FailsafeAction.NONE
    prearm_ok: bool = False
    armed_time_us: int = 0
    takeoff_time_us: int = 0


@dataclass(frozen=True)
class VehicleCommand:
    """A command from outside (MAVLink COMMAND_LONG/INT, CLI, scenario) or from inside."""

    timestamp_us: int
    command: int
    param1: float = float("nan")
    param2: float = float("nan")
    param3: float = float("nan")
    param4: float = float("nan")
    param5: float = float("nan")  # lat (deg) for INT frames after conversion, or x
    param6: float = float("nan")
    param7: float = float("nan")
    source_system: int = 0
    source_component: int = 0
    confirmation: int = 0
    frame: int = 0  # MAV_FRAME for COMMAND_INT


@dataclass(frozen=True)
class VehicleCommandAck:
    timestamp_us: int
    command: int
    result: int  # MAV_RESULT
    target_system: int = 0
    target_component: int = 0
    result_param2: int = 0


@dataclass(frozen=True)
class StatusText:
    timestamp_us: int
    text: str
    severity: int = 6  # MAV_SEVERITY: 0 emergency .. 6 info, 4 warning, 3 error, 2 critical


@dataclass(frozen=True)
class HomePosition:
    timestamp_us: int
    lat_deg: float
    lon_deg: float
    alt_m: float
    p_N: np.ndarray = _z(3)
    valid: bool = True


class LandedState(IntEnum):
    """MAV_LANDED_STATE."""

    UNDEFINED = 0
    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


@dataclass(frozen=True)
class VehicleLandDetected:
    timestamp_us: int
    landed: bool = True
    maybe_landed: bool = True
    landed_state: LandedState = LandedState.ON_GROUND


@dataclass(frozen=True)
class MissionResult:
    """Navigator progress for MISSION_CURRENT / MISSION_ITEM_REACHED."""

    timestamp_us: int
    seq_current: int = 0
    seq_total: int = 0
    seq_reached: int = -1
    mission_state: int = 1  # MISSION_STATE: 1 no mission, 2 not started, 3 active, 4 paused, 5 complete
    finished: bool = False
    mission_id: int = 0


@dataclass(frozen=True)
class ManualControl:
    """MANUAL_CONTROL scaled to [-1, 1] (z: 0..1 throttle, 0.5 = hold)."""

    timestamp_us: int
    x: float = 0.0
    y: float = 0.0
    z: float = 0.5
    r: float = 0.0


@dataclass(frozen=True)
class OffboardSetpoint:
    """SET_POSITION_TARGET_LOCAL_NED: NaN fields are ignored (type_mask)."""

    timestamp_us: int
    p_N: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    v_N: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    yaw_rad: float = float("nan")
    yaw_rate_rad_s: float = float("nan")  # used when finite (MAVSDK set_velocity_body)


@dataclass(frozen=True)
class BatteryStatus:
    timestamp_us: int
    voltage_v: float
    current_a: float
    remaining: float  # 0..1
    discharged_mah: float = 0.0
    cell_count: int = 6


@dataclass(frozen=True)
class GcsHeartbeat:
    """Seen a ground station's HEARTBEAT (data-link liveness for NAV_DLL_ACT)."""

    timestamp_us: int
    system_id: int = 255
    component_id: int = 190


# ---------------------------------------------------------------------------------------
# SITL only
# ---------------------------------------------------------------------------------------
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


# ---------------------------------------------------------------------------------------
# Missions and failure injection
# ---------------------------------------------------------------------------------------
class MissionType(IntEnum):
    MISSION = 0
    FENCE = 1
    RALLY = 2


@dataclass(frozen=True)
class MissionItem:
    """One MISSION_ITEM_INT, PX4 numbering (seq 0 = first real item). x, y are lat/lon
    in degrees * 1e7 for global frames (as on the wire), metres for local frames."""

    seq: int
    frame: int
    command: int
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    current: int = 0
    autocontinue: int = 1
    mission_type: int = 0


@dataclass(frozen=True)
class Mission:
    """A complete, validated plan of one mission_type, published once an upload finishes.

    The navigator stores it (double-buffered, persisted) and flies the MISSION type; the
    geofence reads FENCE. Downloads serve the newest one of each type."""

    timestamp_us: int
    mission_type: int
    items: tuple[MissionItem, ...]
    mission_id: int = 0  # CRC32 of the items, as PX4's mission_id


@dataclass(frozen=True)
class FailureInjection:
    """An accepted MAV_CMD_INJECT_FAILURE (unit, type, 1-based instance, 0 = all).

    For SYSTEM_MOTOR the SITL applies it in the plant: OFF = complete loss, SLOW = lose
    `fraction` of the thrust, OK = restore."""

    timestamp_us: int
    unit: int
    failure_type: int
    instance: int
    fraction: float = 1.0


# ---------------------------------------------------------------------------------------
# Commander <-> navigator
# ---------------------------------------------------------------------------------------
class SetpointType(IntEnum):
    """PX4 position_setpoint.type: what the navigator is doing right now."""

    POSITION = 0
    VELOCITY = 1
    LOITER = 2
    TAKEOFF = 3
    LAND = 4
    IDLE = 5


@dataclass(frozen=True)
class NavigatorCommand:
    """A VehicleCommand the commander accepted whose parameters the navigator carries out
    (takeoff altitude, reposition target, speed change, mission current). Same fields as
    VehicleCommand; only the commander publishes it, after answering the command."""

    timestamp_us: int
    command: int
    param1: float = float("nan")
    param2: float = float("nan")
    param3: float = float("nan")
    param4: float = float("nan")
    param5: float = float("nan")
    param6: float = float("nan")
    param7: float = float("nan")
    frame: int = 0


@dataclass(frozen=True)
class NavigatorStatus:
    """Navigator -> commander: what it can fly and how far it got."""

    timestamp_us: int
    nav_state: int = 4  # the NavState the navigator is executing
    setpoint_type: SetpointType = SetpointType.IDLE
    mission_valid: bool = False  # a stored, non-empty MISSION it can fly
    takeoff_done: bool = False  # AUTO.TAKEOFF reached its altitude (commander -> AUTO.LOITER)
    landing: bool = False  # descending to land (LAND, RTL final, mission land item)
