"""MAVSDK (4.1.0, unmodified) against `m4 sitl`, one flight: Telemetry at the rates it asks
for, Param, Action (arm, takeoff, goto_location, set_current_speed, hold, RTL) and Failure
(partial, then complete loss of motor 4, flown through to the landing).

The Failure plugin is created while SYS_FAILURE_EN is 0 and learns the change only from the
PARAM_VALUE the vehicle sends on every link a poll after the echo (PX4's behaviour): without
it `inject` answers DISABLED. What the plant did is read back from the SITL's ULog."""
import math

import numpy as np
import pytest
from mavsdk.plugins.action import Action
from mavsdk.plugins.failure import Failure, FailureResult, FailureType, FailureUnit
from mavsdk.plugins.param import Param, ParamError
from mavsdk.plugins.telemetry import FlightMode, LandedState, Telemetry

from mavsdk_sitl import MavsdkSitl, SimClock, ned_of, read_ulog, wait_healthy

ALT = 5.0


@pytest.fixture(scope="module")
def fl(tmp_path_factory):
    log_dir = str(tmp_path_factory.mktemp("mavsdk_action"))
    s = MavsdkSitl(log_dir, salt=1)
    s.tel, s.param, s.action = Telemetry(s.system), Param(s.system), Action(s.system)
    s.failure = Failure(s.system)  # reads SYS_FAILURE_EN = 0 now
    s.clock = SimClock(s.tel)
    s.events = {}
    yield s
    s.close()


def _rate(fl, subscribe, seconds=3.0) -> float:
    """Messages per second of simulated time for one MAVSDK subscription."""
    stamps = []
    handle = subscribe(lambda *_: stamps.append(fl.clock.t_us))
    fl.clock.wait_sim(seconds)
    unsub = getattr(fl.tel, subscribe.__name__.replace("subscribe_", "unsubscribe_"))
    unsub(handle)
    return (len(stamps) - 1) / ((stamps[-1] - stamps[0]) * 1e-6)


def test_telemetry_health_and_requested_rates(fl):
    assert wait_healthy(fl.tel)
    assert fl.tel.flight_mode() == FlightMode.HOLD
    assert fl.tel.landed_state() == LandedState.ON_GROUND and not fl.tel.armed()
    home = fl.tel.home()
    assert home.latitude_deg == pytest.approx(47.397742, abs=1e-5)
    assert home.longitude_deg == pytest.approx(8.545594, abs=1e-5)
    bat = fl.tel.battery()
    assert 90.0 < bat.remaining_percent <= 100.0 and bat.voltage_v > 20.0
    for name, hz in (("position", 10.0), ("battery", 2.0), ("landed_state", 4.0)):
        getattr(fl.tel, f"set_rate_{name}")(hz)
        assert _rate(fl, getattr(fl.tel, f"subscribe_{name}")) == pytest.approx(hz, rel=0.25), name
    fl.tel.set_rate_attitude_euler(25.0)
    assert _rate(fl, fl.tel.subscribe_attitude_euler) == pytest.approx(25.0, rel=0.25)


def test_param_get_set_and_refusal(fl):
    assert fl.param.get_param_int("SYS_FAILURE_EN") == 0
    fl.param.set_param_float("MIS_TAKEOFF_ALT", ALT)
    assert fl.param.get_param_float("MIS_TAKEOFF_ALT") == pytest.approx(ALT)
    with pytest.raises(ParamError):
        fl.param.set_param_int("SYS_FAILURE_EN", 7)  # out of range: refused, unchanged
    assert fl.param.get_param_int("SYS_FAILURE_EN") == 0
    with pytest.raises(ParamError):
        fl.param.set_param_float("SYS_FAILURE_EN", 1.0)  # INT32 parameter: wrong type
    everything = fl.param.get_all_params()
    names = {p.name for p in everything.int_params} | {p.name for p in everything.float_params}
    assert {"SYS_FAILURE_EN", "MIS_TAKEOFF_ALT", "COM_OF_LOSS_T", "MAV_SYS_ID"} <= names
    assert len(names) > 50
    fl.param.set_param_int("SYS_FAILURE_EN", 1)  # the Failure plugin hears the re-send
    # ... if no other parameter request is in flight when it comes (0.1 s of wall time after
    # the echo): MAVSDK's queue hands a PARAM_VALUE to the request at its head, not to the
    # plugin. Two simulated seconds are at least 0.5 s of wall time at the SITL's speed 4.
    fl.clock.wait_sim(2.0)


