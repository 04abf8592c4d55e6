"""The ULog logger: a bus tap that packs every logged publication, a thread that writes.

    log = UlogLogger("flight.ulg", params, info={"m4_seed": 7})
    log.attach(bus)          # from now on every publication of a mapped topic is logged
    ...
    log.close()              # flush, fsync, detach

The tap runs on the control path (up to ~1 kHz publications), so it only rate-limits,
`struct.pack`s one message and appends the bytes to a list. A writer thread takes whatever
is there every `flush_interval_s` of wall time (or sooner once `flush_messages` are
waiting), prefixes a sync marker and `os.write`s it: a process killed with SIGKILL loses at
most the last interval. Simulated time never depends on the logger.
"""
from __future__ import annotations

import atexit
import json
import logging
import math
import os
import platform
import struct
import subprocess
import threading
import time
from typing import Any, Iterable

from flightstack.logger import ulog_format as uf
from flightstack.logger.topic_map import LOGGED_STRINGS, TOPICS, LoggedTopic

log = logging.getLogger(__name__)

_PACK_ERRORS = (struct.error, TypeError, ValueError, OverflowError, IndexError, AttributeError)
_FLOAT32_MAX = 3.4028234663852886e38


class _Route:
    __slots__ = ("name", "pack", "prefix", "extract", "min_dt_us", "state", "many")

    def __init__(self, name, pack, prefix, extract, min_dt_us, state, many):
        self.name, self.pack, self.prefix, self.extract = name, pack, prefix, extract
        self.min_dt_us, self.state, self.many = min_dt_us, state, many


def _advance(state: list, ts: int, dt: int) -> None:
    """Rate limit state [last, next due]: keep the phase (a 1 kHz stream limited to 250 Hz
    logs every 4th sample exactly); restart after a gap or a jump back in time."""
    nxt = state[1] + dt
    if nxt <= ts or ts < state[0]:
        nxt = ts + dt
    state[0], state[1] = ts, nxt


_VER_SW: str | None = None


def _ver_sw() -> str:
    global _VER_SW
    if _VER_SW is None:
        try:
            here = os.path.dirname(os.path.abspath(__file__))
            _VER_SW = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True,
                                     text=True, timeout=5).stdout.strip() or "unknown"
        except (OSError, subprocess.SubprocessError):
            _VER_SW = "unknown"
    return _VER_SW


def _ver_release() -> int:
    """PX4's 0xAABBCCTT (major, minor, patch, type 255 = release) from our package version."""
    try:
        from importlib.metadata import version
        parts = [int(x) for x in version("m4-flightstack").split(".")[:3]]
    except Exception:  # not installed: still a valid log
        parts = [0, 0, 0]
    parts += [0] * (3 - len(parts))
    return (parts[0] << 24) | (parts[1] << 16) | (parts[2] << 8) | 0xFF


def default_info() -> dict[str, Any]:
    return {
        "sys_name": "M4",
        "ver_hw": "M4_SITL",
        "ver_sw": _ver_sw(),
        "ver_sw_release": ("uint32_t", _ver_release()),
        "sys_os_name": platform.system(),
        "sys_toolchain": platform.python_implementation(),
        "sys_toolchain_ver": platform.python_version(),
        "time_ref_utc": ("int32_t", 0),
    }


