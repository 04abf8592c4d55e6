"""Tolerant ULog reading (pyulog underneath) and the exact records replay needs.

    r = read_ulog("flight.ulg")          # never raises on a cut or damaged data section
    if r.warning: print(r.warning)       # also emitted as a UlogReadWarning
    pos = r.dataset("vehicle_local_position")   # {'timestamp': array, 'x': array, ...}
    initial, changes = r.parameters()          # exact values when our logger wrote them
    commands = r.vehicle_commands()            # VehicleCommand objects, in log order

A file whose 16-byte header is not ULog raises UlogReadError: there is nothing to read.
"""
from __future__ import annotations

import contextlib
import io
import json
import math
import os
import struct
import warnings
from dataclasses import dataclass, field

import numpy as np
from pyulog import ULog
from pyulog.core import ULogException

from flightstack.logger import ulog_format as uf
from flightstack.topics import Mission, MissionItem, VehicleCommand


class UlogReadError(ValueError):
    """The file is not a ULog at all (or unreadable)."""


class UlogReadWarning(UserWarning):
    """The log was read only in part (truncated or corrupted)."""


@dataclass
class ScanResult:
    file_bytes: int
    good_bytes: int  # bytes up to the end of the last complete, well-formed message
    messages: int
    truncated: bool  # the file ends inside a message (killed writer, cut copy)
    bad_offset: int | None  # first byte where the framing stops making sense


def scan(path: str) -> ScanResult:
    """Walk the message framing without decoding payloads."""
    with open(path, "rb") as f:
        data = f.read()
    n = len(data)
    if n < 16 or data[:7] != uf.MAGIC:
        raise UlogReadError(f"{path}: not a ULog file (bad or missing header)")
    pos, count, known = 16, 0, uf.MSG_TYPES
    unpack = struct.Struct("<HB").unpack_from
    while pos + 3 <= n:
        size, mtype = unpack(data, pos)
        if mtype not in known or (mtype == 0x42 and count):  # 'B' only first
            return ScanResult(n, pos, count, False, pos)
        if pos + 3 + size > n:
            return ScanResult(n, pos, count, True, None)
        pos += 3 + size
        count += 1
    return ScanResult(n, pos, count, pos != n, None)


@dataclass
class UlogRead:
    path: str
    ulog: ULog
    scan: ScanResult
    warning: str | None = None
    pyulog_output: str = ""
    _cache: dict = field(default_factory=dict, repr=False)

    @property
    def ok(self) -> bool:
        return self.warning is None

    def topics(self) -> list[str]:
        return sorted({d.name for d in self.ulog.data_list})

    def dataset(self, name: str, multi_id: int = 0) -> dict[str, np.ndarray]:
        for d in self.ulog.data_list:
            if d.name == name and d.multi_id == multi_id:
                return d.data
        raise KeyError(f"{self.path}: no topic {name!r} in the log (has: {', '.join(self.topics())})")

    def info(self) -> dict:
        return dict(self.ulog.msg_info_dict)

    def last_timestamp_us(self) -> int:
        return int(self.ulog.last_timestamp)

    def parameters(self) -> tuple[dict[str, float | int], list[tuple[int, str, float | int]]]:
        """(initial values, [(t_us, name, value)] in-flight changes). Exact (float64) values
        when the log carries our m4_params records, else the float32 'P' messages."""
        u = self.ulog
        initial = dict(u.initial_parameters)
        exact = u.msg_info_dict.get("m4_params")
        if exact:
            initial.update(json.loads(exact))
        changes = [(int(ts), n, v) for ts, n, v in u.changed_parameters]
        rec = u.msg_info_multiple_dict.get("m4_param_change")
        if rec is not None:
            exact_changes = [json.loads("".join(parts)) for parts in rec]
            if len(exact_changes) == len(changes):
                changes = [(c["t_us"], c["name"], c["value"]) for c in exact_changes]
        return initial, changes

    def logged_strings(self) -> list[tuple[int, int, str]]:
        """[(timestamp_us, level 0..7, text)]."""
        return [(m.timestamp, m.log_level - ord("0"), m.message) for m in self.ulog.logged_messages]

    def vehicle_commands(self) -> list[VehicleCommand]:
        try:
            d = self.dataset("vehicle_command")
        except KeyError:
            return []
        out = []
        for i in range(len(d["timestamp"])):
            out.append(VehicleCommand(
                timestamp_us=int(d["timestamp"][i]), command=int(d["command"][i]),
                **{f"param{k}": float(d[f"param{k}"][i]) for k in range(1, 8)},
                source_system=int(d["source_system"][i]), source_component=int(d["source_component"][i]),
                confirmation=int(d["confirmation"][i]), frame=int(d["frame"][i])))
        return out

    def missions(self) -> list[Mission]:
        """Every Mission published during the flight, rebuilt from mission_item rows."""
        try:
            d = self.dataset("mission_item")
        except KeyError:
            return []
        out, items, key, expected = [], [], None, 0
        for i in range(len(d["timestamp"])):
            k = (int(d["timestamp"][i]), int(d["mission_id"][i]), int(d["mission_type"][i]))
            if key is not None and (k != key or len(items) == expected):
                out.append(Mission(key[0], key[2], tuple(items), key[1]))
                items = []
            key, expected = k, int(d["count"][i])
            items.append(MissionItem(
                seq=int(d["seq"][i]), frame=int(d["frame"][i]), command=int(d["command"][i]),
                param1=float(d["param1"][i]), param2=float(d["param2"][i]),
                param3=float(d["param3"][i]), param4=float(d["param4"][i]),
                x=_int_if_whole(d["x"][i]), y=_int_if_whole(d["y"][i]), z=float(d["z"][i]),
                current=int(d["current"][i]), autocontinue=int(d["autocontinue"][i]),
                mission_type=k[2]))
        if items:
            out.append(Mission(key[0], key[2], tuple(items), key[1]))
        return out


def _int_if_whole(v):
    v = float(v)
    return int(v) if math.isfinite(v) and v == int(v) else v


def read_ulog(path: str, topics: list[str] | None = None, warn: bool = True) -> UlogRead:
    """Read everything readable. A truncated file gives the data up to the last complete
    message; a corrupted one what pyulog recovers (up to the damage, plus what follows the
    next sync marker). Either way `warning` says what happened and where."""
    path = os.fspath(path)
    try:
        sc = scan(path)
    except OSError as e:
        raise UlogReadError(f"{path}: cannot read: {e}") from None
    out = io.StringIO()
    try:
        with contextlib.redirect_stdout(out):
            u = ULog(path, topics)
    except ULogException as e:
        raise UlogReadError(f"{path}: {e}") from None
    problems = []
    if sc.bad_offset is not None:
        problems.append(f"corrupted data at byte {sc.bad_offset} of {sc.file_bytes}")
    elif sc.truncated:
        problems.append(f"truncated: the last message is cut off at byte {sc.good_bytes} of "
                        f"{sc.file_bytes}")
    if u.file_corruption and sc.bad_offset is None:
        problems.append("pyulog reports corrupted messages")
    warning = None
    if problems:
        warning = (f"{path}: {'; '.join(problems)}; read up to the last good message "
                   f"(t = {u.last_timestamp / 1e6:.3f} s)")
        if warn:
            warnings.warn(warning, UlogReadWarning, stacklevel=2)
    return UlogRead(path, u, sc, warning, out.getvalue())
