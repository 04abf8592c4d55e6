"""MAVSDK Offboard (4.1.0, unmodified) against `m4 sitl`, one flight.

Start as MAVSDK's own example does it (one setpoint, then start(): PX4's offboardCheck asks
only for a setpoint younger than COM_OF_LOSS_T); a 6 m square of position setpoints, each
corner within 0.5 m and 10 deg of yaw inside 25 s of simulated time; velocity setpoints in
NED and in the body frame (with a yaw rate) flown within 0.3 m/s; then bad input: NaN in a
used field is ignored with a STATUSTEXT and, the stream being as good as silent, PX4's
offboard-loss rule (COM_OF_LOSS_T, then COM_OBL_RC_ACT 0: Hold) takes over; an unsupported
frame and attitude-rate setpoints are ignored with a STATUSTEXT too."""
import math

import pytest
from mavsdk.plugins.action import Action
from mavsdk.plugins.offboard import (AttitudeRate, Offboard, OffboardError, OffboardResult, PositionNedYaw,
                                     VelocityBodyYawspeed, VelocityNedYaw)
from mavsdk.plugins.param import Param
from mavsdk.plugins.telemetry import FlightMode, LandedState, Telemetry

from mavsdk_sitl import MavsdkSitl, SimClock, wait_healthy

ALT = 5.0
SQUARE = [(6.0, 0.0, 90.0), (6.0, 6.0, 180.0), (0.0, 6.0, -90.0), (0.0, 0.0, 0.0)]  # north, east, yaw


def _wrap(deg):
    return (deg + 180.0) % 360.0 - 180.0


@pytest.fixture(scope="module")
def fl(tmp_path_factory):
    s = MavsdkSitl(str(tmp_path_factory.mktemp("mavsdk_offboard")), salt=3)
    s.tel, s.action, s.offboard, s.param = Telemetry(s.system), Action(s.system), Offboard(s.system), Param(s.system)
    s.clock = SimClock(s.tel)
    s.texts = []
    s.tel.subscribe_status_text(lambda t, *_: s.texts.append(t.text))
    s.tel.set_rate_position_velocity_ned(20.0)
    yield s
    s.close()


def _ned(fl):
    pv = fl.tel.position_velocity_ned()
    return pv.position, pv.velocity


def test_start_needs_only_one_recent_setpoint(fl):
    assert wait_healthy(fl.tel)
    fl.param.set_param_float("MIS_TAKEOFF_ALT", ALT)
    fl.action.arm()
    fl.action.takeoff()
    assert fl.clock.until(lambda: fl.tel.flight_mode() == FlightMode.HOLD and fl.tel.in_air() and
                    abs(fl.tel.position().relative_altitude_m - ALT) < 0.5, 60)
    with pytest.raises(OffboardError) as e:
        fl.offboard.start()  # MAVSDK itself: nothing to send yet
    assert e.value.result == OffboardResult.NO_SETPOINT_SET
    p, _ = _ned(fl)
    fl.offboard.set_position_ned(PositionNedYaw(p.north_m, p.east_m, -ALT, 0.0))
    assert fl.offboard.start() == OffboardResult.SUCCESS  # at once, no second of proof of life
    assert fl.clock.until(lambda: fl.tel.flight_mode() == FlightMode.OFFBOARD, 5)


@pytest.mark.parametrize("corner", range(len(SQUARE)))
def test_square_corner_reached_within_half_a_metre_and_10_deg(fl, corner):
    n, e, yaw = SQUARE[corner]
    fl.offboard.set_position_ned(PositionNedYaw(n, e, -ALT, yaw))

    def there():
        p, _ = _ned(fl)
        return (math.hypot(p.north_m - n, p.east_m - e) < 0.5 and abs(p.down_m + ALT) < 0.5
                and abs(_wrap(fl.clock.euler.yaw_deg - yaw)) < 10.0)
    assert fl.clock.until(there, 25.0)  # simulated seconds
    assert fl.tel.flight_mode() == FlightMode.OFFBOARD


