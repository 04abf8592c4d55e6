"""Missions (mission, fence, rally plans) and accepted failure injections."""
from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum


class MissionType(IntEnum):
    MISSION = 0
    FENCE = 1
    RALLY = 2


@dataclass(frozen=True)
class MissionItem:
    """One MISSION_ITEM_INT, PX4 numbering (seq 0 = first real item). x, y are lat/lon
    in degrees * 1e7 for global frames (as on the wire), metres for local frames."""

    seq: int
    frame: int
    command: int
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    current: int = 0
    autocontinue: int = 1
    mission_type: int = 0


@dataclass(frozen=True)
class Mission:
    """A complete, validated plan of one mission_type, published once an upload finishes.

    The navigator stores it (double-buffered, persisted) and flies the MISSION type; the
    geofence reads FENCE. Downloads serve the newest one of each type."""

    timestamp_us: int
    mission_type: int
    items: tuple[MissionItem, ...]
    mission_id: int = 0  # CRC32 of the items, as PX4's mission_id


@dataclass(frozen=True)
class FailureInjection:
    """An accepted MAV_CMD_INJECT_FAILURE (unit, type, 1-based instance, 0 = all).

    For SYSTEM_MOTOR the SITL applies it in the plant: OFF = complete loss, SLOW = lose
    `fraction` of the thrust, OK = restore."""

    timestamp_us: int
    unit: int
    failure_type: int
    instance: int
    fraction: float = 1.0
