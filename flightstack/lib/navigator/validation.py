"""Mission validation at upload (PX4 MissionFeasibilityChecker in small): a pure function.

    code, message = validate_mission(items, mission_type, params, home, fence=())

code is a MAV_MISSION_RESULT (0 = ACCEPTED); on refusal message names the item,
"Mission rejected: item 3: ...", ready for STATUSTEXT. The MAVLink layer calls it when an
upload completes and publishes a Mission topic only when it passes, so nothing stored changes.
"""
from __future__ import annotations

import math

from flightstack import mav_enums as mav
from flightstack.lib.geo import HOME_ALT_M, HOME_LAT_DEG, HOME_LON_DEG, LocalProjection
from flightstack.lib.navigator.geofence import FenceError, Geofence, parse_fence
from flightstack.lib.navigator.items import (COMMAND_NAMES, HERE_ALLOWED, NON_POSITIONAL, POSITIONAL,
                                             SUPPORTED, altitude_amsl, has_horizontal, lat_lon_deg)
from flightstack.topics import HomePosition, MissionItem, MissionType

MAX_DISTANCE_FROM_HOME_M = 100_000.0
MAX_ABS_ALT_M = 10_000.0
MAX_SPEED_M_S = 50.0


class _Reject(Exception):
    def __init__(self, code: int, index: int, text: str):
        super().__init__(text)
        self.code, self.index, self.text = code, index, text


def _param(params, name: str, default: float) -> float:
    if params is None:
        return default
    try:
        return float(params.get(name))
    except Exception:  # unknown name in a partial store / plain dict without the key
        return default


def validate_mission(items, mission_type: int, params=None, home: HomePosition | None = None,
                     fence=()) -> tuple[int, str]:
    """Check a complete upload. `params` is the ParamStore (or anything with get(name));
    `home` defaults to PX4 SITL's; `fence` (FENCE items) also bounds MISSION waypoints."""
    items = tuple(items)
    try:
        if mission_type == MissionType.MISSION:
            _check_mission(items, params, home, fence)
        elif mission_type == MissionType.FENCE:
            _check_sequence(items, mission_type)
            for i, it in enumerate(items):
                if it.frame not in mav.GLOBAL_FRAMES:
                    raise _Reject(mav.MISSION_UNSUPPORTED_FRAME, i, f"frame {it.frame} not supported for fence items")
            try:
                parse_fence(items)
            except FenceError as e:
                raise _Reject(e.code, e.index, str(e).split(": ", 1)[1]) from None
        elif mission_type == MissionType.RALLY:
            _check_sequence(items, mission_type)
            for i, it in enumerate(items):
                if it.command != mav.NAV_RALLY_POINT:
                    raise _Reject(mav.MISSION_UNSUPPORTED, i, f"command {it.command} is not a rally point")
                if it.frame not in mav.GLOBAL_FRAMES:
                    raise _Reject(mav.MISSION_UNSUPPORTED_FRAME, i, f"frame {it.frame} not supported")
                _check_coordinates(i, it, params, home, None, check_fence=False)
        else:
            return mav.MISSION_UNSUPPORTED, f"Mission rejected: mission type {mission_type} not supported"
    except _Reject as r:
        return r.code, f"Mission rejected: item {r.index}: {r.text}"
    return mav.MISSION_ACCEPTED, ""


def _check_sequence(items, mission_type: int) -> None:
    for i, it in enumerate(items):
        if it.seq != i:
            raise _Reject(mav.MISSION_INVALID_SEQUENCE, i, f"sequence number {it.seq}, expected {i}")
        if it.mission_type != mission_type:
            raise _Reject(mav.MISSION_INVALID, i, f"mission_type {it.mission_type} in a type {mission_type} plan")


def _finite(v) -> bool:
    try:
        return math.isfinite(float(v))
    except (TypeError, ValueError):
        return False


