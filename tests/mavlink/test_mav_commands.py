"""Command protocol: every command ACKed to the sysid/compid (and address) that asked,
retransmissions idempotent, the endpoint's own commands (REQUEST_MESSAGE,
SET_MESSAGE_INTERVAL), and the other inbound messages that become topics."""
import math
import struct

import numpy as np

from flightstack.topics import GcsHeartbeat, ManualControl, Mission, MissionItem, OffboardSetpoint
from mavlink.dialect import ProtocolVersion, payload_bytes
from mavlink.streams.info import CAPABILITIES


def _ack(c, command, timeout=2.0):
    return c.recv(lambda m: m.get_type() == "COMMAND_ACK" and m.command == command, timeout)


def test_ack_goes_to_the_asker(running):
    mavproxy = running.client(sysid=255, compid=230)
    mavsdk = running.client("api", sysid=245, compid=190)
    qgc_like = running.client(out=True, sysid=254, compid=190)  # writes first, from its own port
    for c in (mavproxy, mavsdk, qgc_like):
        c.connect(5)
    assert mavsdk.command(400, 1) == 0
    assert mavproxy.command(400, 0) == 0
    assert qgc_like.command(31000) == 3  # unknown -> UNSUPPORTED from the commander
    # nobody got somebody else's ACK
    assert _ack(mavproxy, 31000, 0.5) is None and _ack(qgc_like, 400, 0.5) is None
    cmds = [(c.command, c.source_system, c.source_component) for c in running.stack.commands]
    assert (400, 245, 190) in cmds and (400, 255, 230) in cmds and (31000, 254, 190) in cmds


def test_ack_fields_and_nan_params(running):
    c = running.client(sysid=255, compid=190)
    c.connect(5)
    c.conn.mav.command_long_send(1, 1, 22, 0, *([math.nan] * 7))
    ack = _ack(c, 22)
    assert (ack.result, ack.target_system, ack.target_component) == (0, 255, 190)
    cmd = running.stack.commands[-1]
    assert cmd.command == 22 and math.isnan(cmd.param7)  # NaN altitude arrives as NaN


def test_retransmission_is_idempotent(harness):
    c = harness.client(sysid=255, compid=190)
    harness.step(110)
    c.connect(2)
    udp = harness.ep.links["gcs"].udp
    c.conn.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    c.conn.mav.command_long_send(1, 1, 400, 1, 1, 0, 0, 0, 0, 0, 0)  # retry before the answer
    # both copies queued before any poll (waits in wall time, never steps): one poll sees both
    # (counted by type: the client's heartbeats arrive on the same link)
    assert harness.run_until(lambda: udp.pending_of("COMMAND_LONG") >= 2, 30)
    harness.step(2)
    c.conn.mav.command_long_send(1, 1, 400, 2, 1, 0, 0, 0, 0, 0, 0)  # retry after the answer
    assert harness.run_until(lambda: udp.pending_of("COMMAND_LONG") >= 1, 30)
    harness.step(2)
    acks = []
    while (m := c.recv(lambda m: m.get_type() == "COMMAND_ACK", 0.3)) is not None:
        acks.append(m)
    assert [a.result for a in acks] == [0, 0]  # the first answer, then the cached one
    assert [x.command for x in harness.stack.commands].count(400) == 1
    assert harness.ep.counters["commands_duplicate"] == 2


def test_command_int_converts_lat_lon(running):
    c = running.client()
    c.connect(5)
    c.conn.mav.command_int_send(1, 1, 6, 192, 0, 0, -1, 1, 0, math.nan, 473980000, 85460000, 510.0)
    assert _ack(c, 192).result == 0
    cmd = running.stack.commands[-1]
    assert cmd.frame == 6 and abs(cmd.param5 - 47.398) < 1e-9 and abs(cmd.param6 - 8.546) < 1e-9
    assert cmd.param7 == 510.0 and cmd.param2 == 1 and math.isnan(cmd.param4)


def test_set_mode_message_and_mission_set_current(running):
    c = running.client(sysid=255, compid=230)
    c.connect(5)
    c.conn.mav.set_mode_send(1, 1, (4 << 16) | (4 << 24))
    ack = _ack(c, 176)
    assert ack.result == 0 and ack.target_component == 230
    cmd = [x for x in running.stack.commands if x.command == 176][-1]
    assert (cmd.param1, cmd.param2, cmd.param3) == (1, 4, 4)
    assert c.recv(lambda m: m.get_type() == "HEARTBEAT" and c.mode() == "MISSION", 3) is not None
    items = tuple(MissionItem(seq=i, frame=6, command=16, x=473977420 + i, y=85455940, z=10) for i in range(3))
    running.bus.publish(Mission(running.now_us, 0, items, 7))
    c.conn.mav.mission_set_current_send(1, 1, 2)
    assert running.run_until(lambda: any(x.command == 224 and x.param1 == 2 for x in running.stack.commands), 30)
    c.conn.mav.mission_set_current_send(1, 1, 9)  # not in the list: refused with a STATUSTEXT
    assert c.recv(lambda m: m.get_type() == "STATUSTEXT" and "Not in list" in m.text, 2) is not None
    assert not any(x.command == 224 and x.param1 == 9 for x in running.stack.commands)


