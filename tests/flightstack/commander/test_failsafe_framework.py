"""The failsafe framework as PX4's failsafe_test: set a flag, advance time, assert the action."""
import pytest

from flightstack.lib.commander.failsafe import (FailsafeFlags, FailsafeFramework, FailsafeParams,
                                                failsafe_checks)
from flightstack.topics import FailsafeAction as A

S = 1_000_000


class FS:
    def __init__(self, **params):
        self.p = FailsafeParams(**params)
        self.fw = FailsafeFramework()
        self.t = 0
        self.messages = []

    def at(self, t_s, armed=True, landed=False, change=False, **flags):
        self.t = int(t_s * S)
        d = self.fw.update(self.t, failsafe_checks(FailsafeFlags(**flags), self.p), armed, landed, change,
                           self.p.com_fail_act_t)
        self.messages += [m for m, _ in d.messages]
        return d


def test_no_trigger_no_action():
    fs = FS(nav_dll_act=2)
    assert fs.at(0).action == A.NONE
    assert fs.at(100).action == A.NONE


def test_datalink_loss_holds_for_com_fail_act_t_then_returns():
    fs = FS(nav_dll_act=2, com_fail_act_t=5.0)
    d = fs.at(0.0, gcs_connection_lost=True)
    assert d.action == A.HOLD and d.selected == A.RTL
    assert d.delay_remaining_s == pytest.approx(5.0)
    assert fs.at(4.9, gcs_connection_lost=True).action == A.HOLD
    assert fs.at(5.0, gcs_connection_lost=True).action == A.RTL
    # ON_MODE_CHANGE_OR_DISARM: the link coming back does not stop the return ...
    assert fs.at(7.0, gcs_connection_lost=False).action == A.RTL
    # ... a user mode change does.
    assert fs.at(8.0, gcs_connection_lost=False, change=True).action == A.NONE
    assert any("no connection to the ground control station" in m for m in fs.messages)


def test_hold_action_clears_when_condition_clears():
    fs = FS(nav_dll_act=1)
    assert fs.at(0, gcs_connection_lost=True).action == A.HOLD
    assert fs.at(10, gcs_connection_lost=True).action == A.HOLD
    assert fs.at(11, gcs_connection_lost=False).action == A.NONE


def test_zero_delay_acts_at_once_and_landed_never_waits():
    assert FS(nav_dll_act=3, com_fail_act_t=0.0).at(0, gcs_connection_lost=True).action == A.LAND
    assert FS(nav_dll_act=3, com_fail_act_t=5.0).at(0, landed=True, gcs_connection_lost=True).action == A.LAND


def test_most_severe_action_wins_the_ladder():
    fs = FS(nav_dll_act=2, com_low_bat_act=3, gf_action=1, com_act_fail_act=4, com_fail_act_t=0.0)
    assert fs.at(0, geofence_breached=True).action == A.WARN
    assert fs.at(1, geofence_breached=True, gcs_connection_lost=True).action == A.RTL
    assert fs.at(2, geofence_breached=True, gcs_connection_lost=True, battery_warning=3).action == A.LAND
    assert fs.at(3, geofence_breached=True, gcs_connection_lost=True, battery_warning=3,
                 motor_failure=True).action == A.TERMINATE


def test_escalation_inside_an_episode_is_not_delayed_again():
    fs = FS(nav_dll_act=2, com_low_bat_act=3, com_fail_act_t=5.0)
    assert fs.at(0, gcs_connection_lost=True).action == A.HOLD
    assert fs.at(5, gcs_connection_lost=True).action == A.RTL
    # battery emergency during the return: Land at once
    assert fs.at(6, gcs_connection_lost=True, battery_warning=3).action == A.LAND


def test_escalation_during_the_delay_keeps_the_same_deadline():
    fs = FS(nav_dll_act=2, com_low_bat_act=2, com_fail_act_t=5.0)
    assert fs.at(0, gcs_connection_lost=True).action == A.HOLD
    assert fs.at(3, gcs_connection_lost=True, battery_warning=2).action == A.HOLD
    assert fs.at(5, gcs_connection_lost=True, battery_warning=2).action == A.LAND


def test_user_takeover_during_the_delay_suppresses_until_the_condition_clears():
    fs = FS(nav_dll_act=2, com_fail_act_t=5.0)
    assert fs.at(0, gcs_connection_lost=True).action == A.HOLD
    assert fs.at(2, gcs_connection_lost=True, change=True).action == A.NONE
    assert fs.at(30, gcs_connection_lost=True).action == A.NONE  # taken over: stays off
    assert fs.at(31, gcs_connection_lost=False).action == A.NONE
    assert fs.at(32, gcs_connection_lost=True).action == A.HOLD  # re-armed: a new loss acts again


