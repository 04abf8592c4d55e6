"""Every command gets exactly one VehicleCommandAck, addressed to its sender."""
import math

import numpy as np
import pytest

from cmd_harness import Timeline
from flightstack import mav_enums as mav
from flightstack.topics import NavState


def _ready(params=None):
    tl = Timeline(params)
    tl.on_ground()
    tl.step()
    return tl


def test_ack_goes_back_to_the_sender_and_unknown_is_unsupported():
    tl = _ready()
    tl.send(31000, src=(245, 190))  # MAV_CMD_USER_1
    tl.send(mav.NAV_RETURN_TO_LAUNCH, src=(255, 230))
    tl.step()
    a, b = tl.acks
    assert (a.command, a.result, a.target_system, a.target_component) == (31000, mav.RESULT_UNSUPPORTED, 245, 190)
    assert (b.command, b.result, b.target_system, b.target_component) == (20, mav.RESULT_ACCEPTED, 255, 230)


def test_mavlink_layer_commands_are_left_alone():
    tl = _ready()
    tl.send(mav.REQUEST_MESSAGE, param1=148.0)
    tl.send(mav.SET_MESSAGE_INTERVAL, param1=33.0, param2=1e5)
    tl.step()
    assert tl.acks == []


def test_retransmission_is_answered_without_running_twice():
    tl = _ready()
    tl.send(mav.DO_SET_HOME, param1=0.0, param5=47.4, param6=8.55, param7=500.0)
    tl.step()
    tl.send(mav.DO_SET_HOME, confirmation=1, param1=0.0, param5=47.4, param6=8.55, param7=500.0)
    tl.step()
    assert [a.result for a in tl.acks] == [mav.RESULT_ACCEPTED, mav.RESULT_ACCEPTED]
    assert sum(t.startswith("Home position set") for t in tl.texts) == 1
    assert tl.c.home.alt_m == 500.0


def test_set_mode_custom_and_legacy_and_refusals():
    tl = _ready()
    assert tl.set_mode(4, 3) == mav.RESULT_ACCEPTED and tl.nav_state == NavState.AUTO_LOITER
    assert tl.set_mode(4, 6) == mav.RESULT_ACCEPTED and tl.nav_state == NavState.AUTO_LAND
    assert tl.set_mode(4, 4) == mav.RESULT_ACCEPTED and tl.nav_state == NavState.AUTO_MISSION
    assert tl.set_mode(2, 0) == mav.RESULT_DENIED  # ALTCTL: not a mode we fly
    assert tl.set_mode(1, 0) == mav.RESULT_DENIED  # MANUAL
    assert tl.nav_state == NavState.AUTO_MISSION
    assert tl.set_mode(3, 0) == mav.RESULT_TEMPORARILY_REJECTED  # POSCTL without sticks
    assert any("POSCTL is currently not possible: no manual control" in t for t in tl.texts)
    assert tl.command(mav.DO_SET_MODE, param1=float(mav.MODE_FLAG_AUTO_ENABLED)) == mav.RESULT_ACCEPTED
    assert tl.command(mav.DO_SET_MODE, param1=math.nan) == mav.RESULT_DENIED


def test_offboard_needs_one_recent_setpoint():
    """PX4's offboardCheck: the latest setpoint younger than COM_OF_LOSS_T, nothing more."""
    tl = _ready({"COM_OF_LOSS_T": 0.5})
    assert tl.set_mode(6) == mav.RESULT_TEMPORARILY_REJECTED
    assert any("no setpoint within COM_OF_LOSS_T" in t for t in tl.texts)
    tl.offboard_rate_hz, tl._of_next_us = 1.0, tl.now_us  # one setpoint now, the next in 1 s
    tl.step()
    tl.offboard_rate_hz = 0.0
    tl.run(0.3)
    assert tl.set_mode(6) == mav.RESULT_ACCEPTED  # 0.3 s old: accepted (MAVSDK's example)
    assert tl.set_mode(4, 3) == mav.RESULT_ACCEPTED
    tl.run(0.3)
    assert tl.set_mode(6) == mav.RESULT_TEMPORARILY_REJECTED  # now older than COM_OF_LOSS_T


def test_nav_commands_switch_modes_and_forward_parameters():
    tl = _ready()
    assert tl.command(mav.NAV_TAKEOFF, param7=500.0) == mav.RESULT_ACCEPTED
    assert tl.nav_state == NavState.AUTO_TAKEOFF and tl.nav_commands[-1].param7 == 500.0
    assert tl.command(mav.NAV_LAND) == mav.RESULT_ACCEPTED and tl.nav_state == NavState.AUTO_LAND
    assert tl.command(mav.MISSION_START, param1=2.0) == mav.RESULT_ACCEPTED
    assert tl.nav_state == NavState.AUTO_MISSION and tl.nav_commands[-1].param1 == 2.0
    assert tl.command(mav.NAV_RETURN_TO_LAUNCH) == mav.RESULT_ACCEPTED and tl.nav_state == NavState.AUTO_RTL