def _check_mission(items, params, home, fence_items) -> None:
    _check_sequence(items, MissionType.MISSION)
    fence = None
    if fence_items:
        try:
            fence = Geofence(fence_items, _projection(home))
        except FenceError:
            fence = None  # a broken fence was refused at its own upload
    n = len(items)
    for i, it in enumerate(items):
        c = it.command
        name = COMMAND_NAMES.get(c, str(c))
        if c not in SUPPORTED:
            raise _Reject(mav.MISSION_UNSUPPORTED, i, f"unsupported command {c}")
        positional = c in POSITIONAL or (c == mav.DO_SET_HOME and not (_finite(it.param1) and it.param1 >= 0.5))
        if positional and it.frame not in mav.GLOBAL_FRAMES:
            raise _Reject(mav.MISSION_UNSUPPORTED_FRAME, i, f"{name}: frame {it.frame} not supported "
                          f"(use GLOBAL or GLOBAL_RELATIVE_ALT)")
        if c in NON_POSITIONAL and not positional and it.frame not in (mav.FRAME_MISSION,) + mav.GLOBAL_FRAMES:
            raise _Reject(mav.MISSION_UNSUPPORTED_FRAME, i, f"{name}: frame {it.frame} not supported")
        if c in (mav.NAV_WAYPOINT, mav.NAV_LOITER_TIME, mav.NAV_DELAY):
            if not (_finite(it.param1) and it.param1 >= 0):
                what = "delay" if c == mav.NAV_DELAY else "hold time" if c == mav.NAV_WAYPOINT else "loiter time"
                raise _Reject(mav.MISSION_INVALID_PARAM1, i, f"{name}: {what} {it.param1} must be >= 0 s")
        if c == mav.NAV_WAYPOINT and _finite(it.param2) and it.param2 < 0:
            raise _Reject(mav.MISSION_INVALID_PARAM2, i, f"{name}: negative acceptance radius {it.param2}")
        if c == mav.NAV_WAYPOINT and not (math.isnan(float(it.param2)) or _finite(it.param2)):
            raise _Reject(mav.MISSION_INVALID_PARAM2, i, f"{name}: acceptance radius {it.param2}")
        if c in (mav.NAV_WAYPOINT, mav.NAV_TAKEOFF, mav.NAV_LAND, mav.NAV_LOITER_TIME):
            yaw = float(it.param4)
            if not math.isnan(yaw) and not (math.isfinite(yaw) and -360.0 <= yaw <= 360.0):
                raise _Reject(mav.MISSION_INVALID_PARAM4, i, f"{name}: yaw {yaw} deg out of range")
        if c == mav.DO_CHANGE_SPEED:
            s = float(it.param2)
            if not (_finite(s) and (0 < s <= MAX_SPEED_M_S or s in (-1.0, -2.0))):
                raise _Reject(mav.MISSION_INVALID_PARAM2, i, f"{name}: speed {s} m/s out of range")
        if c == mav.DO_JUMP:
            tgt, rep = it.param1, it.param2
            if not (_finite(tgt) and float(tgt).is_integer() and 0 <= tgt < n):
                raise _Reject(mav.MISSION_INVALID, i, f"DO_JUMP to non-existing item {tgt} (mission has {n})")
            if int(tgt) == i:
                raise _Reject(mav.MISSION_INVALID, i, "DO_JUMP to itself")
            if not (_finite(rep) and float(rep).is_integer() and rep >= 0):
                raise _Reject(mav.MISSION_INVALID, i, f"DO_JUMP needs a repeat count >= 0 (got {rep})")
        if positional:
            _check_coordinates(i, it, params, home, fence)


def _projection(home: HomePosition | None) -> LocalProjection:
    if home is not None and home.valid:
        return LocalProjection(home.lat_deg, home.lon_deg, home.alt_m)
    return LocalProjection(HOME_LAT_DEG, HOME_LON_DEG, HOME_ALT_M)


def _check_coordinates(i: int, it: MissionItem, params, home, fence, check_fence: bool = True) -> None:
    name = COMMAND_NAMES.get(it.command, str(it.command))
    if not _finite(it.x):
        raise _Reject(mav.MISSION_INVALID_PARAM5_X, i, f"{name}: latitude is not a number")
    if not _finite(it.y):
        raise _Reject(mav.MISSION_INVALID_PARAM6_Y, i, f"{name}: longitude is not a number")
    if not _finite(it.z):
        raise _Reject(mav.MISSION_INVALID_PARAM7, i, f"{name}: altitude is not a number")
    lat, lon = lat_lon_deg(it)
    if not -90.0 <= lat <= 90.0:
        raise _Reject(mav.MISSION_INVALID_PARAM5_X, i, f"{name}: latitude {lat:g} out of range")
    if not -180.0 <= lon <= 180.0:
        raise _Reject(mav.MISSION_INVALID_PARAM6_Y, i, f"{name}: longitude {lon:g} out of range")
    if abs(float(it.z)) > MAX_ABS_ALT_M:
        raise _Reject(mav.MISSION_INVALID_PARAM7, i, f"{name}: altitude {it.z:g} m out of range")
    proj = _projection(home)
    h = altitude_amsl(it, proj.ref_alt_m) - proj.ref_alt_m  # height above home
    if it.command == mav.NAV_TAKEOFF and h <= 0:
        raise _Reject(mav.MISSION_INVALID_PARAM7, i, f"{name}: takeoff altitude {h:.1f} m is not above home")
    max_ver = _param(params, "GF_MAX_VER_DIST", 0.0)
    if check_fence and max_ver > 0 and h > max_ver:
        raise _Reject(mav.MISSION_INVALID_PARAM7, i,
                      f"{name}: altitude {h:.1f} m above home is above the geofence (GF_MAX_VER_DIST {max_ver:g} m)")
    if it.command in HERE_ALLOWED and not has_horizontal(it):
        return
    if lat == 0.0 and lon == 0.0:
        raise _Reject(mav.MISSION_INVALID_PARAM5_X, i, f"{name}: coordinates 0, 0")
    north, east, _ = proj.to_ned(lat, lon, proj.ref_alt_m)
    dist = math.hypot(north, east)
    if dist > MAX_DISTANCE_FROM_HOME_M:
        raise _Reject(mav.MISSION_INVALID_PARAM5_X, i, f"{name}: {dist / 1000:.0f} km from home")
    max_hor = _param(params, "GF_MAX_HOR_DIST", 0.0)
    if check_fence and max_hor > 0 and dist > max_hor:
        raise _Reject(mav.MISSION_INVALID_PARAM5_X, i,
                      f"{name}: {dist:.0f} m from home is outside the geofence (GF_MAX_HOR_DIST {max_hor:g} m)")
    if check_fence and fence is not None and fence.shapes:
        p = fence.projection.to_ned(lat, lon, fence.projection.ref_alt_m)
        if not fence.inside_shapes(p):
            raise _Reject(mav.MISSION_INVALID, i, f"{name}: outside the geofence")
