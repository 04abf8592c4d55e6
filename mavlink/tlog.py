"""Telemetry logs (.tlog) as MAVProxy and QGroundControl write them.

The format is just records of `uint64 big-endian microseconds` + one raw MAVLink frame, back
to back. MAVProxy puts the link number in the two low bits of the timestamp and marks what
it sent with 3; `write(..., link=3)` does the same, `link=None` keeps the time exact.

    tl = TlogWriter("flight.tlog")
    tl.write(msg.get_msgbuf(), time_us)        # every message in and out of each link
    for time_us, msg in read_tlog("flight.tlog"): ...
"""
from __future__ import annotations

import os
import struct
import threading
import time
from typing import Iterator

from mavlink.link import _mavutil

_TIME = struct.Struct(">Q")


class TlogWriter:
    """Thread-safe (links may run on different threads); flushed every `flush_interval_s`
    of wall time so a killed process keeps all but the last interval."""

    def __init__(self, path: str, flush_interval_s: float = 0.5, append: bool = False):
        self.path = path
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        self._f = open(path, "ab" if append else "wb")
        self._lock = threading.Lock()
        self._interval = flush_interval_s
        self._last_flush = time.monotonic()
        self.count = 0

    def write(self, raw: bytes, time_us: int, link: int | None = None) -> None:
        if not raw:
            return
        t = int(time_us)
        if link is not None:
            t = (t & ~3) | (int(link) & 3)
        with self._lock:
            if self._f.closed:
                return
            self._f.write(_TIME.pack(t) + bytes(raw))
            self.count += 1
            now = time.monotonic()
            if now - self._last_flush >= self._interval:
                self._f.flush()
                self._last_flush = now

    def write_message(self, msg, time_us: int, link: int | None = None) -> None:
        """A pymavlink message object (packed already: it was sent or received)."""
        self.write(msg.get_msgbuf(), time_us, link)

    def flush(self) -> None:
        with self._lock:
            if not self._f.closed:
                self._f.flush()

    def close(self) -> None:
        with self._lock:
            if not self._f.closed:
                self._f.flush()
                os.fsync(self._f.fileno())
                self._f.close()

    def __enter__(self) -> "TlogWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_tlog(path: str, include_bad: bool = False) -> Iterator[tuple[int, object]]:
    """(time_us, pymavlink message) for every frame, through pymavlink's own tlog reader
    (so what MAVProxy recorded parses the same way). `msg._link` holds the two low bits;
    BAD_DATA frames are skipped unless asked for."""
    mavutil = _mavutil()
    if not os.path.exists(path):
        raise FileNotFoundError(f"no such tlog: {path}")
    conn = mavutil.mavlink_connection(path, robust_parsing=True)
    try:
        while True:
            msg = conn.recv_msg()
            if msg is None:  # only at the end of the file
                break
            if msg.get_type() == "BAD_DATA" and not include_bad:
                continue
            yield int(round(msg._timestamp * 1e6)), msg
    finally:
        conn.close()
