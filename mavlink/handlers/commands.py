"""Commands: COMMAND_LONG / COMMAND_INT, SET_MODE and MISSION_SET_CURRENT (both turned into
the command PX4 turns them into), the requests the endpoint answers itself (REQUEST_MESSAGE,
message intervals) and the routing of the commander's ACKs back to whoever asked."""
from __future__ import annotations

import math

from flightstack import mav_enums as mav
from flightstack.topics import VehicleCommand, VehicleCommandAck
from mavlink.dialect import COMPID, MAV, MSG_ID_PROTOCOL_VERSION
from mavlink.protocols.command import command_int_params
from mavlink.protocols.mission import MISSIONPLANNER_COMPID

ACCEPTED, DENIED, UNSUPPORTED, FAILED = (mav.RESULT_ACCEPTED, mav.RESULT_DENIED, mav.RESULT_UNSUPPORTED,
                                         mav.RESULT_FAILED)


class CommandHandlers:
    """Mixed into MavlinkEndpoint."""

    def _on_command_long(self, ln, m, addr, now_us):
        if self._command_targets_us(m):
            params = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7)
            self._command(ln, addr, m, int(m.command), params, int(m.confirmation), 0, now_us)

    def _on_command_int(self, ln, m, addr, now_us):
        if self._command_targets_us(m):
            params = command_int_params(int(m.frame), m.param1, m.param2, m.param3, m.param4, m.x, m.y, m.z)
            self._command(ln, addr, m, int(m.command), params, 0, int(m.frame), now_us)

    def _command_targets_us(self, m) -> bool:
        if m.command in (mav.REQUEST_PROTOCOL_VERSION, mav.REQUEST_AUTOPILOT_CAPABILITIES):
            ok = m.target_system in (0, self.sysid)  # PX4: broadcast, any component
            if not ok:
                self.counters["rx_not_for_us"] += 1
            return ok
        return self._targets_us(m)

    def _command(self, ln, addr, m, command, params, confirmation, frame, now_us):
        src = (m.get_srcSystem(), m.get_srcComponent())
        local = self._local_command(ln, addr, command, params)
        if local is not None:
            for msg in local[1]:
                self._send(ln, msg, addr)
            self._send(ln, MAV.MAVLink_command_ack_message(command, local[0], 0, 0, src[0], src[1]), addr)
            self.counters["acks_sent"] += 1
            return
        verdict, origin = self.commands.on_command(ln.name, addr, src[0], src[1], command, params,
                                                   confirmation, now_us)
        if verdict == "drop":
            self.counters["commands_duplicate"] += 1
        elif verdict == "resend":
            self.counters["commands_duplicate"] += 1
            self._send(ln, MAV.MAVLink_command_ack_message(command, origin.result, 0, origin.result_param2,
                                                           src[0], src[1]), addr)
        else:
            self._publish_command(command, params, src, confirmation, frame, now_us)

    def _publish_command(self, command, params, src, confirmation, frame, now_us):
        p = [float(v) for v in params]
        self.bus.publish(VehicleCommand(timestamp_us=now_us, command=command, param1=p[0], param2=p[1],
                                        param3=p[2], param4=p[3], param5=p[4], param6=p[5], param7=p[6],
                                        source_system=src[0], source_component=src[1],
                                        confirmation=confirmation, frame=frame))
        self.counters["commands_forwarded"] += 1

    def _local_command(self, ln, addr, command, params):
        """(result, messages) for the commands the endpoint answers itself, else None."""
        if command == mav.REQUEST_MESSAGE:
            msg_id = int(params[0]) if math.isfinite(params[0]) else -1
            if msg_id == MAV.MAVLINK_MSG_ID_MESSAGE_INTERVAL:
                return self._message_interval(ln, params[1])
            return self._request_message(ln, msg_id)
        if command == mav.REQUEST_AUTOPILOT_CAPABILITIES:
            return self._request_message(ln, MAV.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        if command == mav.REQUEST_PROTOCOL_VERSION:
            return self._request_message(ln, MSG_ID_PROTOCOL_VERSION)
        if command == mav.SET_MESSAGE_INTERVAL:
            if not (math.isfinite(params[0]) and math.isfinite(params[1])):
                return DENIED, []
            r = ln.table.set_interval(int(params[0]), float(params[1]))
            return {"ok": ACCEPTED, "unknown": UNSUPPORTED, "fixed": DENIED}[r], []
        if command == mav.GET_MESSAGE_INTERVAL:
            return self._message_interval(ln, params[0])
        return None

    def _message_interval(self, ln, msg_id):
        if not math.isfinite(msg_id):
            return DENIED, []
        mid = int(msg_id)
        return ACCEPTED, [MAV.MAVLink_message_interval_message(mid, ln.table.interval_us(mid))]

    def _request_message(self, ln, msg_id):
        stream = ln.table.stream(msg_id)
        if stream is None:
            return UNSUPPORTED, []
        msgs = stream.build(self.ctx, force=True)
        if msgs is None:
            return FAILED, []  # e.g. HOME_POSITION before home is set
        return ACCEPTED, (msgs if isinstance(msgs, list) else [msgs])

    def _on_set_mode(self, ln, m, addr, now_us):
        if m.target_system != self.sysid:
            self.counters["rx_not_for_us"] += 1
            return
        main, sub = (m.custom_mode >> 16) & 0xFF, (m.custom_mode >> 24) & 0xFF
        params = (float(m.base_mode), float(main), float(sub), math.nan, math.nan, math.nan, math.nan)
        src = (m.get_srcSystem(), m.get_srcComponent())
        self.commands.on_command(ln.name, addr, src[0], src[1], mav.DO_SET_MODE, params, 0, now_us)
        self._publish_command(mav.DO_SET_MODE, params, src, 0, 0, now_us)

    def _on_mission_set_current(self, ln, m, addr, now_us):
        if not (m.target_system == self.sysid and m.target_component in (COMPID, MISSIONPLANNER_COMPID, 0)):
            self.counters["rx_not_for_us"] += 1
            return
        mission = self._missions.get(0)
        if mission is None or not 0 <= m.seq < len(mission.items):
            self._status(f"WPM: WP CURR CMD: Not in list (item {m.seq})", 2)
            return
        params = (float(m.seq),) + (math.nan,) * 6
        src = (m.get_srcSystem(), m.get_srcComponent())
        self.commands.on_command(ln.name, addr, src[0], src[1], mav.DO_SET_MISSION_CURRENT, params, 0, now_us)
        self._publish_command(mav.DO_SET_MISSION_CURRENT, params, src, 0, 0, now_us)

    def _send_acks(self, now_us: int) -> None:
        for ack in self._subs[VehicleCommandAck].drain():
            o = self.commands.on_ack(ack.command, ack.target_system, ack.target_component, ack.result,
                                     ack.result_param2, now_us)
            if o is None or o.link not in self.links:
                self.counters["acks_unrouted"] += 1
                continue
            msg = MAV.MAVLink_command_ack_message(ack.command, int(ack.result), 0, int(ack.result_param2),
                                                  o.sysid, o.compid)
            self._send(self.links[o.link], msg, o.addr)
            self.counters["acks_sent"] += 1