def test_autopilot_version_and_protocol_version(running):
    c = running.client()
    c.connect(5)
    av = c.request_message(148, timeout_s=2)
    want = 1 | 2 | 4 | 8 | 16 | 128 | 8192 | 16384 | 32768
    assert av.capabilities == CAPABILITIES == want
    assert av.flight_sw_version >> 24 == 1 and av.flight_sw_version & 0xFF == 255
    pv = c.request_message(300, timeout_s=2)
    assert ProtocolVersion.decode_payload(payload_bytes(pv, 22)) == \
        {"version": 200, "min_version": 100, "max_version": 200}
    c.conn.mav.command_long_send(1, 1, 520, 0, 1, 0, 0, 0, 0, 0, 0)  # legacy REQUEST_AUTOPILOT_CAPABILITIES
    assert c.recv(lambda m: m.get_type() == "AUTOPILOT_VERSION", 2) is not None
    assert _ack(c, 520).result == 0
    assert c.command(512, 12345) == 3  # unknown message id: UNSUPPORTED


def test_set_message_interval_is_per_link(running):
    gcs, api = running.client(), running.client("api")
    gcs.connect(5)
    api.connect(5)
    assert gcs.command(511, 375, 50_000) == 0  # ACTUATOR_OUTPUT_STATUS at 20 Hz, GCS link only
    assert gcs.command(511, 0, 100_000) == 2  # HEARTBEAT stays at 1 Hz
    from flightstack.topics import ActuatorMotors
    for _ in range(60):
        t = running.now_us
        running.bus.publish(ActuatorMotors(t, np.full(4, 14.7), np.array([0.5, 0.5, math.nan, 0.5]),
                                           np.array([1500, 1500, math.nan, 1500.0])))
        running.run_until(lambda t=t: running.now_us > t, 30)
    m = gcs.recv(lambda m: m.get_type() == "ACTUATOR_OUTPUT_STATUS", 2)
    assert m is not None and m.active == 4 and m.actuator[:4] == [1500.0, 1500.0, 900.0, 1500.0]
    assert api.recv(lambda m: m.get_type() == "ACTUATOR_OUTPUT_STATUS", 0.5) is None
    mi = gcs.request_message(244, 375)
    assert (mi.message_id, mi.interval_us) == (375, 50_000)


def test_timesync_answered(running):
    c = running.client()
    c.connect(5)
    c.conn.mav.timesync_send(0, 123456789)
    m = c.recv(lambda m: m.get_type() == "TIMESYNC" and m.ts1 == 123456789, 2)
    assert m is not None and m.tc1 > 0
    tgt = struct.unpack("<BB", payload_bytes(m, 18)[16:18])
    assert tgt == (255, 190)


def test_inbound_topics(running):
    c = running.client(sysid=255, compid=190)
    hb_sub = running.bus.subscribe(GcsHeartbeat)
    c.connect(5)
    assert running.run_until(lambda: len(hb_sub) > 0, 30)
    hb = running.bus.latest(GcsHeartbeat)
    assert (hb.system_id, hb.component_id) == (255, 190)
    c.conn.mav.manual_control_send(1, 500, -1000, 800, 250, 0)
    assert running.run_until(lambda: running.bus.latest(ManualControl) is not None, 30)
    mc = running.bus.latest(ManualControl)
    assert (mc.x, mc.y, mc.z, mc.r) == (0.5, -1.0, 0.8, 0.25)
    # position only (ignore velocity, acceleration, yaw rate), LOCAL_NED
    c.conn.mav.set_position_target_local_ned_send(0, 1, 1, 1, 0b0000_1101_1111_1000 & ~1024, 5, 6, -7,
                                                  0, 0, 0, 0, 0, 0, 0.5, 0)
    assert running.run_until(lambda: running.bus.latest(OffboardSetpoint) is not None, 30)
    sp = running.bus.latest(OffboardSetpoint)
    assert list(sp.p_N) == [5, 6, -7] and np.isnan(sp.v_N).all() and sp.yaw_rad == 0.5


def test_bad_offboard_setpoints_are_not_published_and_warned_once(running):
    """NaN in a used field and SET_ATTITUDE_TARGET: no OffboardSetpoint, one STATUSTEXT per
    reason for a 20 Hz stream of them, and the endpoint keeps serving."""
    c = running.client(sysid=245, compid=190)
    c.connect(5)
    sub = running.bus.subscribe(OffboardSetpoint)
    for _ in range(10):
        c.conn.mav.set_position_target_local_ned_send(0, 1, 1, 1, 0b1001_1111_1000, float("nan"), 0, -5,
                                                      0, 0, 0, 0, 0, 0, 0, 0)
        c.conn.mav.set_attitude_target_send(0, 1, 1, 128, [1, 0, 0, 0], 0, 0, 0.2, 0.5)
    texts = []
    while (m := c.recv(lambda m: m.get_type() == "STATUSTEXT" and "Offboard ignored" in m.text, 1.0)):
        texts.append(m.text)
    assert sorted(texts) == ["Offboard ignored: attitude/rate unsupported", "Offboard ignored: x is nan"]
    assert running.ep.counters["offboard_refused"] == 20 and len(sub) == 0
    assert running.ep.counters["handler_errors"] == 0 and c.param_get_raw("SYS_FAILURE_EN") is not None
