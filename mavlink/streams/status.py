"""Health and state: SYS_STATUS (sensor present/enabled/health bits incl. PREARM_CHECK),
EXTENDED_SYS_STATE (landed state), BATTERY_STATUS, ESTIMATOR_STATUS."""
from __future__ import annotations

from flightstack.topics import (ArmingState, BatteryStatus, EstimatorStatus, FailureDetectorStatus,
                                SensorBaro, SensorGps, SensorImu, SensorMag, VehicleLandDetected,
                                VehicleState, VehicleStatus)
from mavlink.dialect import MAV
from mavlink.streams.base import Stream, clamp_int, finite

GYRO, ACCEL, MAG, BARO, GPS = 1, 2, 4, 8, 32
RATE_CTRL, ATT_CTRL, YAW_CTRL, Z_CTRL, XY_CTRL, MOTORS = 1024, 2048, 4096, 8192, 16384, 32768
AHRS, BATTERY, PREARM = 0x200000, 0x2000000, 0x10000000
SENSORS = GYRO | ACCEL | MAG | BARO | GPS | AHRS | MOTORS | BATTERY | PREARM
CONTROLS = RATE_CTRL | ATT_CTRL | YAW_CTRL | Z_CTRL | XY_CTRL
STALE_US = {SensorImu: 500_000, SensorMag: 1_000_000, SensorBaro: 1_000_000, SensorGps: 2_000_000}
BAT_LOW = 0.15


def _fresh(ctx, topic) -> bool:
    s = ctx.latest(topic)
    return s is not None and ctx.now_us - s.timestamp_us <= STALE_US[topic]


def sensor_bits(ctx) -> tuple[int, int, int]:
    """(present, enabled, health) as MAV_SYS_STATUS_SENSOR bitmasks."""
    st = ctx.latest(VehicleStatus)
    armed = st is not None and st.arming_state == ArmingState.ARMED
    present = SENSORS | CONTROLS
    enabled = SENSORS | (CONTROLS if armed else 0)
    health = CONTROLS
    if _fresh(ctx, SensorImu):
        health |= GYRO | ACCEL
    if _fresh(ctx, SensorMag):
        health |= MAG
    if _fresh(ctx, SensorBaro):
        health |= BARO
    gps = ctx.latest(SensorGps)
    if _fresh(ctx, SensorGps) and gps.fix_type >= 3:
        health |= GPS
    est = ctx.latest(EstimatorStatus)
    state = ctx.latest(VehicleState)
    if (est is not None and est.attitude_valid) or (est is None and state is not None and state.attitude_valid):
        health |= AHRS
    fd = ctx.latest(FailureDetectorStatus)
    if fd is None or fd.motor_failure_mask == 0:
        health |= MOTORS
    bat = ctx.latest(BatteryStatus)
    if bat is None or bat.remaining > BAT_LOW:
        health |= BATTERY
    if st is not None and st.prearm_ok:
        health |= PREARM
    return present, enabled, health


class SysStatus(Stream):
    name, msg_id = "SYS_STATUS", MAV.MAVLINK_MSG_ID_SYS_STATUS

    def make(self, ctx):
        present, enabled, health = sensor_bits(ctx)
        bat = ctx.latest(BatteryStatus)
        if bat is None:
            volt, cur, rem = 65535, -1, -1
        else:
            volt = clamp_int(bat.voltage_v * 1000, 0, 65534, 65535)
            cur = clamp_int(bat.current_a * 100, -1, 32767, -1)
            rem = clamp_int(bat.remaining * 100, 0, 100, -1)
        return MAV.MAVLink_sys_status_message(present, enabled, health, 0, volt, cur, rem, 0, 0, 0, 0, 0, 0)


class ExtendedSysState(Stream):
    name, msg_id = "EXTENDED_SYS_STATE", MAV.MAVLINK_MSG_ID_EXTENDED_SYS_STATE

    def make(self, ctx):
        ld = ctx.latest(VehicleLandDetected)
        landed = int(ld.landed_state) if ld is not None else 0
        return MAV.MAVLink_extended_sys_state_message(0, landed)  # vtol_state UNDEFINED


class BatteryStatusStream(Stream):
    name, msg_id, source = "BATTERY_STATUS", MAV.MAVLINK_MSG_ID_BATTERY_STATUS, BatteryStatus

    def make(self, ctx):
        b = ctx.latest(BatteryStatus)
        n = max(1, min(10, int(b.cell_count)))
        cell_mv = clamp_int(b.voltage_v / n * 1000, 0, 65534, 65535)
        volts = [cell_mv] * n + [65535] * (10 - n)
        rem = clamp_int(b.remaining * 100, 0, 100, -1)
        charge = 1 if b.remaining > BAT_LOW else (2 if b.remaining > 0.07 else 3)
        return MAV.MAVLink_battery_status_message(
            0, 1, 1, 32767, volts, clamp_int(b.current_a * 100, -1, 32767, -1),
            clamp_int(b.discharged_mah, -1, 2**31 - 1, -1), -1, rem, 0, charge, [0, 0, 0, 0], 0, 0)


class EstimatorStatusStream(Stream):
    name, msg_id, source = "ESTIMATOR_STATUS", MAV.MAVLINK_MSG_ID_ESTIMATOR_STATUS, EstimatorStatus

    def make(self, ctx):
        e = ctx.latest(EstimatorStatus)
        flags = 0
        if e.attitude_valid:
            flags |= 1
        if e.velocity_valid:
            flags |= 2 | 4
        if e.position_valid:
            flags |= 8 | 16 | 256 | 512
        if e.height_valid:
            flags |= 32
        return MAV.MAVLink_estimator_status_message(
            int(ctx.now_us), flags, finite(e.vel_test_ratio, 0.0), finite(e.pos_test_ratio, 0.0),
            finite(e.hgt_test_ratio, 0.0), finite(e.mag_test_ratio, 0.0), 0.0, 0.0,
            finite(e.pos_horiz_std_m, 0.0), finite(e.pos_vert_std_m, 0.0))
