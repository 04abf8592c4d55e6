"""The log protocol state machine on its own (no sockets): PX4's answers, bad input."""
import os

import pytest

from mavlink.protocols.log import (LOG_DATA_LEN, LogDataOut, LogDirectory, LogEntryOut, LogFile,
                                   LogProtocol)


class MemorySource:
    def __init__(self, files):
        self.files = dict(files)  # path -> bytes
        self.erased = 0

    def scan(self):
        return [LogFile(p, len(b), 1_700_000_000 + i) for i, (p, b) in enumerate(sorted(self.files.items()))]

    def read(self, path, ofs, n):
        return self.files[path][ofs:ofs + n]

    def erase_all(self):
        self.erased += 1
        self.files.clear()


def drain(proto, budget=1000):
    out = []
    while proto.state != "idle":
        out += proto.tick(budget)
    return out


def test_list_then_download_reassembles_the_file():
    a, b = os.urandom(1000), os.urandom(12_345)
    proto = LogProtocol(MemorySource({"a.ulg": a, "b.ulg": b}))
    proto.request_list(0, 0xFFFF)
    entries = drain(proto)
    assert entries == [LogEntryOut(0, 2, 1, 1_700_000_000, 1000), LogEntryOut(1, 2, 1, 1_700_000_001, 12_345)]
    proto.request_data(1, 0, 0xFFFFFFFF)
    data = drain(proto, budget=7)  # many small passes
    assert all(isinstance(d, LogDataOut) and d.id == 1 for d in data)
    assert [d.ofs for d in data] == list(range(0, 12_345, LOG_DATA_LEN))
    assert b"".join(d.data for d in data) == b
    assert len(data[-1].data) == 12_345 % LOG_DATA_LEN


def test_each_pass_is_bounded():
    proto = LogProtocol(MemorySource({"a.ulg": os.urandom(90 * 50)}))
    proto.request_list(0, 0xFFFF)
    drain(proto)
    proto.request_data(0, 0, 90 * 50)
    assert len(proto.tick(16)) == 16 and proto.state == "sending"


def test_count_is_covered_in_whole_messages_as_px4():
    proto = LogProtocol(MemorySource({"a.ulg": os.urandom(1000)}))
    proto.request_list(0, 0xFFFF)
    drain(proto)
    proto.request_data(0, 180, 10)  # PX4 sends one full message for a short count
    assert [(d.ofs, len(d.data)) for d in drain(proto)] == [(180, 90)]
    proto.request_data(0, 900, 500)  # past the end of the file: what there is
    assert [(d.ofs, len(d.data)) for d in drain(proto)] == [(900, 90), (990, 10)]


@pytest.mark.parametrize("req", [(2, 0, 90), (0xFFFF, 0, 90), (0, 1000, 90), (0, 5000, 90)])
def test_unknown_id_or_offset_past_the_end_is_not_answered(req):
    proto = LogProtocol(MemorySource({"a.ulg": os.urandom(1000), "b.ulg": os.urandom(10)}))
    proto.request_list(0, 0xFFFF)
    drain(proto)
    proto.request_data(*req)
    assert proto.state == "idle" and proto.tick(100) == []
    assert proto.counters["refused"] == 1
    proto.request_data(0, 0, 90)  # and the next good request still works
    assert len(drain(proto)) == 1


def test_data_before_any_list_is_not_answered():
    proto = LogProtocol(MemorySource({"a.ulg": b"x" * 100}))
    proto.request_data(0, 0, 90)
    assert proto.state == "idle" and proto.tick(10) == []


def test_no_logs_is_one_entry_with_num_logs_zero():
    proto = LogProtocol(MemorySource({}))
    proto.request_list(0, 0xFFFF)
    assert drain(proto) == [LogEntryOut(0, 0, 0, 0, 0)]


def test_a_new_request_replaces_the_running_one_and_end_stops():
    f = os.urandom(9000)
    proto = LogProtocol(MemorySource({"a.ulg": f}))
    proto.request_list(0, 0xFFFF)
    drain(proto)
    proto.request_data(0, 0, 9000)
    proto.tick(3)
    proto.request_data(0, 4500, 180)  # a re-request of a dropped range
    assert [(d.ofs, d.data) for d in drain(proto)] == [(4500, f[4500:4590]), (4590, f[4590:4680])]
    proto.request_data(0, 0, 9000)
    proto.tick(1)
    proto.request_end()
    assert proto.state == "idle" and proto.tick(10) == []


def test_partial_list_range():
    proto = LogProtocol(MemorySource({f"{i}.ulg": b"x" * (i + 1) for i in range(5)}))
    proto.request_list(1, 2)
    assert [e.id for e in drain(proto)] == [1, 2]
    proto.request_list(3, 0xFFFF)
    assert [e.id for e in drain(proto)] == [3, 4]


def test_erase_keeps_the_log_being_written(tmp_path):
    for name in ("2026-01-01/10_00_00.ulg", "2026-01-01/11_00_00.ulg", "2026-01-02/09_00_00.ulg"):
        p = tmp_path / "log" / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(b"ULog" + name.encode())
    active = str(tmp_path / "log" / "2026-01-02" / "09_00_00.ulg")
    src = LogDirectory(str(tmp_path), active=lambda: active)
    proto = LogProtocol(src)
    proto.request_list(0, 0xFFFF)
    assert [e.size for e in drain(proto)] == [27, 27, 27]
    proto.erase()
    assert [f.path for f in src.scan()] == [active]
    assert not (tmp_path / "log" / "2026-01-01").exists()  # the emptied day folder went too
    proto.request_data(0, 0, 90)  # ids from before the erase are gone: no answer
    assert proto.tick(10) == []
