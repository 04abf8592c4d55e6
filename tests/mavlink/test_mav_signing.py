"""MAVLink 2 signing: with a key, unsigned and badly signed frames (other than PX4's
allow-list) are dropped and counted, replays are refused, signed commands work, and our
own frames are signed. SETUP_SIGNING works only on the designated link."""
import socket
import time

from flightstack.topics import ArmingState
from mavlink.dialect import MAV, WIRE
from mavlink.protocols.signing import timestamp_from_unix

from mav_harness import Harness

KEY = bytes(range(32))


def _signed_encoder(key, sysid=250, compid=190, link_id=3, ts=None):
    enc = WIRE(None, sysid, compid)
    enc.signing.secret_key = key
    enc.signing.sign_outgoing = True
    enc.signing.link_id = link_id
    enc.signing.timestamp = ts if ts is not None else timestamp_from_unix(time.time())
    return enc


def _arm(target=1):
    return MAV.MAVLink_command_long_message(target, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)


def test_unsigned_ignored_signed_accepted():
    h = Harness(signing_key=KEY)
    try:
        h.run_background(2.0)
        plain = h.client(sysid=255, compid=190)
        signed = h.client(out=True, sysid=245, compid=190, signing_key=KEY)
        signed.connect(5)  # it verifies every vehicle frame's signature: they are signed
        assert signed.conn.mav.signing.goodsig_count > 0 and signed.conn.mav.signing.badsig_count == 0
        plain.connect(5)  # (heartbeats still reach an unsigned listener; it just cannot command)
        plain.conn.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        assert plain.recv(lambda m: m.get_type() == "COMMAND_ACK", 1.0) is None
        assert not any(c.command == 400 for c in h.stack.commands)
        assert h.ep.signing.counters["rejected_unsigned"] >= 1
        assert signed.arm() == 0
        assert [c.source_system for c in h.stack.commands if c.command == 400] == [245]
    finally:
        h.close()


def test_bad_signature_replay_and_allow_list():
    h = Harness(signing_key=KEY)
    try:
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        port = ("127.0.0.1", h.gcs_cfg.bind_port)
        wrong = _signed_encoder(bytes(32 * [7]))
        tx.sendto(_arm().pack(wrong), port)
        good = _signed_encoder(KEY)
        frame = _arm().pack(good)
        tx.sendto(frame, port)
        tx.sendto(frame, port)  # replayed: same timestamp on the same stream
        stale = _signed_encoder(KEY, sysid=251, ts=timestamp_from_unix(time.time() - 3600))
        tx.sendto(_arm().pack(stale), port)  # a new stream an hour in the past
        tx.sendto(MAV.MAVLink_radio_status_message(200, 190, 80, 70, 50, 0, 0).pack(WIRE(None, 3, 68)), port)
        h.run_until(lambda: h.ep.links["gcs"].udp.counters["rx_datagrams"] >= 5, 30)
        h.step(3)
        c = h.ep.signing.counters
        assert c["rejected_bad_signature"] == 1 and c["rejected_old_timestamp"] == 2
        assert c["accepted_signed"] == 1 and c["accepted_unsigned_allowed"] == 1
        assert [x.source_system for x in h.stack.commands] == [250]  # only the good one ran
        tx.close()
    finally:
        h.close()


def test_setup_signing_on_designated_link_only():
    h = Harness(setup_signing_link="api")
    try:
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        setup = MAV.MAVLink_setup_signing_message(1, 1, list(KEY), timestamp_from_unix(time.time()))
        tx.sendto(setup.pack(WIRE(None, 255, 190)), ("127.0.0.1", h.gcs_cfg.bind_port))  # not allowed here
        h.run_until(lambda: h.ep.links["gcs"].udp.counters["rx_datagrams"] >= 1, 30)
        h.step(2)
        assert not h.ep.signing.enabled
        tx.sendto(setup.pack(WIRE(None, 255, 190)), ("127.0.0.1", h.api_cfg.bind_port))
        h.run_until(lambda: h.ep.links["api"].udp.counters["rx_datagrams"] >= 1, 30)
        h.step(2)
        assert h.ep.signing.enabled
        tx.sendto(_arm().pack(WIRE(None, 255, 190)), ("127.0.0.1", h.gcs_cfg.bind_port))
        tx.sendto(_arm().pack(_signed_encoder(KEY)), ("127.0.0.1", h.gcs_cfg.bind_port))
        h.run_until(lambda: h.ep.links["gcs"].udp.counters["rx_datagrams"] >= 3, 30)
        h.step(3)
        assert [x.source_system for x in h.stack.commands] == [250]
        tx.close()
    finally:
        h.close()


def _send_setup(h, key, enc, link="gcs"):
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    cfg = h.gcs_cfg if link == "gcs" else h.api_cfg
    before = h.ep.links[link].udp.counters["rx_datagrams"]
    tx.sendto(MAV.MAVLink_setup_signing_message(1, 1, list(key), timestamp_from_unix(time.time())).pack(enc),
              ("127.0.0.1", cfg.bind_port))
    h.run_until(lambda: h.ep.links[link].udp.counters["rx_datagrams"] > before, 30)
    h.step(2)
    tx.close()


def test_setup_signing_any_link_stored_refused_armed_or_unsigned(tmp_path):
    """As PX4: SETUP_SIGNING on any link while disarmed, kept in the key file (key +
    timestamp, 40 bytes); once a key is active an unsigned one changes nothing; armed, even
    a signed one is refused. A new endpoint on the same file has the key, and its clock
    starts no earlier than the stored timestamp."""
    path = tmp_path / "key"
    h = Harness(signing_key=str(path))  # no file yet: no key
    try:
        assert not h.ep.signing.enabled
        _send_setup(h, KEY, WIRE(None, 255, 190), "gcs")
        assert h.ep.signing.enabled and path.read_bytes()[:32] == KEY and len(path.read_bytes()) == 40
        other = bytes(32 * [5])
        _send_setup(h, other, WIRE(None, 255, 190), "api")  # unsigned: dropped by the gate
        assert h.ep.signing.key == KEY and path.read_bytes()[:32] == KEY
        h.stack._set(arming_state=ArmingState.ARMED)
        h.step(1)
        _send_setup(h, other, _signed_encoder(KEY), "api")  # signed, but armed
        assert h.ep.signing.key == KEY
        h.stack._set(arming_state=ArmingState.DISARMED)
        h.step(1)
        _send_setup(h, other, _signed_encoder(KEY, ts=timestamp_from_unix(time.time()) + 10), "api")
        assert h.ep.signing.key == other and path.read_bytes()[:32] == other
        stamp = h.ep.signing.timestamp
    finally:
        h.close()
    assert int.from_bytes(path.read_bytes()[32:], "little") >= stamp  # stored on stop
    again = Harness(signing_key=str(path))
    try:
        assert again.ep.signing.key == other and again.ep.signing.timestamp >= stamp
    finally:
        again.close()
