"""Fuzz: 12 000 random, truncated, corrupted and valid-CRC-random-payload frames at both
links. Nothing but counters change, poll() never raises, heartbeats keep their 1 Hz."""
import socket
import struct

import numpy as np

from flightstack.topics import Mission
from mavlink.dialect import MAV, WIRE

N_PER_LINK = 6000
BATCH = 200


def x25(data: bytes, extra: int) -> int:
    crc = MAV.x25crc(data)
    crc.accumulate(bytes([extra]))
    return crc.crc


def valid_frames(rng, n):
    """Real messages (what the truncated/corrupted ones start from)."""
    enc = WIRE(None, 200, 7)
    msgs = [MAV.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3),
            MAV.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0),
            MAV.MAVLink_mission_count_message(1, 1, 5, 0),
            MAV.MAVLink_param_set_message(1, 1, b"SYS_FAILURE_EN", 1.0, 9),
            MAV.MAVLink_mission_clear_all_message(1, 1, 255),
            MAV.MAVLink_set_mode_message(1, 1, 4 << 16 | 4 << 24)]
    return [msgs[rng.integers(len(msgs))].pack(enc) for _ in range(n)]


def random_payload_frame(rng, classes):
    """A frame whose CRC is right for a random message id but whose payload is noise."""
    cls = classes[rng.integers(len(classes))]
    full = cls.unpacker.size
    plen = int(rng.integers(1, full + 1))
    payload = rng.bytes(plen)
    sysid, compid = int(rng.integers(2, 256)), int(rng.integers(0, 256))  # never claims to be us
    if rng.random() < 0.8:  # MAVLink 2
        mid = cls.id
        hdr = struct.pack("<BBBBBBBHB", 0xFD, plen, 0, 0, int(rng.integers(256)), sysid, compid,
                          mid & 0xFFFF, mid >> 16)
    else:
        if cls.id > 255:
            return rng.bytes(20)
        plen = full
        payload = rng.bytes(plen)
        hdr = struct.pack("<BBBBBB", 0xFE, plen, int(rng.integers(256)), sysid, compid, cls.id)
    body = hdr + payload
    return body + struct.pack("<H", x25(body[1:], cls.crc_extra))


def fuzz_frames(rng, n):
    classes = [c for c in MAV.mavlink_map.values() if hasattr(c, "unpacker")]
    good = valid_frames(rng, n)
    out = []
    for i in range(n):
        kind = i % 6
        if kind == 0:
            out.append(rng.bytes(int(rng.integers(1, 300))))
        elif kind == 1:  # truncated real frame
            f = good[i]
            out.append(f[:int(rng.integers(1, len(f)))])
        elif kind == 2:  # bad CRC
            f = bytearray(good[i])
            f[-1] ^= 0xFF
            out.append(bytes(f))
        elif kind == 3:  # wrong length / bad incompat flags / bogus signature flag
            f = bytearray(good[i])
            f[1 + int(rng.integers(0, 2))] ^= int(rng.integers(1, 256))  # always a different byte
            out.append(bytes(f))
        elif kind == 4:
            out.append(random_payload_frame(rng, classes))
        else:  # several random-payload frames and garbage in one datagram
            out.append(random_payload_frame(rng, classes) + rng.bytes(int(rng.integers(0, 40)))
                       + random_payload_frame(rng, classes))
    return out


def test_fuzz_both_links(harness):
    h = harness
    mission = Mission(0, 0, (), 0)
    h.bus.publish(mission)
    watch_gcs, watch_api = h.client(), h.client("api")
    h.step(5)
    params_before = h.params.values()
    status_before = h.stack.status
    mission_sub = h.bus.subscribe(Mission)
    rng = np.random.default_rng(2024)
    frames = {name: fuzz_frames(rng, N_PER_LINK) for name in ("gcs", "api")}
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    ports = {"gcs": h.gcs_cfg.bind_port, "api": h.api_cfg.bind_port}
    hb = {"gcs": 0, "api": 0}
    t0 = h.now_us
    for start in range(0, N_PER_LINK, BATCH):
        for name in ("gcs", "api"):
            for f in frames[name][start:start + BATCH]:
                tx.sendto(f, ("127.0.0.1", ports[name]))
        want = start + BATCH
        h.run_until(lambda want=want: all(h.ep.links[n].udp.counters["rx_datagrams"] >= want for n in ports), 10)
        h.step(30)  # 0.3 s of sim time per batch: ~9 s in all
        for name, c in (("gcs", watch_gcs), ("api", watch_api)):
            while (m := c.conn.recv_match(blocking=False)) is not None:
                hb[name] += m.get_type() == "HEARTBEAT"
    tx.close()
    elapsed_s = (h.now_us - t0) / 1e6
    st = h.ep.stats()
    for name in ports:
        assert st[f"{name}.rx_datagrams"] == N_PER_LINK  # every datagram was looked at
        assert abs(hb[name] - elapsed_s) <= 1.01, (name, hb[name], elapsed_s)  # 1 Hz throughout
    assert elapsed_s > 8
    assert st["rx_bad"] > 4000 and st["rx_unknown"] + st["rx_not_for_us"] + st["rx_unhandled"] > 0
    assert st["poll_errors"] == 0 and st["handler_errors"] == 0
    # nothing but counters changed
    assert h.params.values() == params_before
    assert len(mission_sub) == 0 and h.ep._missions[0] is mission
    assert h.stack.status.arming_state == status_before.arming_state
    assert h.stack.status.nav_state == status_before.nav_state
    assert h.stack.commands == []
    # and the endpoint still works
    h.run_background(4.0)
    watch_gcs.connect(2)
    assert watch_gcs.param_get("SYS_FAILURE_EN") == 0
