"""HEARTBEAT at a constant 1 Hz and the stream rates, all in simulated time: polled 10 s of
sim time with the wall clock standing still, the counts are exact. HEARTBEAT also keeps 1 Hz
of wall time when the simulation lags (a ground station's link check runs on wall time)."""
import math

import pytest
from mav_harness import Harness

from flightstack.topics import ArmingState, FailsafeAction, NavState


def _drain(c, into):
    while (m := c.conn.recv_match(blocking=False)) is not None:
        into.append(m)


@pytest.fixture
def still():
    """The wall clock stands still: only simulated time schedules the streams."""
    h = Harness(clock=lambda: 1.8e9)
    yield h
    h.close()


def _heartbeats(h, polls):
    c = h.client()
    got = []
    h.now_us = -h.STEP_US
    for _ in range(polls):
        h.step()
        _drain(c, got)
    for _ in range(20):
        _drain(c, got)
    return sum(m.get_type() == "HEARTBEAT" for m in got)


@pytest.mark.parametrize("wall_per_poll_s, expected", [(0.125, (124, 126)), (0.002, (10, 10))])
def test_heartbeat_keeps_one_hertz_of_wall_time(wall_per_poll_s, expected):
    """10 s of sim time in 1000 polls: at 0.08x real time (125 s of wall clock) ~125
    heartbeats, one per wall second; at 5x real time the 1 Hz of sim time (10) rules."""
    wall = [1.8e9]

    def clock():
        wall[0] += wall_per_poll_s  # one read per poll
        return wall[0]
    h = Harness(clock=clock)
    try:
        n = _heartbeats(h, 1000)
    finally:
        h.close()
    assert expected[0] <= n <= expected[1]


def test_rates_in_simulated_time(still):
    harness = still
    c = harness.client()
    got = []
    harness.now_us = -harness.STEP_US  # polls at t = 0, 10 ms, ..., 9.99 s
    for _ in range(1000):  # 10 s of sim time, no sleeping
        harness.step()
        _drain(c, got)
    for _ in range(20):
        _drain(c, got)
    count = {}
    for m in got:
        count[m.get_type()] = count.get(m.get_type(), 0) + 1
    assert count["HEARTBEAT"] == 10
    assert count["ATTITUDE"] == 500 and count["GLOBAL_POSITION_INT"] == 500  # SITL's 50 Hz
    assert count["SYS_STATUS"] == 10 and count["EXTENDED_SYS_STATE"] == 10
    assert count["VFR_HUD"] == 40 and count["GPS_RAW_INT"] == 50
    assert count["HOME_POSITION"] == 5 and count["MISSION_CURRENT"] == 10
    assert count["NAMED_VALUE_FLOAT"] == 10 * 8  # phi1..4, psi1..4 at 1 Hz (no NMPC topic here)


def test_heartbeat_fields_follow_vehicle_status(harness):
    c = harness.client()
    st = harness.stack
    cases = [
        (dict(arming_state=ArmingState.DISARMED, nav_state=NavState.POSCTL), 81, 196608, 3),
        (dict(arming_state=ArmingState.ARMED, nav_state=NavState.AUTO_MISSION), 157, 67371008, 4),
        (dict(arming_state=ArmingState.ARMED, nav_state=NavState.AUTO_RTL, failsafe=True,
              failsafe_action=FailsafeAction.RTL), 157, 84148224, 5),
    ]
    for kw, base, custom, status in cases:
        st._set(**kw)
        harness.step(100)
        hb = None
        while (m := c.conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.1)) is not None:
            hb = m
        assert hb is not None
        assert (hb.type, hb.autopilot, hb.base_mode, hb.custom_mode, hb.system_status, hb.mavlink_version) == \
            (2, 12, base, custom, status, 3)
        assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
        assert hb.get_msgbuf()[0] == 0xFD  # MAVLink 2


def test_telemetry_values(harness):
    c = harness.client()
    harness.step(300)
    msgs = {}
    while (m := c.conn.recv_match(blocking=True, timeout=0.2)) is not None:
        msgs[m.get_type()] = m
    gp = msgs["GLOBAL_POSITION_INT"]
    # stack stub: p_N = (1, 2, -3) relative to home at 488 m
    assert abs(gp.relative_alt - 3000) <= 1 and abs(gp.alt - 491000) <= 1
    assert abs(gp.lat - round(47.397742e7 + 1 / 6371000 * 180 / math.pi * 1e7)) <= 2
    lp = msgs["LOCAL_POSITION_NED"]
    assert (round(lp.x, 3), round(lp.y, 3), round(lp.z, 3)) == (1.0, 2.0, -3.0)
    ss = msgs["SYS_STATUS"]
    for bit in (1, 2, 4, 8, 32, 0x200000, 0x10000000):  # gyro accel mag baro gps ahrs prearm
        assert ss.onboard_control_sensors_present & bit and ss.onboard_control_sensors_health & bit
    assert msgs["EXTENDED_SYS_STATE"].landed_state == 0  # no land detector topic: UNDEFINED
    hp = msgs["HOME_POSITION"]
    assert (hp.latitude, hp.longitude, hp.altitude) == (473977420, 85455940, 488000)
    assert msgs["ALTITUDE"].altitude_relative == 3.0
    nvf = [m for m in [msgs["NAMED_VALUE_FLOAT"]]]
    assert nvf[0].name in {f"phi{i}" for i in range(1, 5)} | {f"psi{i}" for i in range(1, 5)}


def test_prearm_bit_tracks_vehicle_status(harness):
    c = harness.client()
    harness.stack._set(prearm_ok=False)
    harness.step(150)
    ss = None
    while (m := c.conn.recv_match(type="SYS_STATUS", blocking=True, timeout=0.1)) is not None:
        ss = m
    assert ss.onboard_control_sensors_present & 0x10000000
    assert not ss.onboard_control_sensors_health & 0x10000000


def test_wind_cov_carries_the_wind_estimate_at_half_a_hertz(still):
    """WIND_COV as PX4 streams it to a ground station: 0.5 Hz, north / east, summed variance,
    at the vehicle's altitude (the stub flies at 491 m)."""
    from flightstack.topics import Wind
    h = still
    c = h.client()
    got = []
    h.now_us = -h.STEP_US
    for i in range(1000):  # 10 s, the detector's 10 Hz wind topic
        if i % 10 == 0:
            h.bus.publish(Wind(h.now_us + h.STEP_US, h.now_us, 5.5, -2.0, 0.25, 0.36))
        h.step()
        _drain(c, got)
    for _ in range(20):
        _drain(c, got)
    wind = [m for m in got if m.get_type() == "WIND_COV"]
    assert len(wind) == 5
    w = wind[-1]
    assert (w.wind_x, w.wind_y, w.wind_z) == (5.5, -2.0, 0.0)
    assert abs(w.var_horiz - 0.61) < 1e-6 and abs(w.wind_alt - 491.0) < 1e-3