def _velocity_error(fl, want, settle_s=4.0, window_s=2.0) -> float:
    """Largest |v - want| (m/s) over `window_s` after `settle_s` of simulated time."""
    fl.clock.wait_sim(settle_s)
    errs = []
    h = fl.tel.subscribe_position_velocity_ned(lambda pv, *_: errs.append(math.dist(
        (pv.velocity.north_m_s, pv.velocity.east_m_s, pv.velocity.down_m_s), want)))
    fl.clock.wait_sim(window_s)
    fl.tel.unsubscribe_position_velocity_ned(h)
    assert len(errs) > 10
    return max(errs)


def test_velocity_ned_flown_within_0_3(fl):
    fl.offboard.set_velocity_ned(VelocityNedYaw(1.0, -0.5, 0.0, 0.0))
    assert _velocity_error(fl, (1.0, -0.5, 0.0)) < 0.3
    fl.offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
    assert _velocity_error(fl, (0.0, 0.0, 0.0), settle_s=3.0) < 0.3


def test_velocity_body_with_yaw_rate(fl):
    psi = math.radians(fl.clock.euler.yaw_deg)
    fl.offboard.set_velocity_body(VelocityBodyYawspeed(1.0, 0.0, 0.0, 0.0))  # forward along the heading
    assert _velocity_error(fl, (math.cos(psi), math.sin(psi), 0.0)) < 0.3
    y0, t0 = fl.clock.euler.yaw_deg, fl.clock.now_s
    fl.offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 20.0))
    fl.clock.wait_sim(4.0)
    rate = _wrap(fl.clock.euler.yaw_deg - y0) / (fl.clock.now_s - t0)
    assert rate == pytest.approx(20.0, abs=5.0)


def _seen(fl, fragment: str) -> bool:
    return any(fragment in t for t in list(fl.texts))


def test_nan_setpoint_is_ignored_and_the_loss_rule_holds(fl):
    p, _ = _ned(fl)
    fl.offboard.set_position_ned(PositionNedYaw(float("nan"), p.east_m, -ALT, 0.0))
    t0 = fl.clock.now_s
    assert fl.clock.until(lambda: _seen(fl, "Offboard ignored: x is nan"), 10)
    assert fl.clock.until(lambda: fl.tel.flight_mode() == FlightMode.HOLD, 20)  # COM_OF_LOSS_T 1 s, then Hold
    assert 0.9 <= fl.clock.now_s - t0 <= 2.5
    q, v = _ned(fl)
    assert math.hypot(q.north_m - p.north_m, q.east_m - p.east_m) < 1.0  # nothing else happened
    assert fl.tel.in_air()


def test_unsupported_frame_and_attitude_rate_are_ignored_with_a_statustext(fl):
    from mavlink.dialect import MAV
    from mavlink.gcs import GcsClient
    gcs = GcsClient(f"udpout:127.0.0.1:{18570 + fl.offset}", sysid=255, compid=190, timeout_s=1.0)
    try:
        gcs.conn.mav.set_position_target_local_ned_send(0, 1, 1, MAV.MAV_FRAME_GLOBAL, 0xFF8, 1, 2, -3,
                                                        0, 0, 0, 0, 0, 0, 0, 0)
        assert fl.clock.until(lambda: _seen(fl, "Offboard ignored: frame 0 unsupported"), 10)
    finally:
        gcs.close()
    fl.offboard.set_attitude_rate(AttitudeRate(0.0, 0.0, 10.0, 0.5))
    assert fl.clock.until(lambda: _seen(fl, "Offboard ignored: attitude/rate unsupported"), 10)
    with pytest.raises(OffboardError):
        fl.offboard.start()  # no usable setpoint: refused like a silent stream
    assert fl.tel.flight_mode() == FlightMode.HOLD and fl.tel.in_air()


def test_land_action_lands_and_disarms(fl):
    fl.action.land()
    assert fl.clock.until(lambda: fl.tel.flight_mode() == FlightMode.LAND, 5)
    assert fl.clock.until(lambda: fl.tel.landed_state() == LandedState.ON_GROUND, 60)
    assert fl.clock.until(lambda: not fl.tel.armed(), 30)  # COM_DISARM_LAND
    assert fl.close() == 0  # the SITL never crashed on any of it
