"""Signing against `m4 sitl --signing-key FILE` with unmodified clients: MAVProxy's own
`signing setup` / `signing key` commands and pymavlink's `setup_signing`. No key in FILE
yet: MAVProxy provisions one over the GCS link (SETUP_SIGNING on any link while disarmed, as
PX4); from then on unsigned commands are refused, signed ones run, a captured signed packet
sent again later is refused (its stream's timestamp has moved on), an unsigned SETUP_SIGNING
cannot change the key, and the key is still in force after the SITL restarts."""
import hashlib
import os
import subprocess
import sys
import threading
import time

import pytest
from pymavlink import mavutil

from mavlink.gcs import GcsClient, GcsTimeout
from mavlink.link import free_port_offset

BIN = os.path.dirname(sys.executable)
PASS = "m4-signing-test"
KEY = hashlib.sha256(PASS.encode("ascii")).digest()  # what MAVProxy makes of a passphrase


def start_sitl(tmp_path, keyfile, offset, n):
    env = dict(os.environ, M4_MAVLINK_PORT_OFFSET=str(offset))
    return subprocess.Popen([os.path.join(BIN, "m4"), "sitl", "--speed", "1", "--duration", "3600",
                             "--signing-key", str(keyfile)], cwd=tmp_path, env=env,
                            stdout=subprocess.DEVNULL, stderr=open(tmp_path / f"sitl{n}.err", "w"))


def stop(proc):
    proc.terminate()
    try:
        proc.wait(60)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def signed_client(port, sysid):
    """Plain pymavlink: mavutil connection + setup_signing (the vehicle answers where its
    signed frames come from)."""
    c = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=sysid, source_component=190,
                                   dialect="common")
    c.setup_signing(KEY, sign_outgoing=True, link_id=2)
    return c


def param_echo(conn, name, timeout_s=5.0):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.5)
        if m is not None and m.param_id == name:
            return m.param_value
    return None


def drain(conn):
    while conn.recv_match(blocking=False) is not None:
        pass