def test_terminate_and_disarm_cannot_be_taken_over_and_never_wait():
    fs = FS(nav_dll_act=5, com_fail_act_t=5.0)
    assert fs.at(0, gcs_connection_lost=True).action == A.TERMINATE
    assert fs.at(1, gcs_connection_lost=False, change=True).action == A.TERMINATE
    fs = FS(nav_dll_act=6)
    assert fs.at(0, gcs_connection_lost=True).action == A.DISARM


def test_disarmed_resets_everything():
    fs = FS(nav_dll_act=5)
    assert fs.at(0, gcs_connection_lost=True).action == A.TERMINATE
    assert fs.at(1, armed=False, gcs_connection_lost=True).action == A.NONE
    assert fs.at(2, armed=True, gcs_connection_lost=False).action == A.NONE


@pytest.mark.parametrize("flag,param,value,expected", [
    ("gcs_connection_lost", "nav_dll_act", 0, A.NONE),
    ("gcs_connection_lost", "nav_dll_act", 1, A.HOLD),
    ("gcs_connection_lost", "nav_dll_act", 2, A.RTL),
    ("gcs_connection_lost", "nav_dll_act", 3, A.LAND),
    ("gcs_connection_lost", "nav_dll_act", 5, A.TERMINATE),
    ("gcs_connection_lost", "nav_dll_act", 6, A.DISARM),
    ("geofence_breached", "gf_action", 0, A.NONE),
    ("geofence_breached", "gf_action", 1, A.WARN),
    ("geofence_breached", "gf_action", 2, A.HOLD),
    ("geofence_breached", "gf_action", 3, A.RTL),
    ("geofence_breached", "gf_action", 4, A.TERMINATE),
    ("geofence_breached", "gf_action", 5, A.LAND),
    ("motor_failure", "com_act_fail_act", 0, A.WARN),
    ("motor_failure", "com_act_fail_act", 1, A.HOLD),
    ("motor_failure", "com_act_fail_act", 2, A.LAND),
    ("motor_failure", "com_act_fail_act", 3, A.RTL),
    ("motor_failure", "com_act_fail_act", 4, A.TERMINATE),
    ("offboard_lost", "com_obl_rc_act", 0, A.HOLD),
    ("offboard_lost", "com_obl_rc_act", 3, A.RTL),
    ("offboard_lost", "com_obl_rc_act", 4, A.LAND),
    ("offboard_lost", "com_obl_rc_act", 5, A.HOLD),
    ("manual_control_lost", "nav_rcl_act", 2, A.RTL),
])
def test_trigger_parameter_maps_to_action(flag, param, value, expected):
    fs = FS(com_fail_act_t=0.0, **{param: value})
    assert fs.at(0, **{flag: True}).action == expected


@pytest.mark.parametrize("act,level,expected", [
    (0, 1, A.WARN), (0, 2, A.WARN), (0, 3, A.WARN),
    (2, 1, A.WARN), (2, 2, A.LAND), (2, 3, A.LAND),
    (3, 1, A.WARN), (3, 2, A.RTL), (3, 3, A.LAND),
])
def test_battery_levels_and_com_low_bat_act(act, level, expected):
    assert FS(com_low_bat_act=act, com_fail_act_t=0.0).at(0, battery_warning=level).action == expected


def test_battery_warning_is_announced_once():
    fs = FS()
    for t in range(5):
        fs.at(t, battery_warning=1)
    assert sum("low battery" in m for m in fs.messages) == 1


def test_attitude_failure_disarms_in_the_takeoff_window_else_terminates_or_warns():
    assert FS().at(0, attitude_failure=True, in_takeoff_window=True).action == A.DISARM
    assert FS().at(0, attitude_failure=True).action == A.WARN  # CBRK_FLIGHTTERM = 121212
    assert FS(cbrk_flightterm=0).at(0, attitude_failure=True).action == A.TERMINATE


def test_estimator_failure_lands_at_once_and_clears_with_the_condition():
    fs = FS(com_fail_act_t=5.0)
    assert fs.at(0, estimator_failure=True).action == A.LAND
    assert fs.at(1, estimator_failure=False).action == A.NONE


def test_motor_failure_is_latched_until_a_mode_change():
    fs = FS(com_act_fail_act=2, com_fail_act_t=0.0)
    assert fs.at(0, motor_failure=True).action == A.LAND
    assert fs.at(1, motor_failure=False).action == A.LAND
    assert fs.at(2, motor_failure=False, change=True).action == A.NONE
