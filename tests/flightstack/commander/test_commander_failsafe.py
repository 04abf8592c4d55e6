"""Failsafe triggers end to end through the commander: flag -> time -> nav_state."""
import numpy as np
import pytest
from dataclasses import replace

from cmd_harness import Timeline
from flightstack import mav_enums as mav
from flightstack.lib.geo import LocalProjection
from flightstack.topics import FailsafeAction as A, MissionItem, NavState


def test_datalink_loss_holds_then_returns_after_com_dl_loss_t():
    tl = Timeline({"NAV_DLL_ACT": 2, "COM_DL_LOSS_T": 5.0, "COM_FAIL_ACT_T": 3.0})
    tl.gcs = True
    tl.takeoff_and_hover()
    tl.set_mode(4, 3)
    tl.gcs = False  # the last heartbeat was at most 1 s ago
    last = tl.c._gcs_last_us
    while tl.nav_state == NavState.AUTO_LOITER and not tl.out.status.failsafe:
        tl.step()
    assert (tl.now_us - last) * 1e-6 == pytest.approx(5.0, abs=0.05)
    assert tl.action == A.HOLD and tl.out.status.failsafe
    t_hold = tl.now_us
    while tl.nav_state != NavState.AUTO_RTL:
        tl.step()
    assert (tl.now_us - t_hold) * 1e-6 == pytest.approx(3.0, abs=0.05)
    assert tl.action == A.RTL


def test_datalink_regained_keeps_returning_until_the_user_switches_mode():
    tl = Timeline({"NAV_DLL_ACT": 2, "COM_DL_LOSS_T": 2.0, "COM_FAIL_ACT_T": 0.0})
    tl.gcs = True
    tl.takeoff_and_hover()
    tl.gcs = False
    tl.run(3.5)
    assert tl.nav_state == NavState.AUTO_RTL
    tl.gcs = True
    tl.run(2.0)
    assert tl.nav_state == NavState.AUTO_RTL
    assert tl.set_mode(4, 3) == mav.RESULT_ACCEPTED
    assert tl.nav_state == NavState.AUTO_LOITER and not tl.out.status.failsafe


def test_critical_battery_lands_with_com_low_bat_act_2():
    tl = Timeline({"COM_LOW_BAT_ACT": 2, "COM_FAIL_ACT_T": 2.0})
    tl.takeoff_and_hover()
    tl.battery = 0.14
    tl.run(0.1)
    assert tl.action == A.WARN and tl.nav_state == NavState.AUTO_LOITER
    assert any("low battery" in t for t in tl.texts)
    tl.battery = 0.06
    tl.run(0.1)
    assert tl.action == A.HOLD
    tl.run(2.0)
    assert tl.action == A.LAND and tl.nav_state == NavState.AUTO_LAND
    tl.battery = 0.5  # a noisy reading does not un-warn a battery
    tl.run(1.0)
    assert tl.nav_state == NavState.AUTO_LAND


def test_return_at_critical_land_at_emergency():
    tl = Timeline({"COM_LOW_BAT_ACT": 3, "COM_FAIL_ACT_T": 0.0})
    tl.takeoff_and_hover()
    tl.battery = 0.06
    tl.run(0.1)
    assert tl.nav_state == NavState.AUTO_RTL
    tl.battery = 0.04
    tl.run(0.1)
    assert tl.nav_state == NavState.AUTO_LAND


def test_geofence_cylinder_breach_triggers_gf_action():
    tl = Timeline({"GF_MAX_HOR_DIST": 20.0, "GF_MAX_VER_DIST": 30.0, "GF_ACTION": 3, "COM_FAIL_ACT_T": 0.0})
    tl.takeoff_and_hover()
    tl.p = np.array([19.0, 0.0, -10.0])
    tl.run(0.1)
    assert tl.action == A.NONE
    tl.p = np.array([21.0, 0.0, -10.0])
    tl.run(0.1)
    assert tl.nav_state == NavState.AUTO_RTL
    assert any("geofence breached" in t for t in tl.texts)
    tl2 = Timeline({"GF_MAX_VER_DIST": 30.0})  # GF_ACTION default 2 = Hold
    tl2.takeoff_and_hover()
    tl2.set_mode(4, 4)
    tl2.p = np.array([0.0, 0.0, -31.0])
    tl2.run(0.1)
    assert tl2.nav_state == NavState.AUTO_LOITER and tl2.action == A.HOLD


def test_circle_fence_from_a_fence_plan():
    o = LocalProjection()
    lat, lon, _ = o.to_geo(0.0, 0.0, 0.0)
    circle = MissionItem(0, 0, mav.NAV_FENCE_CIRCLE_INCLUSION, param1=15.0, x=int(lat * 1e7), y=int(lon * 1e7),
                         mission_type=1)
    tl = Timeline({"GF_ACTION": 5, "COM_FAIL_ACT_T": 0.0})
    tl.c.set_fence([circle])
    tl.takeoff_and_hover()
    tl.p = np.array([10.0, 10.0, -10.0])  # 14.1 m from the centre
    tl.run(0.1)
    assert tl.nav_state == NavState.AUTO_LOITER
    tl.p = np.array([11.0, 11.0, -10.0])  # 15.6 m
    tl.run(0.1)
    assert tl.nav_state == NavState.AUTO_LAND


