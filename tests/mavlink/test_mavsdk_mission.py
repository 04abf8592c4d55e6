"""MAVSDK Mission and MissionRaw (4.1.0, unmodified) against `m4 sitl`, one flight.

Mission: a plan with per-item speeds (MAVSDK interleaves a DO_CHANGE_SPEED after each
waypoint) uploads, downloads back as the same items, flies with progress reported, pauses
(Hold) and resumes, jumps with set_current_mission_item, and finishes (MAVSDK's
is_mission_finished). MissionRaw then imports the repository's QGroundControl plan and flies
it to its closing RTL item, which flies home and lands (inside MISSION)."""
import math
import os

import pytest
from mavsdk.plugins.action import Action
from mavsdk.plugins.mission import Mission, MissionItem, MissionPlan
from mavsdk.plugins.mission_raw import MissionRaw
from mavsdk.plugins.param import Param
from mavsdk.plugins.telemetry import FlightMode, LandedState, Telemetry

from mavsdk_sitl import ROOT, MavsdkSitl, SimClock, ned_of, wait_healthy

ALT = 4.0
HOME = (47.397742, 8.545594)
SQUARE = [(8.0, 0.0, 3.0), (8.0, 8.0, 1.5), (0.0, 8.0, 3.0), (0.0, 0.0, 3.0)]  # north, east, speed


def _latlon(n, e):
    r = 6378137.0
    return (HOME[0] + math.degrees(n / r), HOME[1] + math.degrees(e / (r * math.cos(math.radians(HOME[0])))))


def _item(n, e, speed):
    lat, lon = _latlon(n, e)
    return MissionItem(latitude_deg=lat, longitude_deg=lon, relative_altitude_m=ALT, speed_m_s=speed,
                       is_fly_through=False, acceptance_radius_m=0.5, yaw_deg=float("nan"),
                       loiter_time_s=float("nan"), vehicle_action=MissionItem.VehicleAction.NONE)


@pytest.fixture(scope="module")
def fl(tmp_path_factory):
    s = MavsdkSitl(str(tmp_path_factory.mktemp("mavsdk_mission")), salt=2)
    s.tel, s.mission, s.raw = Telemetry(s.system), Mission(s.system), MissionRaw(s.system)
    s.action, s.param = Action(s.system), Param(s.system)
    s.clock = SimClock(s.tel)
    s.progress = []
    s.mission.subscribe_mission_progress(lambda p, *_: s.progress.append((p.current, p.total)))
    yield s
    s.close()


def test_upload_and_download_keep_the_items_and_their_speeds(fl):
    assert wait_healthy(fl.tel)
    fl.param.set_param_float("MIS_TAKEOFF_ALT", ALT)
    fl.param.set_param_float("RTL_DESCEND_ALT", 3.0)  # the plan's closing RTL: no climb to 30 m first
    fl.action.set_return_to_launch_altitude(5.0)
    fl.mission.set_return_to_launch_after_mission(False)
    fl.mission.upload_mission(MissionPlan([_item(*s) for s in SQUARE]))
    got = fl.mission.download_mission().mission_items
    assert len(got) == len(SQUARE)
    for it, (n, e, speed) in zip(got, SQUARE):
        lat, lon = _latlon(n, e)
        assert (it.latitude_deg, it.longitude_deg) == (pytest.approx(lat, abs=1e-7), pytest.approx(lon, abs=1e-7))
        assert it.relative_altitude_m == pytest.approx(ALT)
        assert it.speed_m_s == pytest.approx(speed)


def test_fly_pause_resume_jump_and_finish(fl):
    tel, m = fl.tel, fl.mission
    fl.action.arm()
    m.start_mission()
    home = tel.home()
    assert fl.clock.until(lambda: tel.flight_mode() == FlightMode.MISSION, 10)
    assert fl.clock.until(lambda: fl.progress and fl.progress[-1][0] >= 1, 90)  # item 0 (8, 0) reached
    assert fl.progress[-1][1] == len(SQUARE)
    # on the 1.5 m/s leg to (8, 8): pause, stop, resume
    fl.clock.wait_sim(1.5)
    m.pause_mission()
    assert fl.clock.until(lambda: tel.flight_mode() == FlightMode.HOLD, 5)
    fl.clock.wait_sim(3.0)
    v = tel.velocity_ned()
    assert math.hypot(v.north_m_s, v.east_m_s) < 0.3
    n, e, _ = ned_of(tel.position(), home)
    assert abs(n - 8.0) < 1.0 and 0.5 < e < 7.0  # held part-way along the leg
    assert not m.is_mission_finished()
    m.start_mission()  # resume
    assert fl.clock.until(lambda: tel.flight_mode() == FlightMode.MISSION, 5)
    assert fl.clock.until(lambda: fl.progress[-1][0] >= 2, 60)
    m.set_current_mission_item(3)  # skip (0, 8): straight to (0, 0)
    assert fl.clock.until(lambda: fl.progress[-1][0] == 3, 10)
    seen_east = []
    h = tel.subscribe_position(lambda p, *_: seen_east.append(ned_of(p, home)[1]))
    assert fl.clock.until(m.is_mission_finished, 90)
    tel.unsubscribe_position(h)
    n, e, d = ned_of(tel.position(), home)
    assert math.hypot(n, e) < 0.7 and abs(-d - ALT) < 0.7
    assert min(seen_east) < 2.0 and max(seen_east) < 9.0  # flew the diagonal from (8, 8)


def test_missionraw_imports_a_qgc_plan_and_flies_it_to_the_landing(fl):
    tel = fl.tel
    data = fl.raw.import_qgroundcontrol_mission(os.path.join(ROOT, "missions", "square_10m.plan"))
    items = data.mission_items
    assert [it.command for it in items] == [22, 16, 16, 16, 16, 20]
    fl.raw.upload_mission(items)
    assert [it.command for it in fl.raw.download_mission()] == [22, 16, 16, 16, 16, 20]
    fl.raw.start_mission()
    assert fl.clock.until(lambda: tel.flight_mode() == FlightMode.MISSION, 10)
    assert fl.clock.until(lambda: tel.position().relative_altitude_m > 9.0, 60)
    assert fl.clock.until(lambda: fl.raw.mission_progress().current == 5, 90)  # item 5: RTL
    assert fl.clock.until(lambda: tel.landed_state() == LandedState.ON_GROUND, 90)  # the RTL item lands
    assert fl.clock.until(fl.raw.is_mission_finished, 10)
    n, e, _ = ned_of(tel.position(), tel.home())
    assert math.hypot(n, e) < 1.0

