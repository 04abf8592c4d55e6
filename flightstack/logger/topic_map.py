"""Which bus topics go into the ULog, under which PX4 name and fields: the ONE table.

Each row: (topic class, ULog name, fields, extractor, max rate). The `timestamp` field
(uint64, = msg.timestamp_us) is prepended to every format; the extractor returns the other
values flattened in field order; `ctx.latest(Type)` gives the newest message of another type
(for topics that join two sources). Several rows may share a ULog name (they must then share
the fields) and one topic class may feed several ULog names. Adding a topic is one line.

Names and fields follow PX4's msg/*.msg where PX4 has the topic. Deliberate
differences: the `_groundtruth` twins and every inbound topic (vehicle_command, mission_item,
offboard/manual setpoints) are logged in double precision so `m4 replay` can compare and
re-inject them bit for bit; float32 is kept for the estimate, as PX4 logs it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from flightstack import topics as t

NAN = float("nan")


@dataclass(frozen=True)
class LoggedTopic:
    source: type
    name: str
    fields: str
    extract: Callable[[Any, Any], tuple]
    max_rate_hz: float | None = None
    many: bool = False  # extract returns a list of value tuples, one ULog message each


def _yaw(q) -> float:
    w, x, y, z = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _first(a, n: int) -> list:
    """First row of a [K, n] array (or NaNs when it is empty/absent)."""
    return a[0].tolist() if len(a) else [NAN] * n


def _est_eff(ctx) -> list:
    fd = ctx.latest(t.FailureDetectorStatus)
    return fd.effectiveness.tolist() if fd is not None else [NAN] * 4


def _true_eff(ctx) -> list:
    gt = ctx.latest(t.GroundTruth)
    return gt.effectiveness.tolist() if gt is not None else [NAN] * 4


def _traj(m, c):
    yaw = float(m.yaw_rad[0]) if len(m.yaw_rad) else NAN
    return (*_first(m.p_N, 3), *_first(m.v_N, 3), *_first(m.a_N, 3), NAN, NAN, NAN, yaw, NAN)


def _mission_items(m, c):
    n = len(m.items)
    return [(m.mission_id, m.mission_type, n, i.seq, i.frame, i.command, i.param1, i.param2,
             i.param3, i.param4, i.x, i.y, i.z, i.current, i.autocontinue) for i in m.items]


def _gps(m, c):
    v = m.v_N.tolist()
    return (m.timestamp_sample_us, c.utc_start_us + m.timestamp_sample_us, m.lat_deg, m.lon_deg,
            m.alt_m, m.eph_m, m.epv_m, *v, math.hypot(v[0], v[1]), True, m.fix_type, m.satellites)


def _alloc(m, c):
    tq, f = m.unallocated_torque_B.tolist(), m.unallocated_force_B.tolist()
    return (max(map(abs, tq)) < 1e-3, max(map(abs, f)) < 1e-3, *tq, *f,
            *(int(s) for s in m.saturated), m.fallback_count, m.handled_motor_failure_mask,
            m.rejected_count, *m.thrust_delivered_N.tolist())


_LPOS = ("float x;float y;float z;float vx;float vy;float vz;float ax;float ay;float az;"
         "float heading;bool xy_valid;bool z_valid;bool v_xy_valid;bool v_z_valid")
_LPOS_GT = ("double x;double y;double z;double vx;double vy;double vz;double ax;double ay;"
            "double az;double heading")
_JOINTS = "float[4] phi;float[4] psi;float[4] phi_rate;float[4] psi_rate"
_EFF = "float[4] true;float[4] estimated"
_GT_HZ = 250.0  # the plant publishes ground truth at 1 kHz

L = LoggedTopic
TOPICS: tuple[LoggedTopic, ...] = (
    # estimate (what the controllers fly on)
    L(t.VehicleState, "vehicle_local_position", "uint64_t timestamp_sample;" + _LPOS,
      lambda m, c: (m.timestamp_sample_us, *m.p_N.tolist(), *m.v_N.tolist(), *m.a_N.tolist(),
                    _yaw(m.q_NB), m.position_valid, m.position_valid, m.velocity_valid, m.velocity_valid)),
    L(t.VehicleState, "vehicle_attitude", "uint64_t timestamp_sample;float[4] q",
      lambda m, c: (m.timestamp_sample_us, *m.q_NB.tolist())),
    L(t.VehicleState, "vehicle_angular_velocity", "uint64_t timestamp_sample;float[3] xyz",
      lambda m, c: (m.timestamp_sample_us, *m.w_B.tolist())),
    L(t.EstimatorStatus, "estimator_status",
      "float pos_horiz_accuracy;float pos_vert_accuracy;float vel_accuracy;float vel_test_ratio;"
      "float pos_test_ratio;float hgt_test_ratio;float mag_test_ratio;uint32_t rejected_count;"
      "uint8_t gps_fix;bool converged;bool attitude_valid;bool velocity_valid;bool position_valid;"
      "bool height_valid",
      lambda m, c: (m.pos_horiz_std_m, m.pos_vert_std_m, m.vel_std_m_s, m.vel_test_ratio,
                    m.pos_test_ratio, m.hgt_test_ratio, m.mag_test_ratio, m.rejected_count, m.gps_fix,
                    m.converged, m.attitude_valid, m.velocity_valid, m.position_valid, m.height_valid)),
    L(t.EstimatorStatus, "estimator_sensor_bias", "float[3] gyro_bias;float[3] accel_bias",
      lambda m, c: (*m.gyro_bias_B.tolist(), *m.accel_bias_B.tolist())),
    # states and error variances (slot layout in topics.EstimatorStates), the baro offset as
    # PX4's estimator_baro_bias
    L(t.EstimatorStates, "estimator_states",
      "uint64_t timestamp_sample;float[24] states;uint8_t n_states;float[24] covariances",
      lambda m, c: (m.timestamp_sample_us, *m.states.tolist(), m.n_states, *m.covariances.tolist())),
    L(t.EstimatorStates, "estimator_baro_bias", "uint64_t timestamp_sample;float bias;float bias_var",
      lambda m, c: (m.timestamp_sample_us, m.baro_offset_m, m.baro_offset_var_m2)),
    L(t.Wind, "wind",
      "uint64_t timestamp_sample;float windspeed_north;float windspeed_east;float variance_north;float variance_east",
      lambda m, c: (m.timestamp_sample_us, m.windspeed_north, m.windspeed_east, m.variance_north, m.variance_east)),
    L(t.EstimatorStates, "estimator_status_flags", "bool cs_in_air;bool cs_vehicle_at_rest",
      lambda m, c: (m.in_air, m.at_rest)),
    # sensors
    L(t.SensorImu, "sensor_combined",
      "float[3] gyro_rad;int32_t accelerometer_timestamp_relative;float[3] accelerometer_m_s2",
      lambda m, c: (*m.gyro_B.tolist(), 0, *m.accel_B.tolist())),
    L(t.SensorGps, "vehicle_gps_position",
      "uint64_t timestamp_sample;uint64_t time_utc_usec;double latitude_deg;double longitude_deg;"
      "double altitude_msl_m;float eph;float epv;float vel_n_m_s;float vel_e_m_s;float vel_d_m_s;"
      "float vel_m_s;bool vel_ned_valid;uint8_t fix_type;uint8_t satellites_used", _gps),
    L(t.SensorBaro, "vehicle_air_data",
      "uint64_t timestamp_sample;float baro_alt_meter;float baro_temp_celcius;float baro_pressure_pa",
      lambda m, c: (m.timestamp_sample_us, m.alt_m, m.temperature_c, m.pressure_pa)),
    L(t.SensorMag, "vehicle_magnetometer", "uint64_t timestamp_sample;float[3] magnetometer_ga",
      lambda m, c: (m.timestamp_sample_us, *m.mag_B.tolist())),
    L(t.JointEncoders, "joint_state", "uint64_t timestamp_sample;" + _JOINTS,
      lambda m, c: (m.timestamp_sample_us, *m.phi.tolist(), *m.psi.tolist(),
                    *m.phi_rate.tolist(), *m.psi_rate.tolist())),
    # planning and control
    L(t.ReferenceTrajectory, "trajectory_setpoint",
      "float[3] position;float[3] velocity;float[3] acceleration;float[3] jerk;float yaw;float yawspeed",
      _traj),
    L(t.NmpcPlan, "nmpc_status",
      "uint64_t timestamp_sample;uint32_t solve_time_us;uint8_t status;float cost;uint32_t iterations;"
      "uint32_t failed_count;float dt_s",
      lambda m, c: (m.timestamp_sample_us, m.solve_time_us, m.status, m.cost, m.iterations,
                    m.failed_count, m.dt_s)),
    L(t.NmpcPlan, "nmpc_setpoint", "float[4] thrust_delivered;float[4] phi_acc;float[4] psi_acc",
      lambda m, c: (*m.T.tolist(), *m.phi_acc.tolist(), *m.psi_acc.tolist())),
    L(t.JointCommand, "joint_setpoint", "float[4] phi_acc;float[4] psi_acc",
      lambda m, c: (*m.phi_acc.tolist(), *m.psi_acc.tolist())),
    L(t.ActuatorMotors, "actuator_motors", "float[4] control;float[4] thrust",
      lambda m, c: (*m.control.tolist(), *m.T.tolist())),
    L(t.ActuatorMotors, "actuator_outputs", "uint32_t noutputs;float[4] output",
      lambda m, c: (4, *m.pwm_us.tolist())),
    L(t.ControlAllocatorStatus, "control_allocator_status",
      "bool torque_setpoint_achieved;bool thrust_setpoint_achieved;float[3] unallocated_torque;"
      "float[3] unallocated_thrust;int8_t[4] actuator_saturation;uint32_t fallback_count;"
      "uint16_t handled_motor_failure_mask;uint32_t rejected_count;float[4] thrust_delivered", _alloc),
    L(t.FailureDetectorStatus, "failure_detector_status",
      "bool fd_roll;bool fd_pitch;bool fd_motor;uint16_t motor_failure_mask;"
      "float[4] effectiveness",
      lambda m, c: (m.fd_roll, m.fd_pitch, m.motor_failure_mask != 0, m.motor_failure_mask,
                    *m.effectiveness.tolist())),
    L(t.FailureDetectorStatus, "rotor_effectiveness", _EFF,
      lambda m, c: (*_true_eff(c), *m.effectiveness.tolist())),
    # commander, navigator, power
    L(t.VehicleStatus, "vehicle_status",
      "uint8_t nav_state;uint8_t arming_state;bool failsafe;uint8_t failsafe_action;"
      "bool pre_flight_checks_pass;uint64_t armed_time;uint64_t takeoff_time",
      lambda m, c: (m.nav_state, m.arming_state, m.failsafe, m.failsafe_action, m.prearm_ok,
                    m.armed_time_us, m.takeoff_time_us)),
    L(t.VehicleLandDetected, "vehicle_land_detected", "bool landed;bool maybe_landed;uint8_t landed_state",
      lambda m, c: (m.landed, m.maybe_landed, m.landed_state)),
    L(t.NavigatorStatus, "navigator_status",
      "uint8_t nav_state;uint8_t setpoint_type;bool mission_valid;bool takeoff_done;bool landing",
      lambda m, c: (m.nav_state, m.setpoint_type, m.mission_valid, m.takeoff_done, m.landing)),
    L(t.NavigatorCommand, "navigator_command",
      "uint32_t command;double param1;double param2;double param3;double param4;double param5;"
      "double param6;double param7;uint8_t frame",
      lambda m, c: (m.command, m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7,
                    m.frame)),
    L(t.MissionResult, "mission_result",
      "int32_t seq_reached;uint16_t seq_current;uint16_t seq_total;uint8_t mission_state;bool finished;"
      "uint32_t mission_id",
      lambda m, c: (m.seq_reached, m.seq_current, m.seq_total, m.mission_state, m.finished, m.mission_id)),
    L(t.HomePosition, "home_position", "double lat;double lon;float alt;float x;float y;float z;bool valid_hpos",
      lambda m, c: (m.lat_deg, m.lon_deg, m.alt_m, *m.p_N.tolist(), m.valid)),
    L(t.BatteryStatus, "battery_status",
      "float voltage_v;float current_a;float remaining;float discharged_mah;uint8_t cell_count;bool connected",
      lambda m, c: (m.voltage_v, m.current_a, m.remaining, m.discharged_mah, m.cell_count, True)),
    # inbound: everything replay needs to re-inject, exactly
    L(t.VehicleCommand, "vehicle_command",
      "uint32_t command;double param1;double param2;double param3;double param4;double param5;"
      "double param6;double param7;uint8_t source_system;uint16_t source_component;uint8_t confirmation;"
      "uint8_t frame",
      lambda m, c: (m.command, m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7,
                    m.source_system, m.source_component, m.confirmation, m.frame)),
    L(t.VehicleCommandAck, "vehicle_command_ack",
      "uint32_t command;uint8_t result;uint8_t target_system;uint16_t target_component;int32_t result_param2",
      lambda m, c: (m.command, m.result, m.target_system, m.target_component, m.result_param2)),
    L(t.Mission, "mission_item",
      "uint32_t mission_id;uint8_t mission_type;uint16_t count;uint16_t seq;uint8_t frame;uint16_t command;"
      "double param1;double param2;double param3;double param4;double x;double y;double z;"
      "uint8_t current;uint8_t autocontinue", _mission_items, many=True),
    L(t.OffboardSetpoint, "offboard_setpoint", "double[3] position;double[3] velocity;double yaw;double yaw_rate",
      lambda m, c: (*m.p_N.tolist(), *m.v_N.tolist(), m.yaw_rad, m.yaw_rate_rad_s)),
    L(t.ManualControl, "manual_control_setpoint", "double x;double y;double z;double r",
      lambda m, c: (m.x, m.y, m.z, m.r)),
    L(t.GcsHeartbeat, "gcs_heartbeat", "uint8_t system_id;uint8_t component_id",
      lambda m, c: (m.system_id, m.component_id)),
    L(t.FlightEnvelope, "flight_envelope",
      "float thrust_ratio;float climb_max;float speed_max;float acc_hor_max;float tilt_max;float[4] effectiveness;"
      "float thrust_max",
      lambda m, c: (m.thrust_ratio, m.climb_max_m_s, m.speed_max_m_s, m.acc_hor_max_m_s2, m.tilt_max_rad,
                    *np.asarray(m.effectiveness, dtype=float).tolist(), m.thrust_max_N)),
    L(t.FailureInjection, "failure_injection",
      "uint16_t unit;uint8_t failure_type;uint8_t instance;double fraction",
      lambda m, c: (m.unit, m.failure_type, m.instance, m.fraction)),
    # SITL ground truth (double: the replay comparison runs on these)
    L(t.GroundTruth, "vehicle_local_position_groundtruth", _LPOS_GT,
      lambda m, c: (*m.p_N.tolist(), *m.v_N.tolist(), *m.a_N.tolist(), _yaw(m.q_NB)), _GT_HZ),
    L(t.GroundTruth, "vehicle_attitude_groundtruth", "double[4] q",
      lambda m, c: tuple(m.q_NB.tolist()), _GT_HZ),
    L(t.GroundTruth, "vehicle_angular_velocity_groundtruth", "double[3] xyz",
      lambda m, c: tuple(m.w_B.tolist()), _GT_HZ),
    L(t.GroundTruth, "joint_state_groundtruth", _JOINTS,
      lambda m, c: (*m.phi.tolist(), *m.psi.tolist(), *m.phi_rate.tolist(), *m.psi_rate.tolist()), _GT_HZ),
    L(t.GroundTruth, "rotor_thrust_groundtruth", "float[4] thrust;bool in_contact",
      lambda m, c: (*m.T.tolist(), m.in_contact), _GT_HZ),
    L(t.GroundTruth, "rotor_effectiveness", _EFF,
      lambda m, c: (*m.effectiveness.tolist(), *_est_eff(c)), 50.0),
)

# Topics written as ULog logged strings ('L'): class -> (level, timestamp_us, text).
LOGGED_STRINGS: dict[type, Callable[[Any], tuple[int, int, str]]] = {
    t.StatusText: lambda m: (m.severity, m.timestamp_us, m.text),
}
