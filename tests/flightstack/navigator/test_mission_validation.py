"""validate_mission: refusals name the item and use the MAV_MISSION_RESULT codes."""
import math
from dataclasses import replace

import pytest

from nav_harness import ORIGIN, do_item, item_at, square_mission
from flightstack import mav_enums as mav
from flightstack.lib.navigator.validation import validate_mission
from flightstack.params import ParamStore
from flightstack.topics import MissionItem

GOOD = square_mission() + (do_item(5, mav.DO_CHANGE_SPEED, param1=1, param2=3.0),
                           do_item(6, mav.DO_JUMP, param1=1, param2=2), do_item(7, mav.NAV_DELAY, param1=2.0),
                           do_item(8, mav.NAV_RETURN_TO_LAUNCH))


def _with(i, **changes):
    items = list(GOOD)
    items[i] = replace(items[i], **changes)
    return items


def test_a_good_mission_and_an_empty_one_pass():
    assert validate_mission(GOOD, 0, ParamStore.default(), None) == (mav.MISSION_ACCEPTED, "")
    assert validate_mission((), 0, None, None)[0] == mav.MISSION_ACCEPTED


@pytest.mark.parametrize("index,changes,code,words", [
    (2, dict(command=183), mav.MISSION_UNSUPPORTED, "unsupported command 183"),
    (2, dict(frame=mav.FRAME_LOCAL_NED), mav.MISSION_UNSUPPORTED_FRAME, "frame 1"),
    (1, dict(x=910_000_000), mav.MISSION_INVALID_PARAM5_X, "latitude"),
    (1, dict(x=float("nan")), mav.MISSION_INVALID_PARAM5_X, "latitude"),
    (3, dict(y=1_810_000_000), mav.MISSION_INVALID_PARAM6_Y, "longitude"),
    (3, dict(z=float("nan")), mav.MISSION_INVALID_PARAM7, "altitude"),
    (4, dict(z=1e6), mav.MISSION_INVALID_PARAM7, "altitude"),
    (2, dict(param2=-1.0), mav.MISSION_INVALID_PARAM2, "negative acceptance radius"),
    (2, dict(param1=-3.0), mav.MISSION_INVALID_PARAM1, "hold time"),
    (2, dict(param4=720.0), mav.MISSION_INVALID_PARAM4, "yaw"),
    (6, dict(param2=float("nan")), mav.MISSION_INVALID, "repeat count"),
    (6, dict(param2=-1.0), mav.MISSION_INVALID, "repeat count"),
    (6, dict(param1=42.0), mav.MISSION_INVALID, "non-existing item 42"),
    (6, dict(param1=6.0), mav.MISSION_INVALID, "itself"),
    (5, dict(param2=float("nan")), mav.MISSION_INVALID_PARAM2, "speed"),
    (7, dict(param1=-1.0), mav.MISSION_INVALID_PARAM1, "delay"),
    (0, dict(z=-5.0), mav.MISSION_INVALID_PARAM7, "takeoff altitude"),
    (4, dict(seq=7), mav.MISSION_INVALID_SEQUENCE, "sequence"),
    (1, dict(x=0, y=0), mav.MISSION_INVALID_PARAM5_X, "0, 0"),
])
def test_bad_items_are_refused_with_their_index(index, changes, code, words):
    result, text = validate_mission(_with(index, **changes), 0, ParamStore.default(), None)
    assert result == code
    assert f"item {index}:" in text and words in text and text.startswith("Mission rejected")


def test_takeoff_altitude_above_the_geofence_is_refused():
    store = ParamStore.default()
    store.set("GF_MAX_VER_DIST", 8.0)
    result, text = validate_mission(GOOD, 0, store, None)
    assert result == mav.MISSION_INVALID_PARAM7 and "item 0:" in text and "GF_MAX_VER_DIST" in text


def test_waypoint_outside_the_horizontal_fence_or_fence_polygon():
    store = ParamStore.default()
    store.set("GF_MAX_HOR_DIST", 12.0)
    far = GOOD[:2] + (item_at(2, 20, 0, 10),)
    assert validate_mission(far, 0, store, None)[0] == mav.MISSION_INVALID_PARAM5_X
    lat, lon, _ = ORIGIN.to_geo(0, 0, 0)
    circle = (MissionItem(0, 0, mav.NAV_FENCE_CIRCLE_INCLUSION, param1=15.0, x=int(lat * 1e7), y=int(lon * 1e7),
                          mission_type=1),)
    result, text = validate_mission(far, 0, None, None, fence=circle)
    assert result == mav.MISSION_INVALID and "item 2: NAV_WAYPOINT: outside the geofence" in text
    assert validate_mission(GOOD, 0, None, None, fence=circle)[0] == mav.MISSION_ACCEPTED


def _fence_vertex(seq, n, e, count, cmd=mav.NAV_FENCE_POLYGON_VERTEX_INCLUSION):
    lat, lon, _ = ORIGIN.to_geo(n, e, 0)
    return MissionItem(seq, 0, cmd, param1=float(count), x=int(lat * 1e7), y=int(lon * 1e7), mission_type=1)


def test_fence_plans():
    square = [_fence_vertex(i, n, e, 4) for i, (n, e) in enumerate([(-5, -5), (-5, 5), (5, 5), (5, -5)])]
    assert validate_mission(square, 1)[0] == mav.MISSION_ACCEPTED
    short = square[:3] + [replace(square[3], param1=5.0)]
    result, text = validate_mission(short, 1)
    assert result == mav.MISSION_INVALID and "item 3" in text
    bad_circle = [replace(square[0], command=mav.NAV_FENCE_CIRCLE_INCLUSION, param1=-2.0)]
    assert validate_mission(bad_circle, 1)[0] == mav.MISSION_INVALID_PARAM1
    assert validate_mission([replace(square[0], command=16)], 1)[0] == mav.MISSION_UNSUPPORTED


def test_rally_plans():
    lat, lon, _ = ORIGIN.to_geo(3, 3, 0)
    rally = [MissionItem(0, 3, mav.NAV_RALLY_POINT, x=int(lat * 1e7), y=int(lon * 1e7), z=10.0, mission_type=2)]
    assert validate_mission(rally, 2)[0] == mav.MISSION_ACCEPTED
    assert validate_mission([replace(rally[0], z=math.nan)], 2)[0] == mav.MISSION_INVALID_PARAM7
    assert validate_mission(rally, 7)[0] == mav.MISSION_UNSUPPORTED
