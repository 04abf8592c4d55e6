"""The vehicle's MAVLink endpoint: UDP links <-> topics on the Bus and the ParamStore.

    ep = MavlinkEndpoint(bus, params)           # links ("gcs", "api") on PX4 SITL's ports
    ep.start()                                  # bind sockets, start the receive threads
    ep.poll(now_us)                             # at tick boundaries (~10 ms of sim time)
    ep.close()

poll() is the only place anything happens on the simulation side: it drains what the
receive threads queued, turns it into topics (VehicleCommand, ManualControl,
OffboardSetpoint, GcsHeartbeat, Mission), answers VehicleCommandAck topics as COMMAND_ACK
to whoever asked, runs the mission and parameter protocols, and sends the streams that are
due in simulated time. Sends are non-blocking; poll() never raises (everything odd is
counted in `stats()`).
"""
from __future__ import annotations

import time

from flightstack.topics import (GcsHeartbeat, ManualControl, Mission, MissionResult, OffboardSetpoint, StatusText,
                                VehicleCommand, VehicleCommandAck)
from mavlink.dialect import COMPID, MAV, WIRE, TimesyncExt
from mavlink.handlers.commands import CommandHandlers
from mavlink.handlers.inputs import InputHandlers
from mavlink.handlers.missions import MissionLogHandlers
from mavlink.handlers.params import ParamHandlers
from mavlink.handlers.signing import SigningHandlers
from mavlink.link import LinkConfig, UdpLink, default_link_config
from mavlink.protocols.command import CommandBook
from mavlink.protocols.log import LogDirectory, LogProtocol
from mavlink.protocols.mission import TYPES, MissionProtocol
from mavlink.protocols.params import ParamProtocol
from mavlink.protocols.signing import timestamp_from_unix
from mavlink.protocols.statustext import StatusTextChunker
from mavlink.streams import TOPICS_READ, TelemetryContext, make_table

INBOUND_BUDGET = 2000  # messages per link per poll; the rest wait for the next poll
PARAM_RESEND_S = 0.1  # a changed parameter goes out again on every link this much later (wall time)
TLOG_SENT = 3


class _Link:
    """One link's protocol state: socket, encoder (sequence numbers, signing), streams,
    mission transfer."""

    def __init__(self, config: LinkConfig, sysid: int, missions: dict, current_seq, log_source=None):
        self.config = config
        self.name = config.name
        self.udp = UdpLink(config)
        self.encoder = WIRE(None, sysid, COMPID)
        self.encoder.signing.link_id = config.link_id
        self.table = make_table(config.mode)
        self.missions = MissionProtocol(sysid, COMPID, missions, current_seq=current_seq)
        self.logs = LogProtocol(log_source)
        self.log_peer = None  # address of the last log request: replies go there


