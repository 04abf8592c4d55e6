"""Mission protocol, one transfer state machine per link (pure: messages and time in,
replies / published missions / status texts out).

PX4 behaviour (mavlink_mission.cpp): upload MISSION_COUNT -> MISSION_REQUEST_INT(seq) ...
-> MISSION_ACK, re-requesting the expected item every 250 ms and giving up after 5 s without
traffic; items out of sequence are ignored (the re-request recovers); a float MISSION_ITEM
switches the requests to float MISSION_REQUEST as PX4 does. Download MISSION_REQUEST_LIST ->
MISSION_COUNT -> REQUEST(_INT)/ITEM_INT -> the GCS's ACK, always answering with ITEM_INT.
PX4 numbering: seq 0 is the first real item. A finished upload is validated as a whole;
only then is a `Mission` published (the navigator stores it), so a failed or abandoned
upload never stores anything. MISSION, FENCE and RALLY are separate plans; validation is
flightstack.lib.navigator.validation.validate_mission (a MISSION also against the stored fence).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

from flightstack.lib.navigator.mission_store import mission_crc  # one plan id, shared with the navigator
from flightstack.topics import Mission, MissionItem
from mavlink.dialect import GLOBAL_FRAMES, MAV, MISSION_FRAME, MissionAckExt, MissionCountExt

MISSION, FENCE, RALLY, ALL = 0, 1, 2, 255
TYPES = (MISSION, FENCE, RALLY)
TYPE_NAMES = {MISSION: "mission", FENCE: "fence", RALLY: "rally"}
# PX4 dataman capacities (DM_KEY_WAYPOINTS_OFFBOARD, DM_KEY_FENCE_POINTS, DM_KEY_SAFE_POINTS).
CAPACITY = {MISSION: 500, FENCE: 64, RALLY: 8}
RETRY_US = 250_000
TIMEOUT_US = 5_000_000
MISSIONPLANNER_COMPID = 190

ACCEPTED, ERROR, UNSUPPORTED, NO_SPACE, INVALID_SEQUENCE, CANCELLED = 0, 1, 3, 4, 13, 15
INT32_MIN, INT32_MAX = -2**31, 2**31 - 1

Validator = Callable[..., tuple[int, str]]  # validate_mission(items, type, params, home, fence=())


@dataclass(frozen=True)
class Reply:
    msg: object  # a pymavlink message, addressed to the transfer partner
    addr: tuple


@dataclass(frozen=True)
class Publish:
    mission: Mission


@dataclass(frozen=True)
class Text:
    text: str
    severity: int = 2  # critical, as PX4's mission errors


def _to_int32(v: float, scale: float) -> int:
    if not math.isfinite(v):
        return INT32_MAX
    return int(max(INT32_MIN, min(INT32_MAX, round(v * scale))))


def item_from_msg(m, mission_type: int) -> MissionItem:
    """MissionItem from MISSION_ITEM_INT (wire values) or float MISSION_ITEM (converted)."""
    if m.get_type() == "MISSION_ITEM_INT":
        x, y = int(m.x), int(m.y)
    elif m.frame in GLOBAL_FRAMES:
        x, y = _to_int32(m.x, 1e7), _to_int32(m.y, 1e7)
    elif m.frame == MISSION_FRAME:
        x, y = _to_int32(m.x, 1.0), _to_int32(m.y, 1.0)
    else:  # local frames: metres * 1e4 on the INT wire
        x, y = _to_int32(m.x, 1e4), _to_int32(m.y, 1e4)
    return MissionItem(seq=int(m.seq), frame=int(m.frame), command=int(m.command),
                       param1=float(m.param1), param2=float(m.param2), param3=float(m.param3),
                       param4=float(m.param4), x=x, y=y, z=float(m.z), current=int(m.current),
                       autocontinue=int(m.autocontinue), mission_type=mission_type)


def default_validator() -> Validator:
    from flightstack.lib.navigator.validation import validate_mission
    return validate_mission


@dataclass
class _Transfer:
    state: str = "idle"  # idle | getlist (upload) | sendlist (download)
    sysid: int = 0
    compid: int = 0
    addr: tuple = ()
    mission_type: int = 0
    count: int = 0
    seq: int = 0  # upload: next expected item
    items: list = field(default_factory=list)
    int_mode: bool = True
    last_recv_us: int = 0
    last_sent_us: int = 0


class MissionProtocol:
    def __init__(self, sysid: int, compid: int, missions: dict[int, Mission],
                 validator: Validator | None = None, current_seq: Callable[[], int] = lambda: 0):
        self.sysid, self.compid = sysid, compid
        self.missions = missions  # endpoint-owned: the last accepted plan per type
        self.validator = validator
        self.current_seq = current_seq
        self.t = _Transfer()
        self.counters = {"uploads_accepted": 0, "uploads_refused": 0, "uploads_timed_out": 0,
                         "downloads": 0, "ignored": 0}

    # ---- helpers ------------------------------------------------------------------------
    def _for_us(self, m) -> bool:
        return m.target_system == self.sysid and m.target_component in (self.compid, MISSIONPLANNER_COMPID, 0)

    def _is_partner(self, src) -> bool:
        return (self.t.sysid, self.t.compid) == src

    def _ack(self, src, addr, result: int, mission_type: int, opaque_id: int = 0) -> Reply:
        return Reply(MissionAckExt(src[0], src[1], result, mission_type, opaque_id), addr)

    def _request(self, now_us: int) -> Reply:
        t = self.t
        t.last_sent_us = now_us
        cls = MAV.MAVLink_mission_request_int_message if t.int_mode else MAV.MAVLink_mission_request_message
        return Reply(cls(t.sysid, t.compid, t.seq, t.mission_type), t.addr)

    def _items(self, mission_type: int) -> tuple:
        m = self.missions.get(mission_type)
        return m.items if m is not None else ()

    def busy_uploading(self) -> bool:
        return self.t.state == "getlist"

    # ---- inbound ------------------------------------------------------------------------
    def handle(self, m, src: tuple[int, int], addr, now_us: int, params=None, home=None) -> list:
        name = m.get_type()
        fn = getattr(self, "_on_" + name.lower(), None)
        if fn is None or not self._for_us(m):
            self.counters["ignored"] += 1
            return []
        return fn(m, src, addr, now_us, params, home)

    def _on_mission_count(self, m, src, addr, now_us, params, home):
        mt = int(getattr(m, "mission_type", 0))
        t = self.t
        if mt not in TYPES:
            return [self._ack(src, addr, UNSUPPORTED, mt), Text(f"Mission type {mt} not supported")]
        if t.state == "getlist":
            if not self._is_partner(src):
                return [self._ack(src, addr, ERROR, mt), Text("Mission upload busy: another transfer is running")]
            if t.seq == 0 and t.mission_type == mt and t.count == m.count:
                t.last_recv_us = now_us  # our first request was lost: ask again
                t.addr = addr
                return [self._request(now_us)]
            # the same GCS started over: drop the unfinished upload (nothing was stored)
        if m.count > CAPACITY[mt]:
            return [self._ack(src, addr, NO_SPACE, mt),
                    Text(f"Mission upload refused: {m.count} {TYPE_NAMES[mt]} items, at most {CAPACITY[mt]}")]
        if m.count == 0:  # an empty upload clears the plan
            self.t = _Transfer()
            return [Publish(Mission(timestamp_us=now_us, mission_type=mt, items=(), mission_id=0)),
                    self._ack(src, addr, ACCEPTED, mt, 0)]
        self.t = _Transfer(state="getlist", sysid=src[0], compid=src[1], addr=addr, mission_type=mt,
                           count=int(m.count), seq=0, last_recv_us=now_us)
        return [self._request(now_us)]

    def _on_item(self, m, src, addr, now_us, params, home, is_int: bool):
        t = self.t
        mt = int(getattr(m, "mission_type", 0))
        if t.state != "getlist" or not self._is_partner(src) or mt != t.mission_type or m.seq != t.seq:
            self.counters["ignored"] += 1  # stray or repeated item: the re-request timer recovers
            return []
        t.int_mode = is_int
        t.addr = addr
        t.last_recv_us = now_us
        t.items.append(item_from_msg(m, mt))
        t.seq += 1
        if t.seq < t.count:
            return [self._request(now_us)]
        return self._finish_upload(src, now_us, params, home)

    def _on_mission_item_int(self, m, src, addr, now_us, params, home):
        return self._on_item(m, src, addr, now_us, params, home, True)

    def _on_mission_item(self, m, src, addr, now_us, params, home):
        return self._on_item(m, src, addr, now_us, params, home, False)

    def _finish_upload(self, src, now_us, params, home) -> list:
        t = self.t
        items = tuple(t.items)
        self.t = _Transfer()
        validator = self.validator or default_validator()
        try:  # a MISSION is also checked against the stored geofence
            fence = self._items(FENCE) if t.mission_type == MISSION else ()
            result, text = validator(items, t.mission_type, params, home, fence=fence)
        except Exception as e:  # a validator bug must not leave a half-accepted plan
            result, text = ERROR, f"validation failed: {type(e).__name__}: {e}"
        if int(result) != ACCEPTED:
            self.counters["uploads_refused"] += 1
            if not text.startswith("Mission rejected"):
                text = f"Mission rejected: {text}" if text else "Mission rejected"
            return [self._ack(src, t.addr, int(result), t.mission_type), Text(text)]
        crc = mission_crc(items)
        self.counters["uploads_accepted"] += 1
        mission = Mission(timestamp_us=now_us, mission_type=t.mission_type, items=items, mission_id=crc)
        return [Publish(mission), self._ack(src, t.addr, ACCEPTED, t.mission_type, crc)]

    def _on_mission_request_list(self, m, src, addr, now_us, params, home):
        mt = int(getattr(m, "mission_type", 0))
        if mt not in TYPES:
            return [self._ack(src, addr, UNSUPPORTED, mt)]
        if self.t.state == "getlist" and not self._is_partner(src):
            return [self._ack(src, addr, ERROR, mt), Text("Mission download refused: an upload is running")]
        items = self._items(mt)
        mission = self.missions.get(mt)
        crc = mission.mission_id if mission is not None else 0
        self.counters["downloads"] += 1
        if items:
            self.t = _Transfer(state="sendlist", sysid=src[0], compid=src[1], addr=addr, mission_type=mt,
                               count=len(items), last_recv_us=now_us, last_sent_us=now_us)
        else:
            self.t = _Transfer()
        return [Reply(MissionCountExt(src[0], src[1], len(items), mt, crc), addr)]

    def _on_request(self, m, src, addr, now_us):
        mt = int(getattr(m, "mission_type", 0))
        t = self.t
        if t.state == "getlist":
            self.counters["ignored"] += 1
            return []
        items = self._items(mt)
        if not 0 <= m.seq < len(items):
            if t.state == "sendlist" and self._is_partner(src):
                self.t = _Transfer()
            return [self._ack(src, addr, INVALID_SEQUENCE, mt),
                    Text(f"Mission download: item {m.seq} requested, {len(items)} stored")]
        if t.state == "sendlist" and self._is_partner(src):
            t.last_recv_us, t.addr = now_us, addr
        it = items[m.seq]
        current = 1 if (mt == MISSION and m.seq == self.current_seq()) else 0
        msg = MAV.MAVLink_mission_item_int_message(
            src[0], src[1], it.seq, it.frame, it.command, current, it.autocontinue, it.param1, it.param2,
            it.param3, it.param4, it.x, it.y, it.z, mt)
        return [Reply(msg, addr)]

    def _on_mission_request_int(self, m, src, addr, now_us, params, home):
        return self._on_request(m, src, addr, now_us)

    def _on_mission_request(self, m, src, addr, now_us, params, home):
        return self._on_request(m, src, addr, now_us)  # spec: answer with ITEM_INT anyway

    def _on_mission_ack(self, m, src, addr, now_us, params, home):
        t = self.t
        if not self._is_partner(src):
            return []
        if t.state == "sendlist":
            self.t = _Transfer()  # the GCS has all items
        elif t.state == "getlist" and m.type == CANCELLED:
            self.t = _Transfer()  # the GCS gave up (MAVSDK cancel): nothing stored
            return [Text("Mission upload cancelled by the ground station; nothing stored", 4)]
        return []

    def _on_mission_clear_all(self, m, src, addr, now_us, params, home):
        mt = int(getattr(m, "mission_type", 0))
        if mt not in (*TYPES, ALL):
            return [self._ack(src, addr, UNSUPPORTED, mt)]
        if self.t.state == "getlist" and not self._is_partner(src):
            return [self._ack(src, addr, ERROR, mt), Text("Mission clear refused: an upload is running")]
        self.t = _Transfer()
        out: list = [Publish(Mission(timestamp_us=now_us, mission_type=k, items=(), mission_id=0))
                     for k in (TYPES if mt == ALL else (mt,))]
        out.append(self._ack(src, addr, ACCEPTED, mt))
        return out

    def _on_mission_write_partial_list(self, m, src, addr, now_us, params, home):
        return [self._ack(src, addr, UNSUPPORTED, int(getattr(m, "mission_type", 0))),
                Text("Partial mission updates are not supported; upload the whole plan", 4)]

    # ---- time ---------------------------------------------------------------------------
    def tick(self, now_us: int) -> list:
        t = self.t
        if t.state == "idle":
            return []
        if now_us - t.last_recv_us > TIMEOUT_US:
            self.t = _Transfer()
            if t.state == "getlist":
                self.counters["uploads_timed_out"] += 1
                return [Reply(MissionAckExt(t.sysid, t.compid, CANCELLED, t.mission_type, 0), t.addr),
                        Text(f"Operation timeout: {TYPE_NAMES[t.mission_type]} upload stopped at item "
                             f"{t.seq} of {t.count}; nothing stored")]
            return []
        if t.state == "getlist" and now_us - t.last_sent_us >= RETRY_US:
            return [self._request(now_us)]  # downloads are driven by the GCS's own retries
        return []
