"""Log download over real UDP from the endpoint: pymavlink (also with 10 % of LOG_DATA
dropped and re-requested, as QGroundControl does), bad requests, telemetry kept flowing,
and MAVSDK's LogFiles plugin, unmodified."""
import time

import numpy as np
import pytest

from mav_harness import Harness

DAY = "2026-03-04"


@pytest.fixture
def logs(tmp_path):
    rng = np.random.default_rng(7)
    files = {}
    for name, size in (("10_00_00.ulg", 70_001), ("11_30_15.ulg", 123_457)):
        p = tmp_path / "log" / DAY / name
        p.parent.mkdir(parents=True, exist_ok=True)
        data = rng.bytes(size)
        p.write_bytes(data)
        files[name] = data
    return tmp_path, files


@pytest.fixture
def vehicle(logs):
    h = Harness(log_storage=str(logs[0]))
    h.run_background(speed=1.0)
    yield h, logs[1]
    h.close()


def _entries(conn, timeout=10.0):
    conn.mav.log_request_list_send(1, 1, 0, 0xFFFF)
    got, end = {}, time.monotonic() + timeout
    while time.monotonic() < end:
        m = conn.recv_match(type="LOG_ENTRY", blocking=True, timeout=0.5)
        if m is not None:
            got[m.id] = m
            if len(got) == m.num_logs or m.num_logs == 0:
                break
    return [got[k] for k in sorted(got)]


def _download(conn, entry, drop=0.0, rng=None, timeout=60.0):
    """What a ground station does: ask for the whole file, keep what arrives, and once the
    asked range is over (its last block seen, or a quiet spell) re-ask for the first missing
    run. `drop` throws away LOG_DATA on arrival, as a lossy radio would."""
    size, blocks = entry.size, {}
    asked_end = size
    conn.mav.log_request_data_send(1, 1, entry.id, 0, size)
    dropped, requests, end = 0, 1, time.monotonic() + timeout
    while time.monotonic() < end:
        m = conn.recv_match(type="LOG_DATA", blocking=True, timeout=0.3)
        if m is not None:
            if m.id != entry.id:
                continue
            last_of_range = m.ofs + m.count >= asked_end
            if drop and rng.random() < drop:
                dropped += 1
            else:
                blocks[m.ofs] = bytes(m.data[:m.count])
            if not last_of_range:
                continue
        missing = [o for o in range(0, size, 90) if o not in blocks]
        if not missing:
            break
        run_end = missing[0] + 90
        while run_end < size and run_end not in blocks:
            run_end += 90
        asked_end = min(run_end, size)
        conn.mav.log_request_data_send(1, 1, entry.id, missing[0], asked_end - missing[0])
        requests += 1
    conn.mav.log_request_end_send(1, 1)
    return b"".join(blocks[o] for o in sorted(blocks)), dropped, requests


def test_pymavlink_lists_and_downloads_byte_identical(vehicle):
    h, files = vehicle
    c = h.client(sysid=255, compid=190)
    c.connect(5)
    entries = _entries(c.conn)
    assert [(e.id, e.num_logs, e.size) for e in entries] == [(0, 2, 70_001), (1, 2, 123_457)]
    assert all(abs(e.time_utc - time.time()) < 3600 for e in entries)  # the files' mtimes
    data, _, _ = _download(c.conn, entries[1])
    assert data == files["11_30_15.ulg"]


def test_ten_percent_of_log_data_dropped_still_byte_identical(vehicle):
    h, files = vehicle
    c = h.client(sysid=255, compid=190)
    c.connect(5)
    entries = _entries(c.conn)
    data, dropped, requests = _download(c.conn, entries[0], drop=0.10, rng=np.random.default_rng(3))
    assert dropped > 50 and requests > 1  # the loss happened and was re-requested
    assert data == files["10_00_00.ulg"]


def test_bad_requests_are_not_answered_and_nothing_else_is_disturbed(vehicle):
    h, files = vehicle
    c = h.client(sysid=255, compid=190)
    c.connect(5)
    entries = _entries(c.conn)
    for log_id, ofs in ((7, 0), (0xFFFF, 0), (0, 70_001), (1, 10 ** 9)):
        c.conn.mav.log_request_data_send(1, 1, log_id, ofs, 90 * 10)
    deadline = time.monotonic() + 2.0
    seen = {"LOG_DATA": 0, "HEARTBEAT": 0}
    while time.monotonic() < deadline:  # 2 s of listening: telemetry, never LOG_DATA
        m = c.conn.recv_match(type=["LOG_DATA", "HEARTBEAT"], blocking=True, timeout=0.2)
        if m is not None:
            seen[m.get_type()] += 1
    assert seen["LOG_DATA"] == 0 and seen["HEARTBEAT"] >= 1
    assert h.ep.stats()["gcs.log.refused"] == 4 and h.ep.counters["handler_errors"] == 0
    data, _, _ = _download(c.conn, entries[0])  # and the next good request is served
    assert data == files["10_00_00.ulg"]


