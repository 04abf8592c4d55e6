"""Reads a recording back with Rerun's own reader (`rerun.chunk.RrdReader`): what `m4 view
--print` shows and what the tests assert on."""
from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from sitl.viewer import RRD_NAME
from sitl.viewer.layout import TIMELINE


class RecordingError(ValueError):
    """A run folder without a recording, or a file Rerun cannot read."""


def find_recording(run: str) -> str:
    """The .rrd of a run folder (or the file itself); a clear error if there is none."""
    path = os.path.join(run, RRD_NAME) if os.path.isdir(run) else run
    if not os.path.exists(path):
        if os.path.isdir(run):
            raise RecordingError(f"{run}: no {RRD_NAME} in this run folder (was it recorded with --no-record?)")
        raise RecordingError(f"{run}: no such run folder or recording")
    if not path.endswith(".rrd"):
        raise RecordingError(f"{path}: not a Rerun recording (.rrd)")
    return path


@dataclass
class Summary:
    path: str
    entities: dict[str, int]  # entity path -> rows on the timeline (static entities: 0)
    t_min_s: float
    t_max_s: float


def _chunks(path: str):
    from rerun.chunk import RrdReader
    try:
        reader = RrdReader(path)
        return list(reader.stream())
    except Exception as e:  # the reader's own errors are not ours to name
        raise RecordingError(f"{path}: Rerun cannot read it: {e}") from None


def summary(path: str) -> Summary:
    entities: dict[str, int] = {}
    lo, hi = np.inf, -np.inf
    for ch in _chunks(path):
        ent = ch.entity_path
        if ent.startswith("/__"):
            continue  # Rerun's own properties
        entities.setdefault(ent, 0)
        if ch.is_static or TIMELINE not in ch.timeline_names:
            continue
        t = _seconds(ch.to_record_batch().column(TIMELINE))
        entities[ent] += len(t)
        if len(t):
            lo, hi = min(lo, float(t.min())), max(hi, float(t.max()))
    if not entities:
        raise RecordingError(f"{path}: the recording holds no entities")
    return Summary(path, dict(sorted(entities.items())), float(lo), float(hi))


def rows(path: str, entity: str, column: str, numeric: bool = True) -> tuple[np.ndarray, list]:
    """Time (s) and per-row values of one component column ("Archetype:field") of an entity
    on the timeline, sorted by time; float arrays unless numeric=False."""
    ts, vs = [], []
    for ch in _chunks(path):
        if ch.entity_path != entity or ch.is_static:
            continue
        b = ch.to_record_batch()
        if column not in b.schema.names:
            continue
        ts.append(_seconds(b.column(TIMELINE)))
        vs.extend((np.asarray(v, dtype=float) if numeric else v) for v in b.column(column).to_pylist())
    if not ts:
        raise RecordingError(f"{path}: no {column} at {entity}")
    t = np.concatenate(ts)
    order = np.argsort(t, kind="stable")
    return t[order], [vs[k] for k in order]


def scalars(path: str, entity: str) -> tuple[np.ndarray, np.ndarray]:
    """Time (s) and values [n, k] of a Scalars entity, sorted by time."""
    t, v = rows(path, entity, "Scalars:scalars")
    return t, np.array(v)


def position_at(path: str, t_s: float, entity: str = "/world/m4") -> np.ndarray:
    """The robot's logged position (world NED, m) at the last sample at or before t_s."""
    best_t, best_p = -np.inf, None
    for ch in _chunks(path):
        if ch.entity_path != entity or ch.is_static:
            continue
        b = ch.to_record_batch()
        t = _seconds(b.column(TIMELINE))
        ok = np.nonzero(t <= t_s + 1e-9)[0]
        if len(ok) and t[ok].max() > best_t:
            k = ok[np.argmax(t[ok])]
            best_t, best_p = t[k], np.asarray(b.column("Transform3D:translation")[int(k)].as_py(), dtype=float)
    if best_p is None:
        raise RecordingError(f"{path}: no pose of {entity} at or before {t_s:.2f} s")
    return best_p.reshape(3)


def _seconds(col) -> np.ndarray:
    """A duration timeline column as float seconds."""
    return col.to_numpy(zero_copy_only=False).astype("timedelta64[ns]").astype(np.int64) * 1e-9
