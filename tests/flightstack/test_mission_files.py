"""QGC .plan and WPL 110 .waypoints: round trips, PX4 numbering, refusals that name the line."""
import glob
import json
import math
import os
from dataclasses import astuple

import pytest

from flightstack.lib import mission_files as mf
from flightstack import mav_enums as mav
from flightstack.lib.navigator.validation import validate_mission
from flightstack.topics import MissionItem

LAT, LON = 47.397742, 8.545594
MISSIONS = os.path.join(os.path.dirname(__file__), "..", "..", "missions")


def _wp(seq, dlat, dlon, alt, command=16, frame=3, p=(0.0, 0.0, 0.0, math.nan)):
    return MissionItem(seq, frame, command, *p, x=int(round((LAT + dlat) * 1e7)), y=int(round((LON + dlon) * 1e7)),
                       z=float(alt), current=1 if seq == 0 else 0)


MISSION = (
    _wp(0, 0, 0, 10, command=22),
    _wp(1, 1e-4, 0, 10, p=(2.0, 1.5, 0.0, 90.0)),
    MissionItem(2, 2, mav.DO_CHANGE_SPEED, 1.0, 7.5, -1.0, 0.0),
    _wp(3, 1e-4, 1e-4, 12.5, frame=0),
    MissionItem(4, 2, mav.DO_JUMP, 1.0, 3.0, 0.0, 0.0),
    MissionItem(5, 2, mav.NAV_RETURN_TO_LAUNCH),
)
FENCE = tuple(MissionItem(i, 0, mav.NAV_FENCE_POLYGON_VERTEX_INCLUSION, 4.0, x=int((LAT + a) * 1e7),
                          y=int((LON + b) * 1e7), mission_type=1)
              for i, (a, b) in enumerate([(-1e-3, -1e-3), (-1e-3, 1e-3), (1e-3, 1e-3), (1e-3, -1e-3)])) + \
    (MissionItem(4, 0, mav.NAV_FENCE_CIRCLE_EXCLUSION, 5.0, x=int(LAT * 1e7), y=int((LON + 5e-4) * 1e7),
                 mission_type=1),)
RALLY = (MissionItem(0, 3, mav.NAV_RALLY_POINT, x=int((LAT + 2e-4) * 1e7), y=int(LON * 1e7), z=15.0,
                     mission_type=2),)


def _same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        for u, v in zip(astuple(x), astuple(y)):
            assert u == v or (isinstance(u, float) and math.isnan(u) and math.isnan(v)), (x, y)


def test_plan_round_trip_with_fence_rally_and_do_jump_ids(tmp_path):
    path = str(tmp_path / "m.plan")
    mf.save_plan(path, mf.MissionPlan(MISSION, FENCE, RALLY, (LAT, LON, 488.0)))
    doc = json.load(open(path))
    assert doc["fileType"] == "Plan" and doc["mission"]["firmwareType"] == 12
    items = doc["mission"]["items"]
    assert items[4]["command"] == 177 and items[4]["params"][0] == 2.0  # seq 1 is doJumpId 2
    assert items[1]["params"][3] == 90.0 and items[0]["params"][3] is None  # NaN -> null
    back = mf.load_mission_file(path)
    _same(back.mission, MISSION)
    _same(back.fence, FENCE)
    _same(back.rally, RALLY)
    assert back.planned_home == (LAT, LON, 488.0)


def test_waypoints_round_trip_row_zero_is_an_ordinary_item(tmp_path):
    path = str(tmp_path / "m.waypoints")
    mf.save_waypoints(path, mf.MissionPlan(MISSION))
    raw = open(path, newline="").read()
    assert raw.startswith("QGC WPL 110\r\n") and raw.count("\r\n") == len(MISSION) + 1
    assert raw.splitlines()[1].split("\t")[3] == "22"  # row 0 is the takeoff, not a home row
    _same(mf.load_mission_file(path).mission, MISSION)


def test_read_and_write_plans_dict_interface(tmp_path):
    path = str(tmp_path / "x.plan")
    mf.write_plans(path, {0: list(MISSION), 1: list(FENCE), 2: list(RALLY)})
    plans = mf.read_plans(path)
    assert sorted(plans) == [0, 1, 2]
    _same(plans[1], FENCE)
    wp = str(tmp_path / "x.waypoints")
    mf.write_plans(wp, {0: list(MISSION), 1: list(FENCE)})  # the text format keeps the mission only
    assert mf.read_plans(wp)[1] == []


def test_waypoints_file_from_mission_planner_style_text():
    text = ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47.3977\t8.5456\t488\t1\n"
            "1 0 3 22 0 0 0 0 47.3977 8.5456 10 1\n")
    plan = mf.parse_waypoints(text)
    assert [it.command for it in plan.mission] == [16, 22] and plan.mission[0].current == 1
    assert plan.mission[1].x == 473977000 and plan.mission[1].z == 10.0


@pytest.mark.parametrize("text,words", [
    ("QGC WPL 999\n", "version"),
    ("hello\n", "QGC WPL 110"),
    ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47.3\t8.5\t488\n", "line 2: expected 12 columns"),
    ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47.3\tabc\t488\t1\n", "line 2: a column is not a number"),
    ("QGC WPL 110\n1\t1\t0\t16\t0\t0\t0\t0\t47.3\t8.5\t488\t1\n", "line 2: index 1, expected 0"),
])
def test_bad_waypoints_files(text, words):
    with pytest.raises(mf.MissionFileError, match=words):
        mf.parse_waypoints(text, "f.waypoints")


@pytest.mark.parametrize("doc,words", [
    ("{", "not valid JSON"),
    ('{"fileType": "Mission"}', "not a QGroundControl plan"),
    ('{"fileType": "Plan", "mission": {"items": [{"type": "ComplexItem", "complexItemType": "survey"}]}}',
     "mission item 0: 'ComplexItem'"),
    ('{"fileType": "Plan", "mission": {"items": [{"type": "SimpleItem", "command": 16, "params": [0, 0]}]}}',
     "mission item 0: params must be a list of 7"),
    ('{"fileType": "Plan", "mission": {"items": [{"type": "SimpleItem", "command": 16, '
     '"params": [0, 0, 0, 0, "x", 8.5, 10]}]}}', "mission item 0 param5"),
    ('{"fileType": "Plan", "mission": {"items": [{"type": "SimpleItem", "command": 177, "doJumpId": 1, '
     '"params": [9, 1, 0, 0, 0, 0, 0]}]}}', "doJumpId 9"),
    ('{"fileType": "Plan", "mission": {"items": []}, "geoFence": {"polygons": [{"polygon": [[1, 2]]}]}}',
     "fence polygon 0"),
])
def test_bad_plan_files(doc, words):
    with pytest.raises(mf.MissionFileError, match=words):
        mf.parse_plan(doc, "f.plan")


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(mf.MissionFileError, match="does not exist"):
        mf.load_mission_file(str(tmp_path / "nope.plan"))


@pytest.mark.parametrize("path", sorted(glob.glob(os.path.join(MISSIONS, "*.plan")) +
                                        glob.glob(os.path.join(MISSIONS, "*.waypoints"))), ids=os.path.basename)
def test_example_missions_load_and_validate(path):
    plan = mf.load_mission_file(path)
    assert plan.mission
    assert validate_mission(plan.mission, 0, None, None, fence=plan.fence) == (0, "")
    assert validate_mission(plan.fence, 1)[0] == 0 and validate_mission(plan.rally, 2)[0] == 0
