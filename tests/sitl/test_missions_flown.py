"""Issue 6 in SITL, on the EKF estimate with sensor noise: a mission flown end to end and
the failsafes that bring the robot home (data-link loss, geofence, critical battery)."""
import math

import numpy as np

from flightstack.lib.mission_files import load_mission_file
from flightstack.topics import GcsHeartbeat, GroundTruth, VehicleStatus
from sitl.sim import SimOptions, Simulation

ARM, TAKEOFF, SET_MODE, REPOSITION, MISSION_START, INJECT_FAILURE = 400, 22, 176, 192, 300, 420


def _ready(sim):
    assert sim.run_until(lambda: (s := sim.bus.latest(VehicleStatus)) is not None and s.prearm_ok, 40)


def _disarmed(sim):
    s = sim.bus.latest(VehicleStatus)
    return s is not None and int(s.arming_state) == 1


def _track(sim, seconds, stop=None):
    """Fly, recording the true path; stop early when stop() holds (after 1 s)."""
    path = []
    end = sim.now_us + int(seconds * 1e6)
    t0 = sim.now_us
    while sim.now_us < end:
        sim.run_for(0.1)
        path.append(sim.bus.latest(GroundTruth).p_N.copy())
        if stop is not None and sim.now_us - t0 > 1e6 and stop():
            break
    return np.array(path)


def _start_square_mission(sim):
    """Upload missions/square_10m.plan, AUTO.MISSION, arm: the flight begins."""
    plan = load_mission_file("missions/square_10m.plan")
    _ready(sim)
    sim.upload(tuple(plan.mission))
    sim.run_for(0.1)
    sim.command(SET_MODE, 1.0, 4.0, 4.0)
    sim.run_for(0.1)
    sim.command(ARM, 1.0)
    return plan


def test_square_mission_then_rtl_lands_home_and_disarms():
    sim = Simulation(SimOptions(seed=3, params={"RTL_RETURN_ALT": 12.0, "MIS_TAKEOFF_ALT": 10.0}))
    try:
        plan = _start_square_mission(sim)
        path = _track(sim, 120.0, stop=lambda: _disarmed(sim))
        assert _disarmed(sim), "did not land and disarm by itself"
        corners = [np.array(sim.projection.to_ned(it.x * 1e-7, it.y * 1e-7, sim.projection.ref_alt_m)[:2])
                   for it in plan.mission if it.command == 16]
        misses = [float(np.linalg.norm(path[:, :2] - c, axis=1).min()) for c in corners]
        assert max(misses) < 1.0, misses
        assert float(np.linalg.norm(path[-1, :2])) < 0.5  # landed within 0.5 m of home
        assert abs(path[:, 2].min() + 12.0) < 1.0  # climbed to RTL_RETURN_ALT first
    finally:
        sim.close()


def test_rotor_lost_at_cruise_returns_level_and_lands_home():
    """A complete loss of rotor 4 on the first leg at cruise (above 3 m/s: the 10 m leg's peak is
    about 3.7 m/s), detected by the stack (never told): the envelope leaves ~5 % thrust margin, so the mission slows down and the final RTL returns at
    the current altitude instead of climbing to RTL_RETURN_ALT (60 m) on two saturated rotors."""
    sim = Simulation(SimOptions(seed=4, params={"SYS_FAILURE_EN": 1, "MIS_TAKEOFF_ALT": 10.0}))
    try:
        _start_square_mission(sim)
        assert sim.run_until(lambda: np.linalg.norm(sim.bus.latest(GroundTruth).v_N[:2]) > 3.0, 40)
        sim.command(INJECT_FAILURE, 101.0, 1.0, 4.0)  # SYSTEM_MOTOR, OFF, motor 4
        truth = []
        end = sim.now_us + 120_000_000
        while sim.now_us < end and not (_disarmed(sim) and len(truth) > 20):
            sim.run_for(0.05)
            truth.append(sim.bus.latest(GroundTruth))
        assert _disarmed(sim), "did not land and disarm"
        airborne = [g for g in truth if not g.in_contact]
        tilt = max(math.degrees(math.acos(max(-1.0, min(1.0, 1 - 2 * (g.q_NB[1] ** 2 + g.q_NB[2] ** 2)))))
                   for g in airborne)
        rate = max(math.degrees(float(np.linalg.norm(g.w_B))) for g in airborne)
        assert tilt <= 20.0 and rate <= 200.0, (tilt, rate)
        assert min(g.p_N[2] for g in truth) > -11.0  # no climb toward RTL_RETURN_ALT
        assert float(np.linalg.norm(truth[-1].p_N[:2])) < 1.0  # home
    finally:
        sim.close()