def test_outside_the_geofence_refuses_arming():
    tl = Timeline({"GF_MAX_HOR_DIST": 5.0})
    tl.on_ground()
    tl.step()
    tl.c._set_home_geo(tl.now_us, 47.3980, 8.5456, 488.0)  # home 28 m away
    tl.step()
    assert tl.arm() == mav.RESULT_TEMPORARILY_REJECTED
    assert "Preflight Fail: vehicle outside geofence" in tl.texts


@pytest.mark.parametrize("act,expected", [(0, NavState.AUTO_MISSION), (1, NavState.AUTO_LOITER),
                                          (2, NavState.AUTO_LAND), (3, NavState.AUTO_RTL)])
def test_motor_failure_action(act, expected):
    tl = Timeline({"COM_ACT_FAIL_ACT": act, "COM_FAIL_ACT_T": 0.0})
    tl.takeoff_and_hover()
    tl.set_mode(4, 4)
    tl.fd = replace(tl.fd, motor_failure_mask=1)
    tl.run(0.1)
    assert tl.nav_state == expected
    if act == 0:
        assert any("motor failure detected" in t for t in tl.texts)


def test_motor_failure_terminate_disarms():
    tl = Timeline({"COM_ACT_FAIL_ACT": 4})
    tl.takeoff_and_hover()
    tl.fd = replace(tl.fd, motor_failure_mask=1)
    tl.step()
    assert not tl.armed
    assert "Flight termination" in tl.texts


def test_attitude_failure_in_the_takeoff_window_disarms():
    tl = Timeline()
    tl.on_ground()
    tl.step()
    tl.arm()
    tl.flying(1.0)
    tl.run(0.5)
    tl.fd = replace(tl.fd, fd_roll=True)
    tl.step()
    assert not tl.armed
    assert "Disarmed by failsafe" in tl.texts


def test_attitude_failure_later_only_warns_with_the_circuit_breaker_set():
    tl = Timeline()
    tl.takeoff_and_hover()
    tl.fd = replace(tl.fd, fd_pitch=True)
    tl.run(0.1)
    assert tl.armed and tl.action == A.WARN


def test_estimator_failure_in_air_lands():
    tl = Timeline()
    tl.takeoff_and_hover()
    tl.set_mode(4, 4)
    tl.estimator = replace(tl.estimator, position_valid=False)
    tl.run(0.1)
    assert tl.nav_state == NavState.AUTO_LAND
    tl.estimator = replace(tl.estimator, position_valid=True)
    tl.run(0.1)
    assert tl.nav_state == NavState.AUTO_MISSION


def test_offboard_loss_after_com_of_loss_t():
    tl = Timeline({"COM_OF_LOSS_T": 1.0, "COM_OBL_RC_ACT": 4})
    tl.offboard_rate_hz = 20.0
    tl.takeoff_and_hover()
    assert tl.set_mode(6) == mav.RESULT_ACCEPTED
    tl.run(1.0)
    assert tl.nav_state == NavState.OFFBOARD
    tl.offboard_rate_hz = 0.0
    last = tl.c._of_last.timestamp_us
    while tl.nav_state == NavState.OFFBOARD:
        tl.step()
    assert (tl.now_us - last) * 1e-6 == pytest.approx(1.0, abs=0.05)
    assert tl.nav_state == NavState.AUTO_LAND


def test_mode_change_during_the_hold_delay_takes_over():
    tl = Timeline({"NAV_DLL_ACT": 2, "COM_DL_LOSS_T": 2.0, "COM_FAIL_ACT_T": 5.0})
    tl.gcs = True
    tl.takeoff_and_hover()
    tl.gcs = False
    tl.run(3.5)
    assert tl.action == A.HOLD and tl.out.status.failsafe
    assert tl.set_mode(4, 4) == mav.RESULT_ACCEPTED
    tl.run(10.0)
    assert tl.nav_state == NavState.AUTO_MISSION and tl.action == A.NONE


@pytest.mark.parametrize("speed, lost", [(1.0, True), (20.0, False), (0.0, True)])
def test_datalink_timeout_scales_with_sim_speed(speed, lost):
    """At SIM_SPEED 20 a 1 Hz wall-clock GCS heartbeat lands every 20 s of simulated time:
    with COM_DL_LOSS_T 10 s that is a live link, not a loss (PX4 scales by the speed factor);
    at speed 1 (or as fast as possible, no wall-clock GCS) the same gap is a loss."""
    tl = Timeline({"NAV_DLL_ACT": 2, "COM_DL_LOSS_T": 10.0, "SIM_SPEED": speed})
    tl.gcs = True
    tl.takeoff_and_hover()
    tl.hb_period_us = 15_000_000
    tl.run(40.0)
    assert tl.out.status.failsafe == lost and (tl.action == A.HOLD or tl.action == A.RTL) == lost
    if lost:
        return
    tl.gcs = False  # a real loss is still caught: after COM_DL_LOSS_T x SIM_SPEED
    last = tl.c._gcs_last_us
    while not tl.out.status.failsafe:
        tl.step()
    assert (tl.now_us - last) * 1e-6 == pytest.approx(10.0 * speed, abs=0.05)
