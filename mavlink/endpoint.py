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

import math
import os
import time


from flightstack import mav_enums as mav
from flightstack.lib.rotation import quat_to_euler
from flightstack.topics import (ArmingState, GcsHeartbeat, HomePosition, ManualControl, Mission, MissionResult,
                                OffboardSetpoint, StatusText, VehicleCommand, VehicleCommandAck, VehicleState,
                                VehicleStatus)
from mavlink.dialect import (MAV, MSG_ID_PROTOCOL_VERSION, WIRE, LogDataRaw, ParamValueRaw, TimesyncExt,
                             param_set_raw_value, text_of)
from mavlink.link import LinkConfig, UdpLink, default_link_config
from mavlink.protocols.command import CommandBook, command_int_params
from mavlink.protocols.log import LogDataOut, LogDirectory, LogProtocol
from mavlink.protocols.mission import TYPES, MissionProtocol, Publish, Reply, Text
from mavlink.protocols.offboard import OffboardRefusal, position_target
from mavlink.protocols.params import ParamProtocol, Refusal, encode
from mavlink.protocols.signing import (SigningState, key_record, load_key, load_key_file,
                                       timestamp_from_unix)
from mavlink.streams import TOPICS_READ, TelemetryContext, make_table

COMPID = 1
ACCEPTED, DENIED, UNSUPPORTED, FAILED = (mav.RESULT_ACCEPTED, mav.RESULT_DENIED, mav.RESULT_UNSUPPORTED,
                                         mav.RESULT_FAILED)
CMD_REQUEST_MESSAGE, CMD_REQUEST_PROTOCOL_VERSION, CMD_REQUEST_AUTOPILOT_CAPABILITIES = 512, 519, 520
CMD_DO_SET_MODE, CMD_DO_SET_MISSION_CURRENT = 176, 224
INBOUND_BUDGET = 2000  # messages per link per poll; the rest wait for the next poll
PARAM_RESEND_S = 0.1  # a changed parameter goes out again on every link this much later (wall time)
STATUSTEXT_LEN = 50
TLOG_SENT = 3
# LOG_ENTRY / LOG_DATA per link per loop pass (PX4 bounds each pass of its log handler the
# same way; 128 = one MAVSDK chunk); the streams of a tick go out first.
LOG_MESSAGES_PER_PASS = 128
OFFBOARD_TEXT_GAP_US = 2_000_000


def _is_hex_key(text: str) -> bool:
    try:
        return len(bytes.fromhex(text)) == 32 and not os.path.exists(text)
    except ValueError:
        return False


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