def _hover_at(sim, north_m, alt_m):
    _ready(sim)
    sim.command(ARM, 1.0)
    sim.run_for(0.1)
    sim.command(TAKEOFF)
    assert sim.run_until(lambda: abs(sim.bus.latest(GroundTruth).p_N[2] + alt_m) < 0.3, 30)
    lat, lon, _ = sim.projection.to_geo(north_m, 0.0, 0.0)
    sim.command(REPOSITION, -1.0, 1.0, math.nan, math.nan, lat, lon, sim.projection.ref_alt_m + alt_m)
    assert sim.run_until(lambda: abs(sim.bus.latest(GroundTruth).p_N[0] - north_m) < 0.5, 30)


def test_data_link_loss_returns_and_lands():
    sim = Simulation(SimOptions(seed=4, params={"NAV_DLL_ACT": 2, "COM_DL_LOSS_T": 5.0, "MIS_TAKEOFF_ALT": 5.0,
                                                "RTL_RETURN_ALT": 8.0}))
    try:
        beat = lambda now: sim.bus.publish(GcsHeartbeat(timestamp_us=now))  # noqa: E731
        sim.runner.edge = lambda now: beat(now) if now % 1_000_000 < 10_000 else None
        _hover_at(sim, 12.0, 5.0)
        sim.runner.edge = None  # the ground station goes quiet
        path = _track(sim, 90.0, stop=lambda: _disarmed(sim))
        assert _disarmed(sim)
        assert float(np.linalg.norm(path[-1, :2])) < 0.5
    finally:
        sim.close()


def test_geofence_breach_triggers_gf_action_return():
    sim = Simulation(SimOptions(seed=5, params={"GF_MAX_HOR_DIST": 10.0, "GF_ACTION": 3, "MIS_TAKEOFF_ALT": 5.0,
                                                "RTL_RETURN_ALT": 8.0}))
    try:
        _ready(sim)
        sim.command(ARM, 1.0)
        sim.run_for(0.1)
        sim.command(TAKEOFF)
        assert sim.run_until(lambda: abs(sim.bus.latest(GroundTruth).p_N[2] + 5.0) < 0.3, 30)
        lat, lon, _ = sim.projection.to_geo(20.0, 0.0, 0.0)
        sim.command(REPOSITION, -1.0, 1.0, math.nan, math.nan, lat, lon, sim.projection.ref_alt_m + 5.0)
        path = _track(sim, 90.0, stop=lambda: _disarmed(sim))
        assert path[:, 0].max() < 19.0  # the breach at 10 m stopped it short of its 20 m goal
        assert _disarmed(sim) and float(np.linalg.norm(path[-1, :2])) < 0.5
    finally:
        sim.close()


def test_critical_battery_lands_where_it_is():
    from sitl.battery import Battery
    sim = Simulation(SimOptions(seed=6, params={"COM_LOW_BAT_ACT": 2, "COM_ARM_BAT_MIN": 0.0,
                                                "MIS_TAKEOFF_ALT": 4.0}))
    try:
        sim.runner.battery = sim.battery = Battery(capacity_mah=10000.0, initial_remaining=0.085)
        _hover_at(sim, 6.0, 4.0)
        path = _track(sim, 60.0, stop=lambda: _disarmed(sim))
        assert _disarmed(sim)
        assert abs(path[-1, 0] - 6.0) < 1.0  # landed below where it was, not at home
    finally:
        sim.close()