def test_telemetry_keeps_its_rate_during_a_download(vehicle, logs):
    h, files = vehicle
    big = logs[0] / "log" / DAY / "12_00_00.ulg"  # ~1 s of simulated time at full speed
    big.write_bytes(np.random.default_rng(1).bytes(2_000_000))
    c = h.client(sysid=255, compid=190)
    c.connect(5)
    entries = _entries(c.conn)
    assert entries[2].size == 2_000_000
    c.conn.mav.log_request_data_send(1, 1, entries[2].id, 0, entries[2].size)
    att = []  # ATTITUDE time_boot_ms while LOG_DATA flows
    n_data, end = 0, time.monotonic() + 30
    while n_data * 90 < entries[2].size and time.monotonic() < end:
        m = c.conn.recv_match(type=["LOG_DATA", "ATTITUDE"], blocking=True, timeout=1.0)
        if m is None:
            break
        if m.get_type() == "LOG_DATA":
            n_data += 1
        elif n_data:
            att.append(m.time_boot_ms)
    assert n_data * 90 >= entries[2].size
    span_s = (att[-1] - att[0]) * 1e-3
    rate = (len(att) - 1) / span_s
    asked_hz = 1e6 / h.ep.links["gcs"].table.interval_us(30)  # ATTITUDE's rate in simulated time
    assert span_s > 0.1 and rate >= 0.9 * asked_hz


def test_mavsdk_log_files_get_entries_and_download(vehicle, tmp_path):
    pytest.importorskip("mavsdk")
    from mavlink.log_client import mavsdk_download
    h, files = vehicle
    out = tmp_path / "mavsdk.ulg"
    r = mavsdk_download(h.api_cfg.remote_port, str(out), 1, timeout_s=120)
    assert (r["entries"], r["size"], r["result"]) == (2, 123_457, "SUCCESS")
    assert out.read_bytes() == files["11_30_15.ulg"]


def test_mavsdk_with_ten_percent_of_log_data_dropped(vehicle, tmp_path):
    pytest.importorskip("mavsdk")
    from mavlink.log_client import LossyRelay, mavsdk_download
    h, files = vehicle
    relay = LossyRelay(h.api_cfg.remote_port, h.api_cfg.bind_port, loss=0.10, seed=5)
    try:
        out = tmp_path / "lossy.ulg"
        r = mavsdk_download(relay.client_port, str(out), 0, timeout_s=120)
    finally:
        relay.close()
    assert relay.dropped > 30  # ~10 % of the ~780 LOG_DATA, and re-requested by MAVSDK
    assert r["result"] == "SUCCESS"
    assert out.read_bytes() == files["10_00_00.ulg"]


def test_between_ticks_only_log_requests_at_the_head_are_taken(logs):
    """serve_logs() (run while the lockstep waits for real time) answers log requests early
    but never takes another message out of order: commands still wait for their tick."""
    h = Harness(log_storage=str(logs[0]))
    try:
        c = h.client(sysid=255, compid=190)
        h.step(110)
        c.connect(2)
        h.step()  # the client's heartbeat: handled
        c.conn.mav.log_request_list_send(1, 1, 0, 0xFFFF)
        c.conn.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        c.conn.mav.log_request_data_send(1, 1, 0, 0, 900)
        udp = h.ep.links["gcs"].udp
        assert h.run_until(lambda: udp.pending() >= 3, 30)
        while udp.peek()[1].get_type() == "HEARTBEAT":  # a late one of connect()'s: not under test
            udp.drain(1)
        h.ep.serve_logs()
        left = [item[1].get_type() for item in list(udp._queue) if item[1].get_type() != "HEARTBEAT"]
        assert left == ["COMMAND_LONG", "LOG_REQUEST_DATA"] and h.stack.commands == []  # the list only
        got = c.recv(lambda m: m.get_type() == "LOG_ENTRY", 5)
        assert got is not None and got.num_logs == 2
        h.step(2)  # the tick: the command (the scripted stack sees it a step later), then the data request
        assert [cmd.command for cmd in h.stack.commands] == [400]
        h.ep.serve_logs()
        data = c.recv(lambda m: m.get_type() == "LOG_DATA", 5)
        assert data is not None and data.ofs == 0
    finally:
        h.close()