class MavlinkEndpoint:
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
        # A key file (PX4's 40-byte record, hex, or a passphrase) is also where SETUP_SIGNING
        # stores a new key; a file that does not exist yet means "no key provisioned".
        self._key_path = signing_key if isinstance(signing_key, str) and not _is_hex_key(signing_key) else None
        self.signing = SigningState()
        if signing_key is not None:
            key, ts = load_key_file(signing_key) if self._key_path else (load_key(signing_key), 0)
            if key is not None:
                self.signing.set_key(key, max(ts, timestamp_from_unix(clock())))
                self._apply_signing()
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
        self._statustext_id = 0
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
        self._send_param_changes(param_due)
        for link_name, addr, pv in self.params_proto.tick():
            self._send(self.links[link_name], self._param_msg(pv), addr)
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

    def _on_heartbeat(self, ln, m, addr, now_us):
        if m.type == mav.TYPE_GCS:
            self.bus.publish(GcsHeartbeat(timestamp_us=now_us, system_id=m.get_srcSystem(),
                                          component_id=m.get_srcComponent()))

    def _on_command_long(self, ln, m, addr, now_us):
        if self._command_targets_us(m):
            params = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7)
            self._command(ln, addr, m, int(m.command), params, int(m.confirmation), 0, now_us)

    def _on_command_int(self, ln, m, addr, now_us):
        if self._command_targets_us(m):
            params = command_int_params(int(m.frame), m.param1, m.param2, m.param3, m.param4, m.x, m.y, m.z)
            self._command(ln, addr, m, int(m.command), params, 0, int(m.frame), now_us)

    def _command_targets_us(self, m) -> bool:
        if m.command in (CMD_REQUEST_PROTOCOL_VERSION, CMD_REQUEST_AUTOPILOT_CAPABILITIES):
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
        if command == CMD_REQUEST_MESSAGE:
            msg_id = int(params[0]) if math.isfinite(params[0]) else -1
            if msg_id == MAV.MAVLINK_MSG_ID_MESSAGE_INTERVAL:
                return self._message_interval(ln, params[1])
            return self._request_message(ln, msg_id)
        if command == CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            return self._request_message(ln, MAV.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        if command == CMD_REQUEST_PROTOCOL_VERSION:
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
        self.commands.on_command(ln.name, addr, src[0], src[1], CMD_DO_SET_MODE, params, 0, now_us)
        self._publish_command(CMD_DO_SET_MODE, params, src, 0, 0, now_us)

    def _on_mission_set_current(self, ln, m, addr, now_us):
        if not (m.target_system == self.sysid and m.target_component in (COMPID, 190, 0)):
            self.counters["rx_not_for_us"] += 1
            return
        mission = self._missions.get(0)
        if mission is None or not 0 <= m.seq < len(mission.items):
            self._status(f"WPM: WP CURR CMD: Not in list (item {m.seq})", 2)
            return
        params = (float(m.seq),) + (math.nan,) * 6
        src = (m.get_srcSystem(), m.get_srcComponent())
        self.commands.on_command(ln.name, addr, src[0], src[1], CMD_DO_SET_MISSION_CURRENT, params, 0, now_us)
        self._publish_command(CMD_DO_SET_MISSION_CURRENT, params, src, 0, 0, now_us)

    def _on_manual_control(self, ln, m, addr, now_us):
        if m.target != self.sysid:
            self.counters["rx_not_for_us"] += 1
            return

        def unit(v, lo):
            return max(lo, min(1.0, float(v) / 1000.0))
        self.bus.publish(ManualControl(timestamp_us=now_us, x=unit(m.x, -1.0), y=unit(m.y, -1.0),
                                       z=unit(m.z, 0.0), r=unit(m.r, -1.0)))

    def _on_position_target(self, ln, m, addr, now_us):
        if not self._targets_us(m):
            return
        state = self.bus.latest(VehicleState)
        sp = position_target(now_us, m.type_mask, m.coordinate_frame, (m.x, m.y, m.z), (m.vx, m.vy, m.vz),
                             m.yaw, m.yaw_rate, None if state is None else state.p_N,
                             None if state is None else float(quat_to_euler(state.q_NB)[2]))
        if isinstance(sp, OffboardRefusal):
            self._offboard_refused(sp, now_us)
        else:
            self.bus.publish(sp)

    def _on_attitude_target(self, ln, m, addr, now_us):
        if self._targets_us(m):  # the NMPC plans thrusts and posture itself: no attitude/rate input
            self._offboard_refused(OffboardRefusal("attitude/rate unsupported"), now_us)

    def _offboard_refused(self, r, now_us: int) -> None:
        """A STATUSTEXT per reason at most every 2 s: a 20 Hz stream of bad setpoints is one warning."""
        self.counters["offboard_refused"] += 1
        if now_us - self._refusal_texts.get(r.reason, -OFFBOARD_TEXT_GAP_US) >= OFFBOARD_TEXT_GAP_US:
            self._refusal_texts[r.reason] = now_us
            self._status(r.text, 4)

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

    def _on_param_list(self, ln, m, addr, now_us):
        if self._targets_us(m):
            self.params_proto.request_list(ln.name, addr)

    def _on_param_read(self, ln, m, addr, now_us):
        if not self._targets_us(m):
            return
        r = self.params_proto.read(text_of(m.param_id), int(m.param_index))
        if isinstance(r, Refusal):
            self._status(r.text, r.severity)
        else:
            self._send(ln, self._param_msg(r), addr)

    def _on_param_set(self, ln, m, addr, now_us):
        if not self._targets_us(m):
            return
        value, refusal, changed = self.params_proto.set(text_of(m.param_id), param_set_raw_value(m),
                                                        int(m.param_type))
        if refusal is not None:
            self._status(refusal.text, refusal.severity)
        if value is None:
            return
        if changed:  # PX4: the echo now, to the sender; every link hears it a poll later
            self._send(ln, self._param_msg(value), addr)
        else:  # unchanged or refused: echo what we hold
            for other in self.links.values():
                self._send(other, self._param_msg(value))

    def _on_param_changed(self, name, value) -> None:
        self._param_changes.append((name, self.ctx.wall_us * 1e-6))

    def _on_timesync(self, ln, m, addr, now_us):
        if m.tc1 == 0:  # a request: answer with our (simulated) time in ns
            self._send(ln, TimesyncExt(now_us * 1000, m.ts1, m.get_srcSystem(), m.get_srcComponent()), addr)

    def _on_setup_signing(self, ln, m, addr, now_us):
        """PX4 (as the MAVLink spec): on any link (or only the one named), refused while
        armed; with a key active only a correctly signed one gets here at all."""
        if (self.setup_signing_link is not None and ln.name != self.setup_signing_link) \
                or m.target_system != self.sysid:
            self.counters["rx_not_for_us"] += 1
            return
        st = self.ctx.latest(VehicleStatus)
        if st is not None and st.arming_state == ArmingState.ARMED:
            self._status("SETUP_SIGNING refused: vehicle is armed", 4)
            return
        key = bytes(m.secret_key)
        self.signing.set_key(key, int(m.initial_timestamp))
        self._apply_signing()
        if not self._store_key():
            self._status("MAVLink signing key could not be stored", 3)
        self._status("MAVLink signing " + ("enabled" if self.signing.enabled else "disabled"), 5)

    def _store_key(self) -> bool:
        """Key and timestamp to the key file, atomically (temp file, fsync, rename)."""
        if not self._key_path:
            return True
        tmp = self._key_path + ".tmp"
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
            with os.fdopen(fd, "wb") as f:
                f.write(key_record(self.signing.key, self.signing.timestamp))
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self._key_path)
            return True
        except OSError:
            return False

    def _apply_signing(self) -> None:
        for ln in self.links.values():
            s = ln.encoder.signing
            s.secret_key = self.signing.key
            s.sign_outgoing = self.signing.enabled
            s.timestamp = max(s.timestamp, self.signing.timestamp)

    # ---- bus -> links -------------------------------------------------------------------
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

    def _status(self, text: str, severity: int = 6) -> None:
        """Our own STATUSTEXT goes through the bus (the logger records it), then out."""
        self.bus.publish(StatusText(timestamp_us=self.now_us, text=text, severity=severity))

    def _send_statustexts(self) -> None:
        for st in self._subs[StatusText].drain():
            raw = str(st.text).encode("ascii", errors="replace")
            chunks = [raw[i:i + STATUSTEXT_LEN] for i in range(0, max(len(raw), 1), STATUSTEXT_LEN)]
            if len(chunks) > 1:
                self._statustext_id = self._statustext_id % 65535 + 1
                if len(chunks[-1]) == STATUSTEXT_LEN:
                    chunks.append(b"")  # the terminating chunk
            sid = self._statustext_id if len(chunks) > 1 else 0
            sev = max(0, min(7, int(st.severity)))
            for i, c in enumerate(chunks):
                for ln in self.links.values():
                    self._send(ln, MAV.MAVLink_statustext_message(sev, c, sid, i))

    def _send_param_changes(self, changed: list[str]) -> None:
        for name in dict.fromkeys(changed):
            if name in self.params:
                pv = encode(self.params, name)
                for ln in self.links.values():
                    self._send(ln, self._param_msg(pv))

    @staticmethod
    def _param_msg(pv):
        return ParamValueRaw(pv.name.encode("ascii"), pv.raw, pv.type, pv.count, pv.index)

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
