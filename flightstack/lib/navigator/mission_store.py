"""Mission storage, double-buffered like PX4's dataman: a new plan is written (and fsynced)
into the inactive slot, then one atomic rename of the index file switches to it. A crash or
a broken write at any point leaves the previous plan loadable; a damaged slot (truncated,
garbage, CRC mismatch) is reported in `load_errors` (one sentence) and the other slot, the
previous good plan, is used. Each slot carries a write counter, so a damaged index still
finds the newer slot.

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
        self._writes = 0  # write counter stored in each slot: the higher one is newer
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
            self._writes += 1
            _atomic_write(self._slot_path(t, slot), {
                "mission_type": t, "mission_id": mid, "crc": mission_crc(mission.items), "write": self._writes,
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

    def _read_slot(self, t: int, slot: int) -> tuple[Mission, int] | None | str:
        """(plan, write counter), None when the slot does not exist, or why it is damaged."""
        try:
            with open(self._slot_path(t, slot), "rb") as f:
                data = json.loads(f.read().decode("utf-8"))
            items = tuple(_item_from_json(d) for d in data["items"])
            if int(data["mission_type"]) != t:
                raise ValueError(f"holds mission type {data['mission_type']}")
            if mission_crc(items) != int(data["crc"]):
                raise ValueError("CRC mismatch")
            return Mission(int(data.get("timestamp_us", 0)), t, items, int(data["mission_id"])), \
                int(data.get("write", 0))
        except FileNotFoundError:
            return None
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as e:
            return f"{type(e).__name__}: {e}" if not isinstance(e, ValueError) else str(e)

    def _load(self) -> None:
        try:
            with open(self._index_path(), "rb") as f:
                index = {int(k): int(v) for k, v in json.loads(f.read().decode("utf-8")).items()}
        except FileNotFoundError:
            index = {}
        except (OSError, ValueError, AttributeError, TypeError) as e:
            self.load_errors.append(f"mission index {self._index_path()} is damaged ({e}); "
                                    f"using the newest intact slot of each plan.")
            index = {}
        for t in (MissionType.MISSION, MissionType.FENCE, MissionType.RALLY):
            t = int(t)
            slots = {slot: self._read_slot(t, slot) for slot in (0, 1)}
            good = {k: v for k, v in slots.items() if isinstance(v, tuple)}
            first = index.get(t)
            if first not in (0, 1):  # no index: the slot written last
                first = max(good, key=lambda k: good[k][1]) if good else 0
            use = first if first in good else (1 - first if (1 - first) in good else None)
            for slot, why in slots.items():
                if isinstance(why, str):
                    name = os.path.basename(self._slot_path(t, slot))
                    other = os.path.basename(self._slot_path(t, 1 - slot))
                    then = ("no intact copy of this plan is left" if use is None else
                            f"using the previous plan from {other}" if slot == first else
                            f"the current plan in {other} is intact")
                    self.load_errors.append(f"{_TYPE_NAMES[t]} storage {name} is damaged ({why}); {then}.")
            if use is not None:
                self._active[t], self._slot[t] = good[use][0], use
                self._writes = max(self._writes, good[use][1])
        for m in (self._read_slot(t, s) for t in range(3) for s in (0, 1)):
            if isinstance(m, tuple):
                self._writes = max(self._writes, m[1])


_TYPE_NAMES = {0: "Mission", 1: "Fence", 2: "Rally"}
