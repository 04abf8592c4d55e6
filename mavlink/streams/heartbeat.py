"""HEARTBEAT at a constant 1 Hz, fields exactly as PX4's streams/HEARTBEAT.hpp.

1 Hz of simulated time, and never less than 1 Hz of wall time: a ground station judges the
link on its own (wall) clock, so a simulation lagging the wall clock must not look like a
vehicle going silent. (A loop that stalls outright sends nothing: that silence is true.)"""
from __future__ import annotations

from flightstack import mav_enums
from flightstack.lib.commander.modes import nav_state_modes, system_status
from flightstack.topics import ArmingState, VehicleStatus
from mavlink.dialect import MAV
from mavlink.streams.base import Stream


class Heartbeat(Stream):
    name, msg_id = "HEARTBEAT", MAV.MAVLINK_MSG_ID_HEARTBEAT
    WALL_PERIOD_US = 1_000_000

    def __init__(self) -> None:
        super().__init__()
        self._last_wall_us = None

    def urgent(self, ctx) -> bool:
        w = ctx.wall_us
        return w is not None and self._last_wall_us is not None and w - self._last_wall_us >= self.WALL_PERIOD_US

    def make(self, ctx):
        self._last_wall_us = ctx.wall_us
        st = ctx.latest(VehicleStatus) or VehicleStatus(timestamp_us=0)
        armed = st.arming_state == ArmingState.ARMED
        base, custom = nav_state_modes(int(st.nav_state), armed)
        return MAV.MAVLink_heartbeat_message(ctx.mav_type(), mav_enums.AUTOPILOT_PX4, base, custom,
                                             system_status(armed, bool(st.failsafe)), 3)
