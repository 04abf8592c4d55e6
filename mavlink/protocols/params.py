"""Parameter protocol (pure, over the ParamStore): list, read by name or index, set.

PX4 conventions: only INT32 (6) and REAL32 (9); INT32 values travel byte-wise in the float
field; a set that changes a value is echoed to the sender at once and broadcast on every
link one endpoint poll later (PX4's send_untransmitted; MAVSDK's Failure plugin learns a
change only from a PARAM_VALUE that is not the answer to its own request); the list
is sorted by name and param_index is the position in ParamStore.names(). Refusals:
an unknown name gets a STATUSTEXT and no echo (PX4); an out-of-range or mistyped value gets
the unchanged value echoed and a STATUSTEXT with the ParamError message.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass

from flightstack.params import INT32, ParamError, ParamStore

MAV_PARAM_TYPE_INT32 = 6
MAV_PARAM_TYPE_REAL32 = 9


@dataclass(frozen=True)
class ParamValue:
    name: str
    raw: bytes  # the 4 bytes of the value field
    type: int
    count: int
    index: int


@dataclass(frozen=True)
class Refusal:
    text: str
    severity: int = 4  # warning


def encode(store: ParamStore, name: str) -> ParamValue:
    decl = store.declaration(name)
    v = store.get(name)
    if decl.type is INT32:
        raw, t = struct.pack("<i", int(v)), MAV_PARAM_TYPE_INT32
    else:
        raw, t = struct.pack("<f", float(v)), MAV_PARAM_TYPE_REAL32
    return ParamValue(name, raw, t, len(store), store.index(name))


def decode(store: ParamStore, name: str, raw: bytes, param_type: int = MAV_PARAM_TYPE_INT32) -> float | int:
    """The value a PARAM_SET means, by the stored parameter's type (PX4: byte-wise).

    One courtesy beyond PX4: an INT32 parameter sent as REAL32 whose float is a whole number
    and whose byte-wise reading is out of range was C-cast by the sender (a plain pymavlink
    `param_set_send(name, 1)`), so the float is taken."""
    decl = store.declaration(name)
    if decl.type is INT32:
        as_int = struct.unpack("<i", raw)[0]
        if param_type == MAV_PARAM_TYPE_REAL32 and not decl.min <= as_int <= decl.max:
            f = struct.unpack("<f", raw)[0]
            if f == f and abs(f) < 2**31 and float(f).is_integer():
                return int(f)
        return as_int
    return struct.unpack("<f", raw)[0]


class ParamProtocol:
    """Per-link list streaming state; set/read are stateless."""

    def __init__(self, store: ParamStore, per_tick: int = 25):
        self.store = store
        self.per_tick = per_tick
        self._cursor: dict[tuple, int] = {}  # (link, addr) -> next index to send

    def request_list(self, link: str, addr) -> None:
        self._cursor[(link, addr)] = 0  # a new request restarts the list (PX4)

    def tick(self) -> list[tuple[str, tuple, ParamValue]]:
        """Next slice of each list download: (link, addr, value)."""
        out = []
        names = self.store.names()
        for key, i in list(self._cursor.items()):
            end = min(len(names), i + self.per_tick)
            for j in range(i, end):
                out.append((key[0], key[1], encode(self.store, names[j])))
            if end >= len(names):
                del self._cursor[key]
            else:
                self._cursor[key] = end
        return out

    def read(self, param_id: str, param_index: int) -> ParamValue | Refusal:
        names = self.store.names()
        if param_index >= 0:  # PX4: index wins when not -1
            if param_index >= len(names):
                return Refusal(f"[pm] param index {param_index} out of range (0..{len(names) - 1})")
            return encode(self.store, names[param_index])
        if param_id not in self.store:
            return Refusal(f"[pm] unknown param: {param_id}", severity=6)
        return encode(self.store, param_id)

    def set(self, param_id: str, raw: bytes, param_type: int) -> tuple[ParamValue | None, Refusal | None, bool]:
        """(value to echo or None, refusal or None, changed). When changed, the store's
        observers have already been told (the endpoint broadcasts from there)."""
        if param_id not in self.store:
            return None, Refusal(f"[pm] unknown param: {param_id}", severity=6), False
        try:
            value = decode(self.store, param_id, raw, param_type)
            decl = self.store.declaration(param_id)
            if decl.type is not INT32 and param_type == MAV_PARAM_TYPE_INT32:
                raise ParamError(f"{param_id} is FLOAT; sent as INT32")
            changed = self.store.set(param_id, value)
        except ParamError as e:
            return encode(self.store, param_id), Refusal(str(e)), False
        return encode(self.store, param_id), None, changed
