"""tlog: our writer -> pymavlink's own reader, and a tlog MAVProxy really recorded -> ours."""
import os
import socket
import subprocess
import sys
import time

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav2

from mavlink.tlog import TlogWriter, read_tlog


def _packer(sysid, compid):
    return mav2.MAVLink(None, srcSystem=sysid, srcComponent=compid)


def test_round_trip_through_mavutil(tmp_path):
    path = str(tmp_path / "flight.tlog")
    veh, gcs = _packer(1, 1), _packer(255, 190)
    sent = []
    with TlogWriter(path) as tl:
        for k in range(20):
            t_us = 1_000_000 + k * 50_000 + 7
            hb = veh.heartbeat_encode(2, 12, 81, 4 << 16 | 3 << 24, 4)
            tl.write(hb.pack(veh), t_us)
            sent.append(("HEARTBEAT", 1, t_us))
            if k % 5 == 0:
                cmd = gcs.command_long_encode(1, 1, 420, 0, 101, 1, 4, 0, 0, 0, 0)
                tl.write(cmd.pack(gcs), t_us + 1000, link=3)
                sent.append(("COMMAND_LONG", 255, (t_us + 1000) & ~3 | 3))
    # pymavlink's own reader, as MAVExplorer / mavlogdump use it
    conn = mavutil.mavlink_connection(path)
    got = []
    while (m := conn.recv_match()) is not None:
        got.append((m.get_type(), m.get_srcSystem(), round(m._timestamp * 1e6)))
        if m.get_type() == "COMMAND_LONG":
            assert (m.command, m.param1, m.param3, m._link) == (420, 101, 4, 3)
    conn.close()
    assert got == sent
    assert [(m.get_type(), m.get_srcSystem(), ts) for ts, m in read_tlog(path)] == sent


def _free_udp_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _count_texts(path):
    if not path.exists():
        return 0
    return sum(m.get_type() == "STATUSTEXT" for _, m in read_tlog(str(path)))


def test_reads_a_tlog_recorded_by_mavproxy(tmp_path):
    mavproxy = os.path.join(os.path.dirname(sys.executable), "mavproxy.py")
    if not os.path.exists(mavproxy):
        pytest.skip("MAVProxy is not installed in this environment")
    port = _free_udp_port()
    path = tmp_path / "mavproxy.tlog"
    proc = subprocess.Popen(
        [sys.executable, mavproxy, f"--master=udpin:127.0.0.1:{port}", f"--logfile={path}",
         f"--state-basedir={tmp_path}", "--non-interactive", "--daemon", "--default-modules=",
         "--cmd=set flushlogs True"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=tmp_path)
    veh = _packer(1, 1)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(0.05)
    t_start = time.time()
    try:
        heard_gcs = False
        # Send until MAVProxy has answered and logged enough of ours: a loaded machine starts
        # it late and flushes its log in its own time, so the condition decides, not a count.
        deadline = time.monotonic() + 120
        k = 0
        while time.monotonic() < deadline:
            sock.sendto(veh.heartbeat_encode(2, 12, 81, 4 << 16, 4).pack(veh), ("127.0.0.1", port))
            sock.sendto(veh.statustext_encode(6, f"hello {k}".encode()).pack(veh), ("127.0.0.1", port))
            k += 1
            try:
                heard_gcs |= bool(sock.recv(300))
            except (TimeoutError, ConnectionRefusedError):
                pass
            if heard_gcs and k % 10 == 0 and _count_texts(path) >= 25:
                break
            time.sleep(0.05)
    finally:
        sock.close()
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    assert heard_gcs, "MAVProxy never answered"
    msgs = list(read_tlog(str(path)))
    ours = [m for _, m in msgs if m.get_srcSystem() == 1]
    theirs = [m for _, m in msgs if m.get_srcSystem() == 255]
    texts = [m.text for m in ours if m.get_type() == "STATUSTEXT"]
    first = int(texts[0].split()[1])  # MAVProxy needs a moment before it listens
    assert len(texts) >= 20 and texts == [f"hello {first + i}" for i in range(len(texts))]
    # what MAVProxy sent (its GCS heartbeats, a stream request) is marked link 3
    assert "HEARTBEAT" in {m.get_type() for m in theirs} and all(m._link == 3 for m in theirs)
    times = [ts for ts, _ in msgs]
    assert all(b - a > -10_000 for a, b in zip(times, times[1:]))  # in order (two writer threads)
    assert abs(times[0] / 1e6 - t_start) < 30  # wall-clock microseconds
