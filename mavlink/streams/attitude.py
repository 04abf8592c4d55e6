"""ATTITUDE and ATTITUDE_QUATERNION from VehicleState (q_NB w-first, body rates FRD)."""
from __future__ import annotations

from flightstack.lib.rotation import quat_to_euler
from flightstack.topics import VehicleState
from mavlink.dialect import MAV
from mavlink.streams.base import Stream


class Attitude(Stream):
    name, msg_id, source = "ATTITUDE", MAV.MAVLINK_MSG_ID_ATTITUDE, VehicleState

    def make(self, ctx):
        s = ctx.latest(VehicleState)
        roll, pitch, yaw = quat_to_euler(s.q_NB)
        w = s.w_B
        return MAV.MAVLink_attitude_message(ctx.time_boot_ms, float(roll), float(pitch), float(yaw),
                                            float(w[0]), float(w[1]), float(w[2]))


class AttitudeQuaternion(Stream):
    name, msg_id, source = "ATTITUDE_QUATERNION", MAV.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, VehicleState

    def make(self, ctx):
        s = ctx.latest(VehicleState)
        q, w = s.q_NB, s.w_B
        return MAV.MAVLink_attitude_quaternion_message(ctx.time_boot_ms, float(q[0]), float(q[1]), float(q[2]),
                                                       float(q[3]), float(w[0]), float(w[1]), float(w[2]),
                                                       [0.0, 0.0, 0.0, 0.0])
