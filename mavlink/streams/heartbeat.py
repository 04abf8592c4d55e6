"""HEARTBEAT at a constant 1 Hz, fields exactly as PX4's streams/HEARTBEAT.hpp."""
from __future__ import annotations

from flightstack import mav_enums
from flightstack.lib.commander.modes import nav_state_modes, system_status
from flightstack.topics import ArmingState, VehicleStatus
from mavlink.dialect import MAV
from mavlink.streams.base import Stream


class Heartbeat(Stream):
    name, msg_id = "HEARTBEAT", MAV.MAVLINK_MSG_ID_HEARTBEAT

    def make(self, ctx):
        st = ctx.latest(VehicleStatus) or VehicleStatus(timestamp_us=0)
        armed = st.arming_state == ArmingState.ARMED
        base, custom = nav_state_modes(int(st.nav_state), armed)
        return MAV.MAVLink_heartbeat_message(ctx.mav_type(), mav_enums.AUTOPILOT_PX4, base, custom,
                                             system_status(armed, bool(st.failsafe)), 3)
