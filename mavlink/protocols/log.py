"""The MAVLink log protocol, as PX4's MavlinkLogHandler answers it, as a pure state machine.

    proto = LogProtocol(LogDirectory("m4-sitl/0"))
    proto.request_list(start, end)        # LOG_REQUEST_LIST
    proto.request_data(id, ofs, count)    # LOG_REQUEST_DATA
    proto.request_end()                   # LOG_REQUEST_END
    proto.erase()                         # LOG_ERASE
    for out in proto.tick(budget): ...    # LogEntryOut / LogDataOut, at most `budget` per pass

No sockets: the endpoint turns the outputs into LOG_ENTRY / LOG_DATA and sends them to
whoever asked. Files are reached only through the `source` (LogDirectory here, anything with
scan() / read() / erase_all() in tests).

PX4's answers, kept here (mavlink_log_handler.cpp):
- ids are 0-based positions in the list made at the last LOG_REQUEST_LIST; each LOG_ENTRY
  carries the size and time at listing (a log still being written keeps growing on disk,
  the listed size is what a download gets);
- LOG_REQUEST_DATA before any list, for an id that does not exist, or at an offset at or past
  the end: no answer, the handler goes idle (the client times out);
- a request is answered from `ofs` in LOG_DATA of 90 bytes (the file's last one shorter)
  until `count` bytes are covered (whole messages, at least one) or the file ends; a new request replaces the one in progress, which
  is how clients re-request what a lossy link dropped;
- LOG_REQUEST_END stops sending; LOG_ERASE deletes every log (here: except the one being
  written) and stops.
One difference, from the MAVLink spec: with no logs at all, LOG_REQUEST_LIST is answered with
one LOG_ENTRY with num_logs = 0 (PX4 sends nothing, and MAVSDK then reports a timeout rather
than "no log files").
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Callable

LOG_DATA_LEN = 90  # bytes in one LOG_DATA
IDLE, LISTING, SENDING = "idle", "listing", "sending"


@dataclass(frozen=True)
class LogFile:
    path: str
    size: int
    time_utc: int  # s since 1970 (PX4: the file's mtime)


@dataclass(frozen=True)
class LogEntryOut:
    id: int
    num_logs: int
    last_log_num: int
    time_utc: int
    size: int


@dataclass(frozen=True)
class LogDataOut:
    id: int
    ofs: int
    data: bytes


class LogDirectory:
    """The vehicle's flight logs on disk: <storage>/log/<date>/*.ulg, oldest first.
    `active()` names the file being written (never erased)."""

    BLOCK = 64 * 1024

    def __init__(self, storage_dir: str | None, active: Callable[[], str | None] = lambda: None):
        self.storage_dir = storage_dir
        self.active = active
        self._open: tuple[str, object] | None = None
        self._block = (None, 0, b"")  # (path, start offset, bytes): reads come in 90-byte steps

    def scan(self) -> list[LogFile]:
        from flightstack.logger.flight_logs import list_logs
        out = []
        for p in list_logs(self.storage_dir):
            try:
                st = os.stat(p)
            except OSError:
                continue
            out.append(LogFile(p, int(st.st_size), int(st.st_mtime)))
        return out

    def read(self, path: str, ofs: int, n: int) -> bytes:
        bp, start, data = self._block
        if bp == path and start <= ofs and ofs + n <= start + len(data):
            return data[ofs - start:ofs - start + n]
        try:
            if self._open is None or self._open[0] != path:
                self.close()
                self._open = (path, open(path, "rb"))
            f = self._open[1]
            f.seek(ofs)
            data = f.read(max(n, self.BLOCK))
        except OSError:
            self.close()
            return b""
        self._block = (path, ofs, data)
        return data[:n]

    def erase_all(self) -> None:
        from flightstack.logger.flight_logs import log_root
        self.close()
        keep = self.active()
        for p in self.scan():
            if keep is None or os.path.abspath(p.path) != os.path.abspath(keep):
                try:
                    os.unlink(p.path)
                except OSError:
                    pass
        root = log_root(self.storage_dir) if self.storage_dir else None
        for day in (os.listdir(root) if root and os.path.isdir(root) else ()):
            try:
                os.rmdir(os.path.join(root, day))  # only empty ones go
            except OSError:
                pass

    def close(self) -> None:
        if self._open is not None:
            try:
                self._open[1].close()
            except OSError:
                pass
        self._open = None
        self._block = (None, 0, b"")


class LogProtocol:
    def __init__(self, source):
        self.source = source
        self.state = IDLE
        self.entries: list[LogFile] | None = None  # None until the first LOG_REQUEST_LIST
        self._next = self._last = 0
        self._id = -1
        self._ofs = self._end = 0
        self.counters = {"lists": 0, "data_requests": 0, "refused": 0, "entries_sent": 0, "data_sent": 0,
                         "bytes_sent": 0, "erases": 0}

    # ---- requests -----------------------------------------------------------------------
    def request_list(self, start: int, end: int) -> None:
        self.counters["lists"] += 1
        try:
            self.entries = self.source.scan()
        except OSError:
            self.entries = []
        n = len(self.entries)
        self._next = max(0, int(start))
        self._last = n - 1 if int(end) >= n else int(end)
        self.state = LISTING

    def request_data(self, log_id: int, ofs: int, count: int) -> None:
        self.counters["data_requests"] += 1
        log_id, ofs, count = int(log_id), int(ofs), int(count)
        if self.entries is None or not 0 <= log_id < len(self.entries) or ofs >= self.entries[log_id].size:
            self.counters["refused"] += 1  # PX4: no answer, idle
            self.state = IDLE
            return
        self._id, self._ofs = log_id, max(0, ofs)
        # PX4 sends whole 90-byte messages until `count` is covered (at least one).
        blocks = max(1, -(-max(0, count) // LOG_DATA_LEN))
        self._end = min(self.entries[log_id].size, self._ofs + blocks * LOG_DATA_LEN)
        self.state = SENDING

    def request_end(self) -> None:
        self.state = IDLE

    def erase(self) -> None:
        self.counters["erases"] += 1
        self.state = IDLE
        try:
            self.source.erase_all()
        except OSError:
            pass
        self.entries = None

    # ---- the loop pass ------------------------------------------------------------------
    def tick(self, budget: int) -> list:
        """What to send this pass: at most `budget` messages (PX4 bounds each pass too)."""
        if self.state == LISTING:
            return self._listing(budget)
        if self.state == SENDING:
            return self._sending(budget)
        return []

    def _listing(self, budget: int) -> list:
        entries = self.entries or []
        n = len(entries)
        if n == 0:
            self.state = IDLE
            self.counters["entries_sent"] += 1
            return [LogEntryOut(0, 0, 0, 0, 0)]
        out = []
        while self._next <= self._last and len(out) < budget:
            e = entries[self._next]
            out.append(LogEntryOut(self._next, n, n - 1, e.time_utc, e.size))
            self._next += 1
        if self._next > self._last:
            self.state = IDLE
        self.counters["entries_sent"] += len(out)
        return out

    def _sending(self, budget: int) -> list:
        path = self.entries[self._id].path
        out = []
        while len(out) < budget and self._ofs < self._end:
            n = min(LOG_DATA_LEN, self._end - self._ofs)
            data = self.source.read(path, self._ofs, n)
            if data:
                out.append(LogDataOut(self._id, self._ofs, data))
                self._ofs += len(data)
            if len(data) < n:  # the file is shorter than listed: stop there
                self._end = self._ofs
                break
        if self._ofs >= self._end:
            self.state = IDLE
        self.counters["data_sent"] += len(out)
        self.counters["bytes_sent"] += sum(len(o.data) for o in out)
        return out