class MavlinkEndpoint(CommandHandlers, InputHandlers, MissionLogHandlers, ParamHandlers, SigningHandlers):
    """The endpoint's life cycle, its tick, inbound dispatch and outbound sends; what it does
    with each family of messages is in mavlink/handlers/."""

    name = "mavlink"
    rate_note = "every SITL edge (100 Hz); streams at their own rates"
    reads = (VehicleCommandAck, StatusText, Mission, MissionResult) + TOPICS_READ
    writes = (GcsHeartbeat, VehicleCommand, ManualControl, OffboardSetpoint, Mission, StatusText)

    def __init__(self, bus, params, links=("gcs", "api"), tlog=None, signing_key=None, *,
                 instance: int = 0, setup_signing_link: str | None = None, clock=time.time,
                 log_storage=None):
        self.bus, self.params = bus, params
        self._clock = clock
        self.sysid = self._sysid()
        self._missions: dict[int, Mission] = {}
        self.ctx = TelemetryContext(bus, params, self.sysid, COMPID)
        self.ctx.missions = self._missions
        configs = [c if isinstance(c, LinkConfig) else default_link_config(c, instance) for c in links]
        # The vehicle's flight logs: a storage folder, or anything with LogDirectory's methods.
        self.log_source = log_storage if hasattr(log_storage, "scan") else LogDirectory(log_storage)
        self.links = {c.name: _Link(c, self.sysid, self._missions, self._current_seq, self.log_source)
                      for c in configs}
        self.setup_signing_link = setup_signing_link
        self._init_signing(signing_key, clock)
        self.params_proto = ParamProtocol(params)
        self.commands = CommandBook()
        self._tlog = self._open_tlog(tlog)
        self._tlog_owned = isinstance(tlog, str)
        self._wall0_us = int(clock() * 1e6)
        self._param_changes: list[tuple[str, float]] = []  # (name, wall time of the change)
        params.observers.append(self._on_param_changed)
        self._subs = {t: bus.subscribe(t, maxlen=256) for t in
                      (VehicleCommandAck, StatusText, Mission, MissionResult)}
        for mt in TYPES:  # plans already on the bus (e.g. restored by the navigator)
            m = bus.latest(Mission)
            if m is not None and m.mission_type == mt:
                self._missions[mt] = m
        self._last_reached = -1
        self._statustext = StatusTextChunker()
        self._started = False
        self.now_us = 0
        self.counters = {"polls": 0, "rx_messages": 0, "rx_bad": 0, "rx_unknown": 0, "rx_unhandled": 0,
                         "rx_not_for_us": 0, "rx_own_echo": 0, "handler_errors": 0, "stream_errors": 0,
                         "poll_errors": 0, "commands_forwarded": 0, "commands_duplicate": 0,
                         "acks_sent": 0, "acks_unrouted": 0, "tx_encode_errors": 0, "offboard_refused": 0}
        self._refusal_texts: dict[str, int] = {}
        self._handlers = {
            "HEARTBEAT": self._on_heartbeat, "COMMAND_LONG": self._on_command_long,
            "COMMAND_INT": self._on_command_int, "SET_MODE": self._on_set_mode,
            "MISSION_SET_CURRENT": self._on_mission_set_current, "MANUAL_CONTROL": self._on_manual_control,
            "SET_POSITION_TARGET_LOCAL_NED": self._on_position_target, "PARAM_REQUEST_LIST": self._on_param_list,
            "PARAM_REQUEST_READ": self._on_param_read, "PARAM_SET": self._on_param_set,
            "TIMESYNC": self._on_timesync, "SETUP_SIGNING": self._on_setup_signing,
            "SET_ATTITUDE_TARGET": self._on_attitude_target,
        }
        for name in ("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_REQUEST_LIST",
                     "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK", "MISSION_CLEAR_ALL",
                     "MISSION_WRITE_PARTIAL_LIST"):
            self._handlers[name] = self._on_mission
        for name in ("LOG_REQUEST_LIST", "LOG_REQUEST_DATA", "LOG_REQUEST_END", "LOG_ERASE"):
            self._handlers[name] = self._on_log

    # ---- lifecycle ----------------------------------------------------------------------
    def start(self) -> None:
        started = []
        try:
            for ln in self.links.values():
                ln.udp.start()
                started.append(ln)
        except OSError:
            for ln in started:
                ln.udp.close()
            raise
        self._started = True

    def close(self) -> None:
        if self.signing.enabled:
            self._store_key()  # the newest timestamp survives a restart, as PX4 stores it on stop
        for ln in self.links.values():
            ln.udp.close()
        if hasattr(self.log_source, "close"):
            self.log_source.close()
        self._started = False
        if self._on_param_changed in self.params.observers:
            self.params.observers.remove(self._on_param_changed)
        if self._tlog is not None and self._tlog_owned:
            self._tlog.close()
        elif self._tlog is not None and hasattr(self._tlog, "flush"):
            self._tlog.flush()

    def __enter__(self) -> "MavlinkEndpoint":
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def stats(self) -> dict:
        out = dict(self.counters)
        for name, ln in self.links.items():
            for k, v in ln.udp.counters.items():
                out[f"{name}.{k}"] = v
            for k, v in ln.missions.counters.items():
                out[f"{name}.mission.{k}"] = v
            for k, v in ln.logs.counters.items():
                out[f"{name}.log.{k}"] = v
        for k, v in self.signing.counters.items():
            out[f"signing.{k}"] = v
        return out

    # ---- the tick -----------------------------------------------------------------------
    def poll(self, now_us: int) -> None:
        """Everything the endpoint does, at one tick boundary. Never raises."""
        try:
            self._poll(int(now_us))
        except Exception:  # last line of defence; handlers catch their own errors
            self.counters["poll_errors"] += 1

    def _poll(self, now_us: int) -> None:
        self.now_us = now_us
        self.counters["polls"] += 1
        ctx = self.ctx
        ctx.now_us = now_us
        ctx.wall_us = int(self._clock() * 1e6)
        ctx.reached_events = []
        if self.signing.enabled:
            self.signing.advance_clock(timestamp_from_unix(self._clock()))
            for ln in self.links.values():
                ln.encoder.signing.timestamp = max(ln.encoder.signing.timestamp, self.signing.timestamp)
        self._drain_bus_plans()
        # Changes made before this poll go out now; this poll's wait for the next one (PX4's
        # send_untransmitted on a later pass: MAVSDK's Failure plugin counts on two PARAM_VALUEs).
        # The re-send waits PARAM_RESEND_S of wall time too: a client still busy with the echo
        # (MAVSDK on a loaded machine) would take a re-send that comes at once as its answer.
        wall_s = ctx.wall_us * 1e-6  # the poll's one clock read
        param_due = [n for n, t in self._param_changes if wall_s - t >= PARAM_RESEND_S]
        self._param_changes = [(n, t) for n, t in self._param_changes if wall_s - t < PARAM_RESEND_S]
        for ln in self.links.values():
            for kind, obj, addr in ln.udp.drain(INBOUND_BUDGET):
                if kind == "bad":
                    self.counters["rx_bad"] += 1
                    continue
                self._inbound(ln, obj, addr, now_us)
        self._drain_bus_plans()  # plans published by our own uploads this poll
        self._send_acks(now_us)
        self._send_statustexts()
        for link_name, addr, pv in self.params_proto.tick():
            self._send(self.links[link_name], self._param_msg(pv), addr)
        # After this poll's answers: a client whose request is answered here has it done
        # before the re-send arrives, and hands the re-send to its change subscribers.
        self._send_param_changes(param_due)
        for ln in self.links.values():
            self._mission_outputs(ln, ln.missions.tick(now_us), now_us)
            for msg in ln.table.due(ctx, on_error=self._stream_error):
                self._send(ln, msg)
            if ln.logs.state != "idle":  # after the streams: a download never delays them
                self._send_logs(ln)

    def _stream_error(self, name, exc) -> None:
        self.counters["stream_errors"] += 1

    def inject(self, msg, now_us: int, link: str = "gcs", addr=("127.0.0.1", 14550)) -> None:
        """Handle `msg` as if it had just arrived on `link` (tlog replay). Never raises."""
        try:
            self.now_us = int(now_us)
            self._inbound(self.links[link], msg, addr, int(now_us))
        except Exception:
            self.counters["handler_errors"] += 1

    # ---- inbound ------------------------------------------------------------------------
    def _inbound(self, ln: _Link, m, addr, now_us: int) -> None:
        mtype = m.get_type()
        if mtype.startswith("UNKNOWN"):
            self.counters["rx_unknown"] += 1
            return
        frame = bytes(m.get_msgbuf())
        verdict = self.signing.check(frame, m.get_msgId(), m.get_srcSystem(), m.get_srcComponent())
        if verdict is not None:
            return  # counted by the signing state
        self.counters["rx_messages"] += 1
        self._log(frame, now_us, ln.config.link_id & 3)
        if m.get_srcSystem() == self.sysid and m.get_srcComponent() == COMPID:
            self.counters["rx_own_echo"] += 1
            return
        ln.udp.note_partner(addr)
        handler = self._handlers.get(mtype)
        if handler is None:
            self.counters["rx_unhandled"] += 1
            return
        try:
            handler(ln, m, addr, now_us)
        except Exception:
            self.counters["handler_errors"] += 1

    def _targets_us(self, m, allow_broadcast_system: bool = False) -> bool:
        """PX4's evaluate_target_ok: our sysid exactly, our compid or MAV_COMP_ID_ALL."""
        ok = (m.target_system == self.sysid or (allow_broadcast_system and m.target_system == 0)) and \
            m.target_component in (COMPID, 0)
        if not ok:
            self.counters["rx_not_for_us"] += 1
        return ok

    def _on_timesync(self, ln, m, addr, now_us):
        if m.tc1 == 0:  # a request: answer with our (simulated) time in ns
            self._send(ln, TimesyncExt(now_us * 1000, m.ts1, m.get_srcSystem(), m.get_srcComponent()), addr)

    # ---- bus -> links -------------------------------------------------------------------
    def _status(self, text: str, severity: int = 6) -> None:
        """Our own STATUSTEXT goes through the bus (the logger records it), then out."""
        self.bus.publish(StatusText(timestamp_us=self.now_us, text=text, severity=severity))

    def _send_statustexts(self) -> None:
        for st in self._subs[StatusText].drain():
            for sev, chunk, sid, i in self._statustext.chunks(st.text, st.severity):
                for ln in self.links.values():
                    self._send(ln, MAV.MAVLink_statustext_message(sev, chunk, sid, i))

    # ---- outbound -----------------------------------------------------------------------
    def _send(self, ln: _Link, msg, addr=None, record: bool = True) -> None:
        enc = ln.encoder
        try:
            buf = msg.pack(enc)
        except Exception:
            self.counters["tx_encode_errors"] += 1
            return
        enc.seq = (enc.seq + 1) % 256
        ln.udp.send(buf, addr)
        if record:
            self._log(buf, self.now_us, TLOG_SENT)

    def _log(self, frame: bytes, now_us: int, link: int) -> None:
        """tlog time = wall clock at start + simulated time; the two low bits say where the
        frame came from (the link id) or 3 for what we sent, as MAVProxy marks its tlogs."""
        if self._tlog is not None:
            try:
                self._tlog.write(frame, self._wall0_us + now_us, link)
            except Exception:
                pass

    @staticmethod
    def _open_tlog(tlog):
        if tlog is None or not isinstance(tlog, str):
            return tlog
        from mavlink.tlog import TlogWriter
        return TlogWriter(tlog)

    def _sysid(self) -> int:
        try:
            return int(self.params.get("MAV_SYS_ID"))
        except Exception:
            return 1
