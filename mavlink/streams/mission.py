"""MISSION_CURRENT (1 Hz and on change, with mission_state and mission_id) and
MISSION_ITEM_REACHED (on each reached item, then repeated at 1 Hz up to 10 times, as
PX4's mission manager does)."""
from __future__ import annotations

from flightstack.topics import NavState, VehicleStatus
from mavlink.dialect import MAV, MissionCurrentExt
from mavlink.streams.base import Stream

NO_MISSION, NOT_STARTED = 1, 2
REACHED_REPEATS = 10


def mission_current_fields(ctx) -> tuple:
    missions = ctx.missions
    m = missions.get(0)
    items = m.items if m is not None else ()
    ids = tuple((missions[k].mission_id if missions.get(k) is not None else 0) for k in (0, 1, 2))
    r = ctx.mission_result
    if r is not None and items and (r.mission_id == ids[0] or (r.mission_id == 0 and r.timestamp_us >= m.timestamp_us)):
        seq, total, state = int(r.seq_current), int(r.seq_total or len(items)), int(r.mission_state)
    elif items:
        seq, total, state = 0, len(items), NOT_STARTED
    else:
        seq, total, state = 0, 0, NO_MISSION
    st = ctx.latest(VehicleStatus)
    in_mission = st is not None and int(st.nav_state) == int(NavState.AUTO_MISSION)
    mode = 0 if not items else (1 if in_mission else 2)
    return (max(0, min(65535, seq)), max(0, min(65535, total)), state, mode) + ids


class MissionCurrent(Stream):
    name, msg_id = "MISSION_CURRENT", MAV.MAVLINK_MSG_ID_MISSION_CURRENT

    def __init__(self):
        super().__init__()
        self._sent = None

    def urgent(self, ctx):
        return self._sent is not None and mission_current_fields(ctx) != self._sent

    def make(self, ctx):
        f = mission_current_fields(ctx)
        self._sent = f
        return MissionCurrentExt(*f)


class MissionItemReached(Stream):
    name, msg_id = "MISSION_ITEM_REACHED", MAV.MAVLINK_MSG_ID_MISSION_ITEM_REACHED

    def __init__(self):
        super().__init__()
        self._last = -1
        self._repeats = REACHED_REPEATS
        self._fresh: list[int] = []

    def urgent(self, ctx):
        if ctx.reached_events:
            self._fresh = list(ctx.reached_events)
            self._last = self._fresh[-1]
            self._repeats = 0
            return True
        return False

    def make(self, ctx):
        if self._fresh:  # every item reached since the last poll, in order
            out = [MAV.MAVLink_mission_item_reached_message(s) for s in self._fresh]
            self._fresh = []
            return out
        if self._last < 0 or self._repeats >= REACHED_REPEATS:
            return None
        self._repeats += 1
        return MAV.MAVLink_mission_item_reached_message(self._last)
