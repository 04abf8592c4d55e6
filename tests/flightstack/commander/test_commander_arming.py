"""Arming state machine and preflight checks; home at arming; disarm rules; auto-disarm."""
import math

import numpy as np
import pytest
from dataclasses import replace

from cmd_harness import Timeline
from flightstack import mav_enums as mav
from flightstack.topics import ArmingState, NavState


def _ready():
    tl = Timeline()
    tl.on_ground()
    tl.step()
    return tl


def test_ready_vehicle_arms_and_sets_home_from_the_estimate():
    tl = _ready()
    tl.p = np.array([1.0, 2.0, 0.0])
    tl.step()
    assert tl.out.status.prearm_ok
    assert tl.arm() == mav.RESULT_ACCEPTED
    assert tl.out.status.arming_state == ArmingState.ARMED
    assert np.allclose(tl.c.home.p_N, [1.0, 2.0, 0.0])
    assert tl.c.home.lat_deg > 47.397742  # 1 m north of the origin
    assert tl.out.home is not None or tl.c.home.valid
    assert tl.arm() == mav.RESULT_ACCEPTED  # already armed: accepted, nothing changes


@pytest.mark.parametrize("setup,reason", [
    (lambda tl: setattr(tl, "estimator", replace(tl.estimator, converged=False)), "estimator not converged"),
    (lambda tl: setattr(tl, "estimator", replace(tl.estimator, gps_fix=2)), "GPS fix too low"),
    (lambda tl: setattr(tl, "battery", 0.10), "low battery"),
    (lambda tl: setattr(tl, "fd", replace(tl.fd, motor_failure_mask=0b10)), "Motor failure detected (motor 2)"),
])
def test_each_failing_check_refuses_arming_with_a_preflight_fail(setup, reason):
    tl = _ready()
    setup(tl)
    tl.step()
    assert not tl.out.status.prearm_ok
    assert tl.arm() == mav.RESULT_TEMPORARILY_REJECTED
    assert not tl.armed
    assert any(t.startswith("Preflight Fail: ") and reason in t for t in tl.texts), tl.texts


def test_force_arm_skips_the_checks():
    tl = _ready()
    tl.estimator = replace(tl.estimator, converged=False)
    assert tl.arm(force=True) == mav.RESULT_ACCEPTED
    assert tl.armed


def test_arming_into_mission_needs_a_valid_mission():
    tl = Timeline(mission_valid=False)
    tl.on_ground()
    tl.step()
    assert tl.set_mode(4, 4) == mav.RESULT_TEMPORARILY_REJECTED  # mode switch refused with a reason
    assert any("no valid mission" in t for t in tl.texts)
    tl.nav = replace(tl.nav, mission_valid=True)
    assert tl.set_mode(4, 4) == mav.RESULT_ACCEPTED
    tl.nav = replace(tl.nav, mission_valid=False)  # e.g. cleared after the switch
    tl.step()
    assert tl.arm() == mav.RESULT_TEMPORARILY_REJECTED
    assert "Preflight Fail: no valid mission" in tl.texts


def test_arming_needs_a_gcs_when_datalink_loss_is_enabled():
    tl = Timeline({"NAV_DLL_ACT": 2})
    tl.on_ground()
    tl.step()
    assert tl.arm() == mav.RESULT_TEMPORARILY_REJECTED
    assert "Preflight Fail: No connection to the ground control station" in tl.texts
    tl.gcs = True
    tl.step()
    assert tl.arm() == mav.RESULT_ACCEPTED


@pytest.mark.parametrize("main,sub", [(4, 5), (4, 6)])
def test_no_arming_in_rtl_or_land(main, sub):
    tl = _ready()
    assert tl.set_mode(main, sub) == mav.RESULT_ACCEPTED
    assert tl.arm() == mav.RESULT_TEMPORARILY_REJECTED
    assert any("arming not possible in" in t for t in tl.texts)


def test_disarm_in_air_needs_force():
    tl = Timeline()
    tl.takeoff_and_hover()
    assert tl.command(mav.COMPONENT_ARM_DISARM, param1=0.0) == mav.RESULT_DENIED
    assert tl.armed and "Disarming denied: not landed" in tl.texts
    assert tl.command(mav.COMPONENT_ARM_DISARM, param1=0.0, param2=21196.0) == mav.RESULT_ACCEPTED
    assert not tl.armed


def test_arm_param1_must_be_0_or_1():
    tl = _ready()
    assert tl.command(mav.COMPONENT_ARM_DISARM, param1=math.nan) == mav.RESULT_DENIED
    assert tl.command(mav.COMPONENT_ARM_DISARM, param1=2.0) == mav.RESULT_DENIED


def test_auto_disarm_after_landing_takes_land_detection_plus_com_disarm_land():
    tl = Timeline({"COM_DISARM_LAND": 2.0, "LNDMC_TRIG_TIME": 1.0})
    tl.takeoff_and_hover()
    tl.on_ground()  # touch down: low thrust, no motion
    t0 = tl.now_us
    while not tl.out.land.landed:
        tl.step()
    landed_after = (tl.now_us - t0) * 1e-6
    assert 0.95 <= landed_after <= 1.1
    assert tl.armed
    while tl.armed:
        tl.step()
    assert (tl.now_us - t0) * 1e-6 == pytest.approx(3.0, abs=0.1)
    assert "Disarmed by landing" in tl.texts


def test_auto_disarm_when_no_takeoff_after_arming():
    tl = Timeline({"COM_DISARM_PRFLT": 4.0})
    tl.on_ground()
    tl.step()
    tl.arm()
    tl.run(3.9)
    assert tl.armed
    tl.run(0.2)
    assert not tl.armed and "Disarmed by auto preflight disarming" in tl.texts


def test_takeoff_done_switches_to_hold():
    tl = _ready()
    assert tl.command(mav.NAV_TAKEOFF) == mav.RESULT_ACCEPTED
    assert tl.nav_state == NavState.AUTO_TAKEOFF
    fwd = [c for c in tl.nav_commands if c.command == mav.NAV_TAKEOFF]
    assert len(fwd) == 1 and math.isnan(fwd[0].param7)  # NaN altitude: the navigator uses MIS_TAKEOFF_ALT
    tl.arm()
    tl.flying(2.5)
    tl.run(0.5)
    assert tl.nav_state == NavState.AUTO_TAKEOFF
    tl.nav = replace(tl.nav, takeoff_done=True)
    tl.run(0.1)
    assert tl.nav_state == NavState.AUTO_LOITER
