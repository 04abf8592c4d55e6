"""Mission storage, double-buffered like PX4's dataman: a new plan is written (and fsynced)
into the inactive slot, then one atomic rename of the index file switches to it. A crash or
a broken write at any point leaves the previous plan loadable; a corrupt slot (CRC mismatch)
falls back to the other one.

Files under storage_dir: mission_<type>_<slot>.json and missions.json (the index).
"""
from __future__ import annotations

import json
import math
import os
import tempfile
import zlib
from dataclasses import asdict, fields

from flightstack.topics import Mission, MissionItem, MissionType

_FIELDS = [f.name for f in fields(MissionItem)]
_INT_FIELDS = {"seq", "frame", "command", "x", "y", "current", "autocontinue", "mission_type"}


def mission_crc(items) -> int:
    """CRC32 over the items' wire fields (PX4's mission_id is a CRC32 of the plan)."""
    crc = 0
    for it in items:
        row = f"{it.seq},{it.frame},{it.command},{it.param1!r},{it.param2!r},{it.param3!r},{it.param4!r}," \
              f"{it.x},{it.y},{it.z!r},{it.autocontinue},{it.mission_type};"
        crc = zlib.crc32(row.encode(), crc)
    return crc & 0xFFFFFFFF


def _item_to_json(it: MissionItem) -> dict:
    d = asdict(it)
    for k, v in d.items():
        if isinstance(v, float) and not math.isfinite(v):
            d[k] = None if math.isnan(v) else str(v)
    return d


def _item_from_json(d: dict) -> MissionItem:
    kw = {}
    for k in _FIELDS:
        v = d.get(k, 0)
        if k in _INT_FIELDS:
            kw[k] = int(v)
        else:
            kw[k] = math.nan if v is None else float(v)
    return MissionItem(**kw)


def _atomic_write(path: str, data: dict) -> None:
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".tmp-", suffix=".json")
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(data, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


class MissionStore:
    def __init__(self, storage_dir: str | None = None):
        self.dir = storage_dir
        self._active: dict[int, Mission] = {}
        self._slot: dict[int, int] = {}
        self.load_errors: list[str] = []
        if storage_dir:
            os.makedirs(storage_dir, exist_ok=True)
            self._load()

    def get(self, mission_type: int) -> Mission | None:
        return self._active.get(int(mission_type))

    def items(self, mission_type: int) -> tuple[MissionItem, ...]:
        m = self.get(mission_type)
        return m.items if m is not None else ()

    def put(self, mission: Mission) -> bool:
        """Make `mission` the active plan of its type; False if it is the one already active."""
        t = int(mission.mission_type)
        mid = mission.mission_id or mission_crc(mission.items)
        cur = self._active.get(t)
        if cur is not None and cur.mission_id == mid and cur.items == mission.items:
            return False
        mission = Mission(mission.timestamp_us, t, tuple(mission.items), mid)
        if self.dir:
            slot = 1 - self._slot.get(t, 1)
            _atomic_write(self._slot_path(t, slot), {
                "mission_type": t, "mission_id": mid, "crc": mission_crc(mission.items),
                "timestamp_us": mission.timestamp_us, "items": [_item_to_json(i) for i in mission.items]})
            self._slot[t] = slot
            _atomic_write(self._index_path(), {str(k): v for k, v in self._slot.items()})
        self._active[t] = mission
        return True

    # ---- persistence --------------------------------------------------------------------
    def _slot_path(self, t: int, slot: int) -> str:
        return os.path.join(self.dir, f"mission_{t}_{slot}.json")

    def _index_path(self) -> str:
        return os.path.join(self.dir, "missions.json")

    def _read_slot(self, t: int, slot: int) -> Mission | None:
        try:
            with open(self._slot_path(t, slot)) as f:
                data = json.load(f)
            items = tuple(_item_from_json(d) for d in data["items"])
            if mission_crc(items) != int(data["crc"]):
                raise ValueError("CRC mismatch")
            return Mission(int(data.get("timestamp_us", 0)), t, items, int(data["mission_id"]))
        except FileNotFoundError:
            return None
        except (OSError, ValueError, KeyError, TypeError) as e:
            self.load_errors.append(f"mission slot {self._slot_path(t, slot)}: {e}")
            return None

    def _load(self) -> None:
        try:
            with open(self._index_path()) as f:
                index = {int(k): int(v) for k, v in json.load(f).items()}
        except FileNotFoundError:
            index = {}
        except (OSError, ValueError, AttributeError) as e:
            self.load_errors.append(f"mission index: {e}")
            index = {}
        for t in (MissionType.MISSION, MissionType.FENCE, MissionType.RALLY):
            t = int(t)
            first = index.get(t)
            order = [first, 1 - first] if first in (0, 1) else [0, 1]
            for slot in order:
                m = self._read_slot(t, slot)
                if m is not None:
                    self._active[t], self._slot[t] = m, slot
                    break
