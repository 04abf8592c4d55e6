"""Missions and flight logs: the mission protocol's messages and outputs, plans and progress
from the bus, and the log protocol (LOG_REQUEST_* in, LOG_ENTRY / LOG_DATA out)."""
from __future__ import annotations

from flightstack.topics import HomePosition, Mission, MissionResult
from mavlink.dialect import MAV, LogDataRaw
from mavlink.protocols.log import LogDataOut
from mavlink.protocols.mission import TYPES, Publish, Reply, Text

# LOG_ENTRY / LOG_DATA per link per loop pass (PX4 bounds each pass of its log handler the
# same way; 128 = one MAVSDK chunk); the streams of a tick go out first.
LOG_MESSAGES_PER_PASS = 128


class MissionLogHandlers:
    """Mixed into MavlinkEndpoint."""

    def _on_mission(self, ln, m, addr, now_us):
        src = (m.get_srcSystem(), m.get_srcComponent())
        out = ln.missions.handle(m, src, addr, now_us, self.params, self.bus.latest(HomePosition))
        self._mission_outputs(ln, out, now_us)

    def _mission_outputs(self, ln, outputs, now_us):
        for o in outputs:
            if isinstance(o, Reply):
                self._send(ln, o.msg, o.addr)
            elif isinstance(o, Publish):
                self._missions[o.mission.mission_type] = o.mission
                if o.mission.mission_type == 0:
                    self._last_reached = -1
                self.bus.publish(o.mission)
            elif isinstance(o, Text):
                self._status(o.text, o.severity)

    def _on_log(self, ln, m, addr, now_us):
        if m.target_system not in (0, self.sysid):
            self.counters["rx_not_for_us"] += 1
            return
        ln.log_peer = addr
        t = m.get_type()
        if t == "LOG_REQUEST_LIST":
            ln.logs.request_list(m.start, m.end)
        elif t == "LOG_REQUEST_DATA":
            ln.logs.request_data(m.id, m.ofs, m.count)
        elif t == "LOG_REQUEST_END":
            ln.logs.request_end()
        else:
            ln.logs.erase()

    def serve_logs(self) -> None:
        """Between ticks (the runner's idle hook): log requests at the head of each link's
        queue, then one log pass. Only LOG_* is taken, and only from the head, so every other
        message is still handled in order at its tick; nothing here touches the simulation."""
        try:
            for ln in self.links.values():
                for _ in range(16):
                    item = ln.udp.peek()
                    if item is None or item[0] != "msg" or not item[1].get_type().startswith("LOG_"):
                        break
                    ln.udp.drain(1)
                    self._inbound(ln, item[1], item[2], self.now_us)
                if ln.logs.state != "idle":
                    self._send_logs(ln)
        except Exception:
            self.counters["poll_errors"] += 1

    def _send_logs(self, ln) -> None:
        for o in ln.logs.tick(LOG_MESSAGES_PER_PASS):
            if isinstance(o, LogDataOut):  # not in the tlog: the file itself is on disk
                self._send(ln, LogDataRaw(o.id, o.ofs, o.data), ln.log_peer, record=False)
            else:
                self._send(ln, MAV.MAVLink_log_entry_message(o.id, o.num_logs, o.last_log_num, o.time_utc, o.size),
                           ln.log_peer)

    def _drain_bus_plans(self) -> None:
        for m in self._subs[Mission].drain():
            if m.mission_type in TYPES:
                if m.mission_type == 0 and self._missions.get(0) is not m:
                    self._last_reached = -1
                self._missions[m.mission_type] = m
        for r in self._subs[MissionResult].drain():
            self.ctx.mission_result = r
            if r.seq_reached >= 0 and r.seq_reached != self._last_reached:
                self._last_reached = r.seq_reached
                self.ctx.reached_events.append(int(r.seq_reached))

    def _current_seq(self) -> int:
        r = self.ctx.mission_result
        return int(r.seq_current) if r is not None else 0