def test_arm_takeoff_goto_speed_hold(fl):
    a, tel = fl.action, fl.tel
    assert a.get_takeoff_altitude() == pytest.approx(ALT)  # MIS_TAKEOFF_ALT, set above
    a.arm()
    assert fl.clock.until(tel.armed, 10)
    home = tel.home()
    a.takeoff()
    assert fl.clock.until(lambda: tel.landed_state() == LandedState.IN_AIR, 30)
    assert fl.clock.until(lambda: tel.flight_mode() == FlightMode.HOLD and
                    abs(tel.position().relative_altitude_m - ALT) < 0.5, 60)
    n, e, d = ned_of(tel.position(), home)
    assert math.hypot(n, e) < 0.5
    a.set_current_speed(1.5)
    lat = home.latitude_deg + math.degrees(10.0 / 6378137.0)
    a.goto_location(lat, home.longitude_deg, home.absolute_altitude_m + ALT, 90.0)
    speeds = []
    h = tel.subscribe_velocity_ned(lambda v, *_: speeds.append(math.hypot(v.north_m_s, v.east_m_s)))

    def arrived():
        n, e, _ = ned_of(tel.position(), home)
        return abs(n - 10.0) < 0.5 and abs(e) < 0.5
    assert fl.clock.until(arrived, 60)
    tel.unsubscribe_velocity_ned(h)
    assert 1.0 < max(speeds) < 1.5 + 0.3  # DO_CHANGE_SPEED held the cruise (MPC_XY_CRUISE 5)
    assert fl.clock.until(lambda: abs(fl.clock.euler.yaw_deg - 90.0) < 5.0, 20)
    a.hold()
    assert fl.clock.until(lambda: tel.flight_mode() == FlightMode.HOLD, 5)
    fl.clock.wait_sim(2.0)
    v = tel.velocity_ned()
    assert math.hypot(v.north_m_s, v.east_m_s) < 0.3


def test_failure_partial_then_motor_off_is_flown_through(fl):
    f, tel = fl.failure, fl.tel
    assert f.inject(FailureUnit.SYSTEM_MOTOR, FailureType.SLOW, 4) == FailureResult.SUCCESS
    fl.events["slow_s"] = fl.clock.now_s
    fl.clock.wait_sim(3.0)
    assert f.inject(FailureUnit.SYSTEM_MOTOR, FailureType.OFF, 4) == FailureResult.SUCCESS
    fl.events["off_s"] = fl.clock.now_s
    lowest = []
    h = tel.subscribe_position(lambda p, *_: lowest.append(p.relative_altitude_m))
    fl.clock.wait_sim(6.0)
    tel.unsubscribe_position(h)
    assert tel.in_air() and min(lowest) > ALT - 2.0  # still flying, no fall


def test_rtl_brings_it_home_and_lands(fl):
    a, tel = fl.action, fl.tel
    a.set_return_to_launch_altitude(ALT)
    fl.param.set_param_float("RTL_DESCEND_ALT", 3.0)
    assert a.get_return_to_launch_altitude() == pytest.approx(ALT)
    a.return_to_launch()
    assert fl.clock.until(lambda: tel.flight_mode() == FlightMode.RETURN_TO_LAUNCH, 5)
    assert fl.clock.until(lambda: tel.landed_state() == LandedState.ON_GROUND, 120)
    assert fl.clock.until(lambda: not tel.armed(), 30)  # COM_DISARM_LAND
    n, e, _ = ned_of(tel.position(), tel.home())
    assert math.hypot(n, e) < 1.5


def test_plant_lost_the_motor_and_did_not_crash(fl):
    """After the SITL exits, from its ULog: rotor 4 delivered half its commanded thrust after
    the SLOW injection and nothing after OFF, the other three carried the vehicle, and it
    stayed above 3 m through the loss."""
    assert fl.close() == 0
    ti, inj = read_ulog(fl.log_dir, "failure_injection")
    assert list(inj["failure_type"]) == [FailureType.SLOW, FailureType.OFF] and set(inj["instance"]) == {4}
    t_slow, t_off = ti
    tc, cmd = read_ulog(fl.log_dir, "actuator_motors")
    tg, plant = read_ulog(fl.log_dir, "rotor_thrust_groundtruth")
    delivered = np.asarray(plant["thrust[3]"])
    commanded = np.interp(tg, tc, np.asarray(cmd["thrust[3]"]))
    slow = (tg > t_slow + 0.5) & (tg < t_off) & (commanded > 1.0)  # NaN (a stopped rotor) drops out
    assert slow.sum() > 100
    assert np.median(delivered[slow] / commanded[slow]) == pytest.approx(0.5, abs=0.1)  # M4_FAIL_SLOW_FR
    off = (tg > t_off + 0.5) & (tg < t_off + 5.0)
    assert np.all(delivered[off] < 0.05)
    assert np.all(np.asarray(plant["thrust[0]"])[off] > 5.0)
    tz, pos = read_ulog(fl.log_dir, "vehicle_local_position_groundtruth")
    z = np.asarray(pos["z"])[(tz > t_off) & (tz < t_off + 5.0)]
    assert z.max() < -(ALT - 2.0)
