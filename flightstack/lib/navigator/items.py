"""Mission item semantics shared by validation and execution: which commands we fly, which
carry a position, and how an item's coordinates become local NED."""
from __future__ import annotations

import math

import numpy as np

from flightstack import mav_enums as mav
from flightstack.lib.geo import LocalProjection
from flightstack.topics import HomePosition, MissionItem

POSITIONAL = frozenset({mav.NAV_WAYPOINT, mav.NAV_LOITER_UNLIM, mav.NAV_LOITER_TIME, mav.NAV_LAND,
                        mav.NAV_TAKEOFF})
NON_POSITIONAL = frozenset({mav.NAV_RETURN_TO_LAUNCH, mav.NAV_DELAY, mav.DO_JUMP, mav.DO_CHANGE_SPEED,
                            mav.DO_SET_HOME})
SUPPORTED = POSITIONAL | NON_POSITIONAL
# Items where lat = lon = 0 means "here" (QGC writes 0, 0 for takeoff / land at current position).
HERE_ALLOWED = frozenset({mav.NAV_TAKEOFF, mav.NAV_LAND})
COMMAND_NAMES = {
    mav.NAV_WAYPOINT: "NAV_WAYPOINT", mav.NAV_LOITER_UNLIM: "NAV_LOITER_UNLIM",
    mav.NAV_LOITER_TIME: "NAV_LOITER_TIME", mav.NAV_RETURN_TO_LAUNCH: "NAV_RETURN_TO_LAUNCH",
    mav.NAV_LAND: "NAV_LAND", mav.NAV_TAKEOFF: "NAV_TAKEOFF", mav.NAV_DELAY: "NAV_DELAY",
    mav.DO_JUMP: "DO_JUMP", mav.DO_CHANGE_SPEED: "DO_CHANGE_SPEED", mav.DO_SET_HOME: "DO_SET_HOME",
}


def lat_lon_deg(item: MissionItem) -> tuple[float, float]:
    return float(item.x) * 1e-7, float(item.y) * 1e-7


def has_horizontal(item: MissionItem) -> bool:
    return not (item.x == 0 and item.y == 0 and item.command in HERE_ALLOWED)


def altitude_amsl(item: MissionItem, home_alt_m: float) -> float:
    return float(item.z) + (home_alt_m if item.frame in mav.RELATIVE_FRAMES else 0.0)


def item_position_ned(item: MissionItem, origin: LocalProjection, home: HomePosition | None) -> np.ndarray:
    """Local NED of a positional item; x/y are NaN when the item means "here"."""
    home_alt = home.alt_m if home is not None and home.valid else origin.ref_alt_m
    alt = altitude_amsl(item, home_alt)
    if has_horizontal(item):
        lat, lon = lat_lon_deg(item)
        n, e, d = origin.to_ned(lat, lon, alt)
        return np.array([n, e, d])
    return np.array([math.nan, math.nan, origin.ref_alt_m - alt])


def item_yaw_rad(item: MissionItem) -> float:
    """param4 yaw (deg) of waypoint-like items, NaN when free."""
    if item.command in (mav.NAV_WAYPOINT, mav.NAV_TAKEOFF, mav.NAV_LAND, mav.NAV_LOITER_TIME) and \
            math.isfinite(item.param4):
        return math.radians(item.param4)
    return math.nan
