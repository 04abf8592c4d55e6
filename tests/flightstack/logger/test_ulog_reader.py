"""Bad input: truncated and corrupted ULogs are read up to the last good message, with a
clear warning; a file that is not a ULog is refused."""
import numpy as np
import pytest

from flightstack import topics as t
from flightstack.bus import Bus
from flightstack.logger import UlogLogger, UlogReadError, UlogReadWarning, read_ulog
from flightstack.logger.reader import scan

Q = np.array([1.0, 0, 0, 0])


@pytest.fixture()
def good_log(tmp_path):
    path = tmp_path / "good.ulg"
    bus = Bus()
    log = UlogLogger(str(path), None)
    log.attach(bus)
    for k in range(1000):  # 4 s at 250 Hz
        ts = k * 4000
        bus.publish(t.VehicleState(ts, ts, np.array([k, 0.0, 0.0]), np.zeros(3), Q, np.zeros(3)))
    log.close()
    return path


def test_intact_log_has_no_warning(good_log):
    r = read_ulog(good_log)
    assert r.ok and not r.scan.truncated
    assert len(r.dataset("vehicle_local_position")["x"]) == 1000


def test_truncated_log_reads_to_last_complete_message(good_log, tmp_path):
    data = good_log.read_bytes()
    cut = tmp_path / "cut.ulg"
    cut.write_bytes(data[:-7])  # inside the last message
    with pytest.warns(UlogReadWarning, match="truncated"):
        r = read_ulog(cut)
    assert "truncated" in r.warning and "t = 3.99" in r.warning
    lpos = r.dataset("vehicle_local_position")
    assert len(lpos["x"]) == 1000 and lpos["x"][-1] == 999  # every complete message
    assert len(r.dataset("vehicle_angular_velocity")["timestamp"]) == 999  # the cut one lost


def test_corrupted_log_reads_up_to_the_damage(good_log, tmp_path):
    data = bytearray(good_log.read_bytes())
    sc = scan(str(good_log))
    pos, offsets = 16, []
    while pos < len(data):  # message start offsets
        offsets.append(pos)
        pos += 3 + int.from_bytes(data[pos:pos + 2], "little")
    hit = offsets[len(offsets) // 2]
    data[hit:hit + 40] = b"\xff" * 40  # a smashed header and payload
    bad = tmp_path / "bad.ulg"
    bad.write_bytes(bytes(data))
    with pytest.warns(UlogReadWarning, match="corrupted data at byte"):
        r = read_ulog(bad)
    assert f"byte {hit}" in r.warning and sc.bad_offset is None
    x = r.dataset("vehicle_local_position")["x"]
    # everything before the damage survives intact and in order
    assert len(x) >= 400 and np.array_equal(x[:400], np.arange(400))


def test_not_a_ulog_is_refused(tmp_path):
    p = tmp_path / "junk.ulg"
    p.write_bytes(b"this is not a log at all" * 10)
    with pytest.raises(UlogReadError, match="not a ULog"):
        read_ulog(p)
    (tmp_path / "empty.ulg").write_bytes(b"")
    with pytest.raises(UlogReadError):
        read_ulog(tmp_path / "empty.ulg")