class UlogLogger:
    def __init__(self, path: str, params=None, info: dict[str, Any] | None = None, *,
                 start_timestamp_us: int = 0, utc_start_us: int | None = None,
                 topics: Iterable[LoggedTopic] = TOPICS, flush_interval_s: float = 0.5,
                 flush_messages: int = 4096, fsync_on_close: bool = True):
        self.path = path
        self.params = params
        self.utc_start_us = int(time.time() * 1e6) if utc_start_us is None else int(utc_start_us)
        self.messages = 0  # data messages packed (approximate while running)
        self.dropped = 0  # publications that could not be packed
        self._latest: dict[type, object] = {}
        self._last_us = int(start_timestamp_us)
        self._chunks: list[bytes] = []
        self._flush_messages = int(flush_messages)
        self._interval = float(flush_interval_s)
        self._fsync = fsync_on_close
        self._bus = None
        self._closed = False
        self._warned: set[str] = set()
        self._wake = threading.Event()
        self._write_lock = threading.Lock()

        formats, self._routes = self._build_routes(list(topics))
        self._strings = dict(LOGGED_STRINGS)
        d = os.path.dirname(os.path.abspath(path))
        os.makedirs(d, exist_ok=True)
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._write_all(self._definitions(start_timestamp_us, formats, info or {}))
        if params is not None:
            params.observers.append(self._on_param)
        self._thread = threading.Thread(target=self._writer, name="ulog-writer", daemon=True)
        self._thread.start()
        atexit.register(self.close)

    # ---- set-up -------------------------------------------------------------------------
    def _build_routes(self, topics: list[LoggedTopic]):
        formats: dict[str, list] = {}
        by_name: dict[str, tuple] = {}
        routes: dict[type, list[_Route]] = {}
        for row in topics:
            fields = [("uint64_t", 0, "timestamp")] + uf.parse_fields(row.fields)
            if row.name in formats:
                if formats[row.name] != fields:
                    raise ValueError(f"ULog topic {row.name}: rows disagree on the fields")
            else:
                formats[row.name] = fields
                msg_id = len(by_name)
                pack, prefix = uf.data_struct(msg_id, fields[1:])
                by_name[row.name] = (pack.pack, prefix, [-(1 << 62), -(1 << 62)])  # last, next due
            pack, prefix, state = by_name[row.name]
            min_dt = 0 if not row.max_rate_hz else int(round(1e6 / row.max_rate_hz))
            routes.setdefault(row.source, []).append(
                _Route(row.name, pack, prefix, row.extract, min_dt, state, row.many))
        self._names = list(by_name)
        return formats, {k: tuple(v) for k, v in routes.items()}

    def _definitions(self, start_us: int, formats: dict, info: dict) -> bytes:
        out = [uf.file_header(int(start_us)), uf.flag_bits(compat=1 if self.params is not None else 0)]
        out += [uf.format_definition(n, f) for n, f in formats.items()]
        for key, value in {**default_info(), **info}.items():
            if isinstance(value, tuple):
                out.append(uf.info(key, value[1], value[0]))
            else:
                out.append(uf.info(key, value))
        if self.params is not None:
            values = self.params.values()
            for name in self.params.names():
                is_int = self.params.declaration(name).type.name == "INT32"
                out.append(uf.parameter(name, values[name], is_int))
            for name in self.params.names():
                decl = self.params.declaration(name)
                out.append(uf.parameter_default(name, decl.default, decl.type.name == "INT32"))
            # ULog parameters are float32; replay needs the exact values.
            out.append(uf.info("m4_params", json.dumps(values, sort_keys=True)))
        out += [uf.add_logged(i, n) for i, n in enumerate(self._names)]
        return b"".join(out)

    # ---- the hot path -------------------------------------------------------------------
    def attach(self, bus) -> None:
        bus.taps.append(self.tap)
        self._bus = bus

    def tap(self, msg) -> None:
        cls = msg.__class__
        routes = self._routes.get(cls)
        if routes is None:
            s = self._strings.get(cls)
            if s is not None:
                self.log_string(*s(msg))
            return
        ts = msg.timestamp_us
        if ts > self._last_us:
            self._last_us = ts
        self._latest[cls] = msg
        chunks = self._chunks
        for r in routes:
            if r.min_dt_us and r.state[0] <= ts < r.state[1]:
                continue
            try:
                if r.many:
                    for v in r.extract(msg, self):
                        chunks.append(r.pack(*r.prefix, ts, *v))
                else:
                    chunks.append(r.pack(*r.prefix, ts, *r.extract(msg, self)))
            except _PACK_ERRORS as e:
                self._pack_failed(r, msg, ts, e)
                continue
            if r.min_dt_us:
                _advance(r.state, ts, r.min_dt_us)
        if len(chunks) >= self._flush_messages:
            self._wake.set()

    def latest(self, topic: type):
        """Newest logged message of a type (for rows that join two topics)."""
        return self._latest.get(topic)

    def _pack_failed(self, r: _Route, msg, ts: int, err: Exception) -> None:
        # Out-of-float32-range values (a diverging run) are clamped to +-inf, not lost.
        try:
            vals = r.extract(msg, self)
            rows = vals if r.many else [vals]
            for v in rows:
                v = [math.copysign(math.inf, x) if isinstance(x, float) and abs(x) > _FLOAT32_MAX
                     and math.isfinite(x) else x for x in v]
                self._chunks.append(r.pack(*r.prefix, ts, *v))
            if r.min_dt_us:
                _advance(r.state, ts, r.min_dt_us)
            return
        except _PACK_ERRORS:
            pass
        self.dropped += 1
        if r.name not in self._warned:
            self._warned.add(r.name)
            log.warning("ULog: cannot log %s from %s: %s (further failures counted in .dropped)",
                        r.name, type(msg).__name__, err)

    # ---- strings and parameters -----------------------------------------------------------
    def log_string(self, level: int, timestamp_us: int | None, text: str) -> None:
        """A PX4 logged string ('L'); level = MAV_SEVERITY (0 emergency .. 7 debug)."""
        ts = self._last_us if timestamp_us is None else int(timestamp_us)
        self._chunks.append(uf.logged_string(level, ts, text))

    def _on_param(self, name: str, value) -> None:
        is_int = self.params.declaration(name).type.name == "INT32"
        self._chunks.append(uf.parameter(name, value, is_int))
        self._chunks.append(uf.info_multiple(
            "m4_param_change", json.dumps({"t_us": self._last_us, "name": name, "value": value})))

    # ---- writing -------------------------------------------------------------------------
    def _write_all(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]

    def _write_pending(self) -> None:
        with self._write_lock:
            chunks = self._chunks
            n = len(chunks)
            if n == 0 or self._fd < 0:
                return
            data = uf.sync() + b"".join(chunks[:n])  # appends past n stay for next time
            del chunks[:n]
            self._write_all(data)
            self.messages += n

    def _writer(self) -> None:
        while not self._closed:
            self._wake.wait(self._interval)
            self._wake.clear()
            try:
                self._write_pending()
            except OSError as e:  # disk full etc.: keep flying, say it once
                log.error("ULog writer: %s; logging stopped", e)
                return

    def flush(self) -> None:
        """Write everything packed so far (the writer thread does this on its own)."""
        self._write_pending()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        atexit.unregister(self.close)
        if self._bus is not None and self.tap in self._bus.taps:
            self._bus.taps.remove(self.tap)
        if self.params is not None and self._on_param in self.params.observers:
            self.params.observers.remove(self._on_param)
        self._wake.set()
        self._thread.join(timeout=5)
        try:
            self._write_pending()
            if self._fsync:
                os.fsync(self._fd)
        except OSError as e:  # disk full at shutdown: say so, still release the file
            log.error("ULog %s: final write failed: %s", self.path, e)
        with self._write_lock:
            os.close(self._fd)
            self._fd = -1

    def __enter__(self) -> "UlogLogger":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
