"""Outgoing telemetry: one small class per message, and the per-mode default rates (Hz, in
simulated time) of PX4's mavlink_main.cpp plus SITL's px4-rc.mavlink raises."""
from __future__ import annotations

from flightstack.topics import (ActuatorMotors, BatteryStatus, EstimatorStatus, FailureDetectorStatus,
                                FlightEnvelope, HomePosition, NmpcPlan, SensorBaro, SensorGps, SensorImu, SensorMag,
                                VehicleLandDetected, VehicleState, VehicleStatus, Wind)
from mavlink.streams.actuators import ActuatorOutputStatus
from mavlink.streams.attitude import Attitude, AttitudeQuaternion
from mavlink.streams.base import UNLIMITED, Stream, StreamTable, TelemetryContext
from mavlink.streams.debug import NamedValues
from mavlink.streams.heartbeat import Heartbeat
from mavlink.streams.info import AutopilotVersion, ProtocolVersion
from mavlink.streams.mission import MissionCurrent, MissionItemReached
from mavlink.streams.position import (Altitude, GlobalPositionInt, GpsRawInt, HomePositionStream,
                                      LocalPositionNed, VfrHud)
from mavlink.streams.status import BatteryStatusStream, EstimatorStatusStream, ExtendedSysState, SysStatus
from mavlink.streams.wind import WindCov

STREAM_CLASSES = (Heartbeat, SysStatus, ExtendedSysState, BatteryStatusStream, EstimatorStatusStream,
                  Attitude, AttitudeQuaternion, LocalPositionNed, GlobalPositionInt, GpsRawInt,
                  HomePositionStream, Altitude, VfrHud, MissionCurrent, MissionItemReached,
                  NamedValues, ActuatorOutputStatus, AutopilotVersion, ProtocolVersion, WindCov)
# Every topic the streams above read (the endpoint's declared wiring).
TOPICS_READ = (VehicleStatus, VehicleState, VehicleLandDetected, HomePosition, SensorImu, SensorGps, SensorBaro,
               SensorMag, EstimatorStatus, FailureDetectorStatus, BatteryStatus, ActuatorMotors, NmpcPlan,
               FlightEnvelope, Wind)

DEFAULT_RATES = {
    # GCS link: PX4 "normal" mode, with SITL's 50 Hz raises (px4-rc.mavlink)
    "normal": {"HEARTBEAT": 1, "SYS_STATUS": 1, "EXTENDED_SYS_STATE": 1, "ALTITUDE": 1,
               "ATTITUDE": 50, "ATTITUDE_QUATERNION": 50, "LOCAL_POSITION_NED": 50,
               "GLOBAL_POSITION_INT": 50, "GPS_RAW_INT": 5, "HOME_POSITION": 0.5,
               "BATTERY_STATUS": 0.5, "ESTIMATOR_STATUS": 0.5, "VFR_HUD": 4,
               "MISSION_CURRENT": 1, "MISSION_ITEM_REACHED": 1, "NAMED_VALUE_FLOAT": 1,
               "WIND_COV": 0.5},
    # API link: PX4 "onboard" mode
    "onboard": {"HEARTBEAT": 1, "SYS_STATUS": 5, "EXTENDED_SYS_STATE": 5, "ALTITUDE": 10,
                "ATTITUDE": 100, "ATTITUDE_QUATERNION": 50, "LOCAL_POSITION_NED": 30,
                "GLOBAL_POSITION_INT": 50, "GPS_RAW_INT": UNLIMITED, "HOME_POSITION": 0.5,
                "BATTERY_STATUS": 0.5, "ESTIMATOR_STATUS": 1, "VFR_HUD": 10,
                "MISSION_CURRENT": 1, "MISSION_ITEM_REACHED": 1, "NAMED_VALUE_FLOAT": 10,
                "WIND_COV": 10},
}


def make_table(mode: str) -> StreamTable:
    return StreamTable([cls() for cls in STREAM_CLASSES], DEFAULT_RATES[mode])


__all__ = ["Stream", "StreamTable", "TelemetryContext", "STREAM_CLASSES", "DEFAULT_RATES", "make_table",
           "UNLIMITED"]
