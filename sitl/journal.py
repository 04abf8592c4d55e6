"""The inbound stream of a run: everything that came from outside the stack, with its
simulated time, so `m4 replay` can re-fly the run exactly.

Journalled topics: VehicleCommand, Mission, ManualControl, OffboardSetpoint, GcsHeartbeat,
plus parameter changes. One JSON object per line (`inputs.jsonl` in the run folder),
written as they happen and flushed, so a killed run keeps its inputs.
"""
from __future__ import annotations

import dataclasses
import json
import math
from typing import IO, Iterator

import numpy as np

from flightstack import topics as T

JOURNALLED = {cls.__name__: cls for cls in (T.VehicleCommand, T.Mission, T.ManualControl,
                                            T.OffboardSetpoint, T.GcsHeartbeat)}


def _encode(v):
    if isinstance(v, np.ndarray):
        return {"__nd__": [_encode(x) for x in v.tolist()]}
    if isinstance(v, float) and not math.isfinite(v):
        return {"__f__": repr(v)}
    if isinstance(v, tuple):
        return [_encode(x) for x in v]
    if dataclasses.is_dataclass(v):
        return {f.name: _encode(getattr(v, f.name)) for f in dataclasses.fields(v)}
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    return v


def _decode_float(v):
    if isinstance(v, dict) and "__f__" in v:
        return float(v["__f__"])
    if isinstance(v, list):
        return [_decode_float(x) for x in v]
    return v


def _decode(cls, d: dict):
    kw = {}
    for f in dataclasses.fields(cls):
        if f.name not in d:
            continue
        v = d[f.name]
        if isinstance(v, dict) and "__nd__" in v:
            v = np.array(_decode_float(v["__nd__"]), dtype=float)
        elif f.name == "items":
            v = tuple(T.MissionItem(**{k: _decode_float(x) for k, x in it.items()}) for it in v)
        else:
            v = _decode_float(v)
        kw[f.name] = v
    return cls(**kw)


class InputJournal:
    """A bus tap + parameter observer writing the inbound stream to a file."""

    def __init__(self, f: IO[str]):
        self._f = f

    def __call__(self, msg) -> None:
        name = type(msg).__name__
        if name in JOURNALLED:
            self._write({"t_us": msg.timestamp_us, "topic": name, "msg": _encode(msg)})

    def param_changed(self, now_us: int, name: str, value) -> None:
        self._write({"t_us": now_us, "param": name, "value": value})

    def _write(self, rec: dict) -> None:
        self._f.write(json.dumps(rec) + "\n")
        self._f.flush()


def read(path: str) -> Iterator[dict]:
    """Entries in order; a truncated last line (killed run) is skipped."""
    with open(path) as f:
        for line in f:
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                break
            if "topic" in rec:
                rec["msg"] = _decode(JOURNALLED[rec["topic"]], rec["msg"])
            yield rec
