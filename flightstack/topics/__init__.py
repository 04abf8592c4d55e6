"""Typed topics: the only coupling between modules (PX4's msg/*.msg, uORB).

Every topic is a frozen dataclass with `timestamp_us` (publication, simulated clock) and,
where it comes from a measurement, `timestamp_sample_us`. Field names carry frame and unit:
`_N` NED world, `_B` body FRD, `q_NB` quaternion body->NED (w first); SI units unless the
name says otherwise (`_deg`, `_us`, `_pct`). Array fields are numpy arrays: treat them as
read-only once published.

One file per domain (sensors, estimation, control, vehicle, mission); import every topic
from here: `from flightstack.topics import VehicleState`.
"""
from flightstack.topics.sensors import (SensorImu, SensorGps, SensorBaro, SensorMag, JointEncoders,
                                        GroundTruth)
from flightstack.topics.estimation import (VehicleState, EstimatorStatus, EstimatorStates, Wind)
from flightstack.topics.control import (ReferenceTrajectory, NmpcPlan, JointCommand, ActuatorMotors,
                                        ControlAllocatorStatus, FailureDetectorStatus,
                                        FlightEnvelope)
from flightstack.topics.vehicle import (NavState, ArmingState, FailsafeAction, VehicleStatus,
                                        VehicleCommand, VehicleCommandAck, StatusText, HomePosition,
                                        LandedState, VehicleLandDetected, MissionResult,
                                        ManualControl, OffboardSetpoint, BatteryStatus,
                                        GcsHeartbeat, SetpointType, NavigatorCommand,
                                        NavigatorStatus)
from flightstack.topics.mission import (MissionType, MissionItem, Mission, FailureInjection)

__all__ = ['SensorImu', 'SensorGps', 'SensorBaro', 'SensorMag', 'JointEncoders', 'GroundTruth',
           'VehicleState', 'EstimatorStatus', 'EstimatorStates', 'Wind', 'ReferenceTrajectory', 'NmpcPlan',
           'JointCommand', 'ActuatorMotors', 'ControlAllocatorStatus', 'FailureDetectorStatus',
           'FlightEnvelope', 'NavState', 'ArmingState', 'FailsafeAction', 'VehicleStatus',
           'VehicleCommand', 'VehicleCommandAck', 'StatusText', 'HomePosition', 'LandedState',
           'VehicleLandDetected', 'MissionResult', 'ManualControl', 'OffboardSetpoint',
           'BatteryStatus', 'GcsHeartbeat', 'SetpointType', 'NavigatorCommand', 'NavigatorStatus',
           'MissionType', 'MissionItem', 'Mission', 'FailureInjection']
