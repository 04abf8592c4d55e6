"""The pure state machines on their own (no sockets): mission transfer edge cases, the
command book, byte-exact INT32 parameters, STATUSTEXT chunking."""
import math
import struct

from flightstack.params import INT32, Param, ParamStore
from flightstack.topics import Mission, StatusText
from mavlink.dialect import MAV, WIRE, ParamValueRaw, payload_bytes
from mavlink.protocols.command import CommandBook, command_int_params
from mavlink.protocols.mission import MissionProtocol, Publish, Reply, Text
from mavlink.protocols.params import ParamProtocol, decode, encode

from mav_harness import square


def _ok_validator(items, mission_type, params, home, fence=()):
    return 0, ""


def _proto(missions=None):
    return MissionProtocol(1, 1, {} if missions is None else missions, validator=_ok_validator)


def _count(n, mt=0):
    m = MAV.MAVLink_mission_count_message(1, 1, n, mt)
    m._header.srcSystem, m._header.srcComponent = 255, 190
    return m


def test_capacity_and_empty_upload():
    p = _proto()
    out = p.handle(_count(501), (255, 190), ("h", 1), 0)
    assert isinstance(out[0], Reply) and out[0].msg.type == 4  # NO_SPACE
    out = p.handle(_count(9, 2), (255, 190), ("h", 1), 0)
    assert out[0].msg.type == 4  # rally holds 8 (PX4 dataman)
    out = p.handle(_count(0, 1), (255, 190), ("h", 1), 0)
    assert isinstance(out[0], Publish) and out[0].mission.items == () and out[1].msg.type == 0


def test_duplicate_count_rerequests_first_item_and_timeouts():
    p = _proto()
    out = p.handle(_count(3), (255, 190), ("h", 1), 0)
    assert out[0].msg.get_type() == "MISSION_REQUEST_INT" and out[0].msg.seq == 0
    out = p.handle(_count(3), (255, 190), ("h", 1), 100_000)  # our request was lost: ask again
    assert out[0].msg.seq == 0
    assert p.tick(200_000) == [] and p.tick(360_000)[0].msg.seq == 0  # 250 ms re-request
    out = p.tick(5_200_000)
    assert out[0].msg.get_type() == "MISSION_ACK" and out[0].msg.type == 15
    assert isinstance(out[1], Text) and "nothing stored" in out[1].text
    assert p.t.state == "idle"


def test_other_gcs_cannot_hijack_an_upload():
    p = _proto()
    p.handle(_count(2), (255, 190), ("a", 1), 0)
    it = square(1)[0]
    m = MAV.MAVLink_mission_item_int_message(1, 1, 0, it.frame, it.command, 1, 1, 0, 0, 0, 0, it.x, it.y, it.z, 0)
    assert p.handle(m, (245, 190), ("b", 2), 10) == []  # not the partner: ignored
    assert p.t.seq == 0
    out = p.handle(_count(2), (245, 190), ("b", 2), 20)
    assert out[0].msg.type == 1 and out[0].addr == ("b", 2)  # busy


def test_download_serves_the_stored_plan():
    items = tuple(square(2))
    p = _proto({0: Mission(0, 0, items, 1234)})
    out = p.handle(MAV.MAVLink_mission_request_list_message(1, 1, 0), (255, 190), ("h", 1), 0)
    assert out[0].msg.count == 3 and out[0].msg.opaque_id == 1234
    out = p.handle(MAV.MAVLink_mission_request_int_message(1, 1, 2, 0), (255, 190), ("h", 1), 1)
    assert out[0].msg.seq == 2 and out[0].msg.x == items[2].x
    out = p.handle(MAV.MAVLink_mission_request_int_message(1, 1, 7, 0), (255, 190), ("h", 1), 2)
    assert out[0].msg.type == 13  # INVALID_SEQUENCE