def test_change_speed_and_mission_current_are_checked_then_forwarded():
    tl = _ready()
    assert tl.command(mav.DO_CHANGE_SPEED, param1=1.0, param2=8.0) == mav.RESULT_ACCEPTED
    assert tl.nav_commands[-1].param2 == 8.0
    assert tl.command(mav.DO_CHANGE_SPEED, param1=1.0, param2=math.nan) == mav.RESULT_DENIED
    assert tl.command(mav.DO_CHANGE_SPEED, param1=1.0, param2=-5.0) == mav.RESULT_DENIED
    tl.mission_total = 5
    assert tl.command(mav.DO_SET_MISSION_CURRENT, param1=4.0) == mav.RESULT_ACCEPTED
    assert tl.command(mav.DO_SET_MISSION_CURRENT, param1=5.0) == mav.RESULT_DENIED
    assert tl.command(mav.DO_SET_MISSION_CURRENT, param1=1.5) == mav.RESULT_DENIED


def test_reposition_only_in_the_air_and_switches_to_hold():
    tl = _ready()
    assert tl.command(mav.DO_REPOSITION, param2=1.0, param5=47.3978, param6=8.5456,
                      param7=500.0) == mav.RESULT_TEMPORARILY_REJECTED
    tl.takeoff_and_hover()
    tl.set_mode(4, 4)
    assert tl.command(mav.DO_REPOSITION, param1=-1.0, param2=1.0, param5=47.3978, param6=8.5456,
                      param7=500.0) == mav.RESULT_ACCEPTED
    assert tl.nav_state == NavState.AUTO_LOITER
    assert tl.nav_commands[-1].command == mav.DO_REPOSITION
    assert tl.command(mav.DO_REPOSITION, param2=1.0, param5=95.0, param6=8.5) == mav.RESULT_DENIED
    assert tl.command(mav.DO_REPOSITION, param2=4.0) == mav.RESULT_DENIED  # unknown flag bits


def test_set_home_current_and_explicit():
    tl = _ready()
    tl.p = np.array([3.0, 4.0, -1.0])
    assert tl.command(mav.DO_SET_HOME, param1=1.0) == mav.RESULT_ACCEPTED
    assert np.allclose(tl.c.home.p_N, [3, 4, -1])
    assert tl.command(mav.DO_SET_HOME, param1=0.0, param5=123.0, param6=8.5, param7=480.0) == mav.RESULT_DENIED
    assert tl.command(mav.DO_SET_HOME, param1=0.0, param5=47.3977, param6=math.nan,
                      param7=480.0) == mav.RESULT_DENIED


def test_inject_failure_is_gated_by_sys_failure_en():
    tl = _ready()
    assert tl.command(mav.INJECT_FAILURE, param1=101.0, param2=1.0, param3=1.0) == mav.RESULT_DENIED
    assert tl.failures == []


@pytest.mark.parametrize("unit,ftype,inst,p5,result,published", [
    (101, 1, 1, math.nan, mav.RESULT_ACCEPTED, (101, 1, 1, 1.0)),
    (101, 0, 0, math.nan, mav.RESULT_ACCEPTED, (101, 0, 0, 1.0)),
    (101, 5, 3, 0.33, mav.RESULT_ACCEPTED, (101, 5, 3, 0.33)),
    (101, 5, 3, math.nan, mav.RESULT_ACCEPTED, (101, 5, 3, 0.5)),  # MAVSDK: no param5 -> M4_FAIL_SLOW_FR
    (101, 5, 3, 1.5, mav.RESULT_DENIED, None),
    (101, 1, 5, math.nan, mav.RESULT_DENIED, None),
    (101, 2, 1, math.nan, mav.RESULT_UNSUPPORTED, None),  # STUCK
    (4, 1, 0, math.nan, mav.RESULT_ACCEPTED, (4, 1, 0, 1.0)),  # GPS off
    (3, 0, 0, math.nan, mav.RESULT_ACCEPTED, (3, 0, 0, 1.0)),  # baro ok
    (0, 1, 1, math.nan, mav.RESULT_ACCEPTED, (0, 1, 1, 1.0)),  # gyro off
    (4, 5, 0, math.nan, mav.RESULT_UNSUPPORTED, None),
    (100, 1, 0, math.nan, mav.RESULT_UNSUPPORTED, None),  # battery
])
def test_inject_failure_combinations(unit, ftype, inst, p5, result, published):
    tl = _ready({"SYS_FAILURE_EN": 1})
    assert tl.command(mav.INJECT_FAILURE, param1=float(unit), param2=float(ftype), param3=float(inst),
                      param5=p5) == result
    if published is None:
        assert tl.failures == []
    else:
        f = tl.failures[-1]
        assert (f.unit, f.failure_type, f.instance) == published[:3]
        assert f.fraction == pytest.approx(published[3])


def test_flight_termination_command_disarms():
    tl = Timeline()
    tl.takeoff_and_hover()
    assert tl.command(mav.DO_FLIGHTTERMINATION, param1=1.0) == mav.RESULT_ACCEPTED
    assert not tl.armed