def echoed(conn, name, want, timeout_s=10.0):
    """A PARAM_VALUE of `name` equal to `want` arrives (older echoes may come first)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        v = param_echo(conn, name, 1.0)
        if v is not None and abs(v - want) < 1e-6:
            return True
    return False


def param_read(conn, name):
    for _ in range(10):
        conn.mav.param_request_read_send(1, 1, name.encode(), -1)
        v = param_echo(conn, name, 2.0)
        if v is not None:
            return v
    raise AssertionError(f"no PARAM_VALUE for {name}")


def wait_heartbeat(conn, timeout_s):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        conn.mav.heartbeat_send(6, 8, 0, 0, 0)
        if conn.recv_match(type="HEARTBEAT", blocking=True, timeout=1.0) is not None:
            return
    raise AssertionError("no vehicle heartbeat")


def test_mavproxy_and_pymavlink_signing_against_m4_sitl(tmp_path):
    offset = free_port_offset(1000, salt=os.getpid() + 29)
    gcs_port, api_port = 14550 + offset, 14540 + offset
    api_vehicle = 14580 + offset  # the signed client writes to the vehicle's API port first
    keyfile = tmp_path / "signing.key"
    sitl = start_sitl(tmp_path, keyfile, offset, 1)
    mp = subprocess.Popen([os.path.join(BIN, "mavproxy.py"), f"--master=udpin:127.0.0.1:{gcs_port}",
                           f"--state-basedir={tmp_path}", "--default-modules=param,signing,misc"],
                          cwd=tmp_path, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True)
    out: list[str] = []
    threading.Thread(target=lambda: [out.append(line) for line in mp.stdout], daemon=True).start()

    def wait_for(text, timeout_s, start=0):
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if any(text in line for line in out[start:]):
                return True
            time.sleep(0.1)
        return False

    def send(line):
        mp.stdin.write(line + "\n")
        mp.stdin.flush()

    plain = signed = None
    try:
        assert wait_for("online system 1", 300), "".join(out) + (tmp_path / "sitl1.err").read_text()
        send(f"signing setup {PASS}")  # SETUP_SIGNING over MAVProxy's (GCS) link, then signs itself
        assert wait_for("MAVLink signing enabled", 60), "".join(out)
        assert keyfile.read_bytes()[:32] == KEY and len(keyfile.read_bytes()) == 40  # PX4's record
        plain = GcsClient(f"udpin:127.0.0.1:{api_port}", sysid=240, timeout_s=1.0, retries=2)
        plain.connect(60)  # the vehicle's signed frames still reach a listener without the key
        with pytest.raises(GcsTimeout):
            plain.param_get("MPC_XY_CRUISE")  # unsigned: dropped, no answer
        signed = signed_client(api_vehicle, 245)
        wait_heartbeat(signed, 30)
        before = param_read(signed, "MPC_XY_CRUISE")
        plain.conn.mav.param_set_send(1, 1, b"MPC_XY_CRUISE", 3.0, 9)  # unsigned PARAM_SET
        plain.conn.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)  # unsigned arm
        assert plain.recv(lambda m: m.get_type() in ("COMMAND_ACK", "PARAM_VALUE"), 3.0) is None
        drain(signed)
        assert param_read(signed, "MPC_XY_CRUISE") == before != pytest.approx(3.0)
        mark = len(out)
        send("param set MPC_XY_CRUISE 7")  # MAVProxy, signing with its key: accepted
        end = time.monotonic() + 60
        while param_read(signed, "MPC_XY_CRUISE") != pytest.approx(7.0) and time.monotonic() < end:
            time.sleep(0.2)
        assert param_read(signed, "MPC_XY_CRUISE") == pytest.approx(7.0), "".join(out[mark:])

        # a captured signed packet, replayed after newer traffic on its stream: refused
        captured = signed.mav.param_set_encode(1, 1, b"MPC_XY_CRUISE", 4.0, 9).pack(signed.mav)
        signed.write(captured)
        assert echoed(signed, "MPC_XY_CRUISE", 4.0)
        signed.mav.param_set_send(1, 1, b"MPC_XY_CRUISE", 6.0, 9)
        assert echoed(signed, "MPC_XY_CRUISE", 6.0)
        drain(signed)
        signed.write(captured)  # were it taken, its 4.0 echo would come before the read's answer
        assert param_read(signed, "MPC_XY_CRUISE") == pytest.approx(6.0)

        # an unsigned SETUP_SIGNING cannot take the vehicle over
        plain.conn.mav.setup_signing_send(1, 1, list(bytes(32 * [9])), 1)
        drain(signed)
        assert param_read(signed, "MPC_XY_CRUISE") == pytest.approx(6.0)  # the link still answers us
        assert keyfile.read_bytes()[:32] == KEY
    finally:
        if plain is not None:
            plain.close()
        if signed is not None:
            signed.close()
        stop(sitl)

    # restart: the key is kept; unsigned still refused, MAVProxy's signed command runs
    sitl = start_sitl(tmp_path, keyfile, offset, 2)
    signed = None
    try:
        signed = signed_client(api_vehicle, 246)
        wait_heartbeat(signed, 180)
        before = param_read(signed, "MPC_XY_CRUISE")  # signed read after the restart: answered
        raw = mavutil.mavlink.MAVLink(None, srcSystem=240, srcComponent=190)
        unsigned = raw.param_set_encode(1, 1, b"MPC_XY_CRUISE", 2.5, 9).pack(raw)
        drain(signed)
        signed.write(unsigned)  # same socket, no signature
        assert param_read(signed, "MPC_XY_CRUISE") == before != pytest.approx(2.5)
        mark = len(out)
        send("param set MPC_XY_CRUISE 8")
        end = time.monotonic() + 60
        while param_read(signed, "MPC_XY_CRUISE") != pytest.approx(8.0) and time.monotonic() < end:
            time.sleep(0.2)
        assert param_read(signed, "MPC_XY_CRUISE") == pytest.approx(8.0), "".join(out[mark:])
        assert "no signing key" not in (tmp_path / "sitl2.err").read_text()
        assert "no signing key" in (tmp_path / "sitl1.err").read_text()
    finally:
        if signed is not None:
            signed.close()
        mp.kill()
        mp.wait()
        stop(sitl)
