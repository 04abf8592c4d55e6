"""On request only: AUTOPILOT_VERSION (capabilities MAVSDK and QGC key on) and
PROTOCOL_VERSION (QGC's check for MAVLink 2)."""
from __future__ import annotations

from mavlink.dialect import MAV, MSG_ID_PROTOCOL_VERSION
from mavlink.dialect import ProtocolVersion as ProtocolVersionMessage
from mavlink.streams.base import Stream

CAPABILITIES = (MAV.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | MAV.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | MAV.MAV_PROTOCOL_CAPABILITY_MISSION_INT | MAV.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | MAV.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
                | MAV.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | MAV.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | MAV.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
                | MAV.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY)
# PX4 v1.15.0, FIRMWARE_VERSION_TYPE_OFFICIAL (0xAABBCCTT): QGC checks the PX4 version.
FLIGHT_SW_VERSION = (1 << 24) | (15 << 16) | (0 << 8) | 255
GIT_HASH = list(b"m4fstack")


class AutopilotVersion(Stream):
    name, msg_id = "AUTOPILOT_VERSION", MAV.MAVLINK_MSG_ID_AUTOPILOT_VERSION

    def make(self, ctx):
        uid = 0x4D34_0000_0000_0000 | ctx.sysid
        uid2 = list(b"M4-SITL".ljust(18, b"\0"))
        return MAV.MAVLink_autopilot_version_message(
            CAPABILITIES, FLIGHT_SW_VERSION, FLIGHT_SW_VERSION, 0, 0, GIT_HASH, GIT_HASH, [0] * 8, 0, 0, uid, uid2)


class ProtocolVersion(Stream):
    name, msg_id = "PROTOCOL_VERSION", MSG_ID_PROTOCOL_VERSION

    def make(self, ctx):
        return ProtocolVersionMessage(200, 100, 200)