def test_command_book():
    b = CommandBook()
    nan = math.nan
    params = (1.0, 0.0, nan, nan, nan, nan, nan)
    assert b.on_command("gcs", ("h", 1), 255, 190, 400, params, 0, 0)[0] == "forward"
    assert b.on_command("gcs", ("h", 1), 255, 190, 400, params, 1, 1000)[0] == "drop"  # still pending
    o = b.on_ack(400, 255, 190, 0, 0, 2000)
    assert (o.link, o.addr) == ("gcs", ("h", 1))
    verdict, o = b.on_command("api", ("h", 2), 255, 190, 400, params, 2, 3000)
    assert verdict == "resend" and o.result == 0 and o.link == "api"
    assert b.on_command("gcs", ("h", 1), 255, 190, 400, params, 0, 4000)[0] == "forward"  # conf 0: new
    assert b.on_ack(400, 1, 1, 0, 0, 5000) is None  # nobody asked
    p = command_int_params(6, 1, 2, 3, 4, 473977420, 85455940, 10.0)
    assert abs(p[4] - 47.397742) < 1e-12 and p[6] == 10.0
    p = command_int_params(1, 0, 0, 0, 0, 2**31 - 1, 2**31 - 1, 0.0)
    assert math.isnan(p[4]) and math.isnan(p[5])


def test_int32_bit_patterns_survive_exactly():
    """-4194305 is 0xFFBFFFFF: a signalling-NaN pattern a Python float would quieten."""
    store = ParamStore([Param("TEST_WIDE", INT32, 0, -2**31, 2**31 - 1)])
    proto = ParamProtocol(store)
    for v in (-4194305, 2139095041, -1, 0, 121212):
        raw = struct.pack("<i", v)
        echo, refusal, _ = proto.set("TEST_WIDE", raw, 6)
        assert refusal is None and store.get("TEST_WIDE") == v and echo.raw == raw
        frame = ParamValueRaw(b"TEST_WIDE", echo.raw, 6, 1, 0).pack(WIRE(None, 1, 1))
        back = WIRE(None, 0, 0).parse_buffer(frame)[0]
        assert payload_bytes(back, 4) == raw
    assert decode(store, "TEST_WIDE", encode(store, "TEST_WIDE").raw) == 121212


def test_long_statustext_is_chunked(harness):
    c = harness.client()
    harness.step(2)
    text = "Preflight Fail: " + "x" * 90  # 106 characters
    harness.bus.publish(StatusText(harness.now_us, text, 4))
    harness.step(2)
    chunks = []
    while (m := c.conn.recv_match(type="STATUSTEXT", blocking=True, timeout=0.3)) is not None:
        chunks.append(m)
    assert [m.chunk_seq for m in chunks] == [0, 1, 2] and len({m.id for m in chunks}) == 1 and chunks[0].id != 0
    assert "".join(m.text for m in chunks) == text and all(m.severity == 4 for m in chunks)


def test_bus_mission_updates_the_served_copy(harness):
    items = tuple(square(3))
    harness.bus.publish(Mission(0, 0, items, 55))  # e.g. the navigator restoring its stored plan
    harness.step(1)
    assert harness.ep._missions[0].items == items


def test_tlog_marks_direction(tmp_path):
    from mavlink.tlog import read_tlog
    from mav_harness import Harness
    path = str(tmp_path / "flight.tlog")
    h = Harness()
    h.ep.close()
    h.ep = type(h.ep)(h.bus, h.params, links=(h.gcs_cfg, h.api_cfg), tlog=path)
    h.ep.start()
    try:
        c = h.client()
        h.step(5)
        c.connect(2)
        c.conn.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)

        def acked():
            h.step()
            return any(x.command == 400 for x in h.stack.commands)
        assert h.run_until(acked, 30)
        h.step(2)
    finally:
        h.close()
    seen = {}
    for _, m in read_tlog(path):
        seen.setdefault(m.get_type(), set()).add(getattr(m, "_link", None))
    assert seen["COMMAND_LONG"] == {0} and seen["HEARTBEAT"] >= {0, 3}  # theirs on link 0, ours 3
    assert seen["COMMAND_ACK"] == {3}
