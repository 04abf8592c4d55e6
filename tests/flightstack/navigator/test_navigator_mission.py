"""Navigator timelines on a kinematic vehicle: missions, RTL, DO_JUMP, takeoff, hold."""
import math

import numpy as np
import pytest

from nav_harness import ORIGIN, Sim, do_item, item_at, ned, square_mission, wp_ned
from flightstack import mav_enums as mav
from flightstack.topics import (HomePosition, MissionItem, MissionResult, NavigatorStatus, NavState,
                                ReferenceTrajectory, SetpointType)


def fly(sim, items, seconds=120.0, until=None):
    sim.upload(items)
    assert sim.set_mode(4, 4) == mav.RESULT_ACCEPTED
    assert sim.arm() == mav.RESULT_ACCEPTED
    ok = sim.run(seconds, until=until or (lambda s: not s.armed))
    sim.run(0.1)  # let the navigator see the last step
    return ok


def test_square_mission_reaches_every_item_in_order_and_completes():
    sim = Sim()
    items = square_mission() + (do_item(5, mav.NAV_RETURN_TO_LAUNCH),)
    sim.params.set("RTL_RETURN_ALT", 12.0)
    assert fly(sim, items)
    assert sim.reached == [0, 1, 2, 3, 4, 5]
    assert sim.states == [mav.MISSION_STATE_NOT_STARTED, mav.MISSION_STATE_ACTIVE, mav.MISSION_STATE_COMPLETE,
                          mav.MISSION_STATE_NOT_STARTED]
    for it in items[1:5]:  # corners pass 0.4 x NAV_ACC_RAD (2 m) from the waypoint
        assert sim.min_distance_to(wp_ned(it)) <= 0.8 + 0.05
    assert np.linalg.norm(sim.vehicle.p[:2]) < 0.2  # RTL landed at home
    assert "Disarmed by landing" in sim.texts
    last = sim.bus.latest(MissionResult)
    assert last.seq_total == 6 and last.seq_current == 0 and last.seq_reached == -1  # reset at disarm


def test_acceptance_radius_param2_and_hold_time():
    sim = Sim()
    items = (item_at(0, 0, 0, 5, mav.NAV_TAKEOFF), item_at(1, 8, 0, 5, param1=3.0, param2=0.5),
             item_at(2, 8, 8, 5, param2=0.5), item_at(3, 0, 8, 5))
    fly(sim, items, 60, until=lambda s: 3 in s.reached)
    t_reach = dict(zip(sim.reached, sim.reached_at))
    assert sim.min_distance_to(wp_ned(items[1])) < 0.5  # a stop: flown to, not cut
    assert sim.min_distance_to(wp_ned(items[2])) <= 0.2 + 0.05  # corner margin 0.4 x 0.5 m
    i1 = [k for k, p in enumerate(sim.track) if np.linalg.norm(p - wp_ned(items[1])) <= 0.5][0]
    t_arrive = (i1 + 1) * 10_000  # track[i] is sampled at (i + 1) * 10 ms
    assert 3.0 - 0.5 <= (t_reach[1] - t_arrive) * 1e-6 <= 3.0 + 1.0


def test_do_jump_repeats_then_continues():
    sim = Sim()
    items = (item_at(0, 0, 0, 5, mav.NAV_TAKEOFF), item_at(1, 6, 0, 5, param1=0.5), item_at(2, 0, 0, 5, param1=0.5),
             do_item(3, mav.DO_JUMP, param1=1, param2=2), item_at(4, 0, 0, 0, mav.NAV_LAND))
    assert fly(sim, items, 90)
    assert sim.reached == [0, 1, 2, 1, 2, 1, 2, 4]
    assert sim.states[-2:] == [mav.MISSION_STATE_COMPLETE, mav.MISSION_STATE_NOT_STARTED]  # reset at disarm


def test_mission_on_the_ground_without_takeoff_climbs_first():
    sim = Sim({"MIS_TAKEOFF_ALT": 4.0})
    items = (item_at(0, 10, 0, 3), item_at(1, 10, 10, 3))
    fly(sim, items, 60, until=lambda s: 1 in s.reached)
    track = np.array(sim.track)
    first_move = np.argmax(np.hypot(track[:, 0], track[:, 1]) > 0.3)
    assert -track[first_move, 2] >= 4.0 - 0.8  # climbed to max(MIS_TAKEOFF_ALT, 3 m) (NAV_MC_ALT_RAD) first
    assert sim.reached[:2] == [0, 1]


def test_do_change_speed_sets_the_leg_speed():
    sim = Sim()
    items = (item_at(0, 0, 0, 5, mav.NAV_TAKEOFF), do_item(1, mav.DO_CHANGE_SPEED, param1=1, param2=2.0),
             item_at(2, 30, 0, 5))
    speeds = []
    fly(sim, items, 60, until=lambda s: speeds.append(s.vehicle.speed) or 2 in s.reached)
    assert 1.9 < max(speeds[len(speeds) // 3:]) < 2.2
    assert sim.reached == [0, 1, 2]


def test_takeoff_command_nan_altitude_climbs_to_mis_takeoff_alt_then_holds():
    sim = Sim({"MIS_TAKEOFF_ALT": 6.0})
    assert sim.arm() == mav.RESULT_ACCEPTED
    assert sim.command(mav.NAV_TAKEOFF) == mav.RESULT_ACCEPTED
    assert sim.run(20, until=lambda s: s.status.nav_state == NavState.AUTO_LOITER)
    assert abs(-sim.vehicle.p[2] - 6.0) < 0.8
    sim.run(3)
    assert abs(-sim.vehicle.p[2] - 6.0) < 0.1  # holds the takeoff altitude


def test_rtl_climbs_returns_descends_and_lands_at_home():
    sim = Sim({"RTL_RETURN_ALT": 15.0, "RTL_DESCEND_ALT": 8.0, "RTL_LAND_DELAY": 1.0, "RTL_CONE_ANG": 0.0})
    items = (item_at(0, 0, 0, 5, mav.NAV_TAKEOFF), item_at(1, 25, 0, 5))
    fly(sim, items, 60, until=lambda s: 1 in s.reached)
    sim.run(1)
    assert sim.command(mav.NAV_RETURN_TO_LAUNCH) == mav.RESULT_ACCEPTED
    phases = []

    def watch(s):
        ns = s.bus.latest(NavigatorStatus)
        if not phases or phases[-1] != ns.setpoint_type:
            phases.append(ns.setpoint_type)
        return not s.armed
    assert sim.run(120, until=watch)
    track = np.array(sim.track)
    assert -track[:, 2].min() == pytest.approx(15.0, abs=0.3)  # climbed to RTL_RETURN_ALT
    high = track[-track[:, 2] > 14.0]
    assert high[:, 0].max() > 24.0 and high[:, 0].min() < 1.0  # flew home at altitude
    assert np.linalg.norm(sim.vehicle.p[:2]) < 0.5 and sim.vehicle.p[2] == 0.0
    assert SetpointType.LAND in phases and phases.index(SetpointType.LAND) > phases.index(SetpointType.LOITER)


def test_rtl_cone_lowers_the_return_altitude_near_home():
    sim = Sim({"RTL_RETURN_ALT": 60.0, "RTL_DESCEND_ALT": 8.0, "RTL_CONE_ANG": 45.0})
    items = (item_at(0, 0, 0, 5, mav.NAV_TAKEOFF), item_at(1, 6, 0, 5))
    fly(sim, items, 40, until=lambda s: 1 in s.reached)
    sim.command(mav.NAV_RETURN_TO_LAUNCH)
    assert sim.run(90, until=lambda s: not s.armed)
    assert -np.array(sim.track)[:, 2].min() == pytest.approx(8.0, abs=0.3)  # max(6 m cone, descend alt)


def test_reposition_in_hold_flies_to_the_target():
    sim = Sim()
    sim.arm()
    sim.command(mav.NAV_TAKEOFF)
    sim.run(10, until=lambda s: s.status.nav_state == NavState.AUTO_LOITER)
    lat, lon, _ = ORIGIN.to_geo(12.0, -5.0, 0.0)
    assert sim.command(mav.DO_REPOSITION, param1=-1.0, param2=1.0, param4=math.radians(90),
                       param5=lat, param6=lon, param7=ORIGIN.ref_alt_m + 7.0) == mav.RESULT_ACCEPTED
    sim.run(20)
    assert np.allclose(sim.vehicle.p, ned(12.0, -5.0, 7.0), atol=0.1)
    ref = sim.bus.latest(ReferenceTrajectory)
    assert ref.yaw_rad[-1] == pytest.approx(math.radians(90), abs=1e-3)


def test_change_speed_holds_for_repositions_as_px4():
    """DO_CHANGE_SPEED before a reposition without a speed of its own (MAVSDK set_current_speed
    then goto_location) sets its speed; one during the reposition changes it on the way."""
    sim = Sim()
    sim.arm()
    sim.command(mav.NAV_TAKEOFF)
    sim.run(10, until=lambda s: s.status.nav_state == NavState.AUTO_LOITER)
    assert sim.command(mav.DO_CHANGE_SPEED, param1=1.0, param2=1.5, param3=-1.0) == mav.RESULT_ACCEPTED
    lat, lon, _ = ORIGIN.to_geo(20.0, 0.0, 0.0)
    sim.command(mav.DO_REPOSITION, param2=1.0, param5=lat, param6=lon, param7=math.nan)
    top = 0.0
    for _ in range(40):
        sim.run(0.1)
        top = max(top, sim.vehicle.speed)
    assert top == pytest.approx(1.5, abs=0.05)
    assert sim.command(mav.DO_CHANGE_SPEED, param1=1.0, param2=3.0, param3=-1.0) == mav.RESULT_ACCEPTED
    sim.run(3.0)
    assert sim.vehicle.speed == pytest.approx(3.0, abs=0.1)
    assert sim.run(20, until=lambda s: np.allclose(s.vehicle.p[:2], [20.0, 0.0], atol=0.1))


def test_land_mode_descends_and_disarms():
    sim = Sim()
    sim.arm()
    sim.command(mav.NAV_TAKEOFF, param7=ORIGIN.ref_alt_m + 12.0)
    sim.run(20, until=lambda s: s.status.nav_state == NavState.AUTO_LOITER)
    assert -sim.vehicle.p[2] > 11.0
    sim.command(mav.NAV_LAND)
    log = []
    assert sim.run(40, until=lambda s: log.append((-s.vehicle.p[2], s.bus.latest(ReferenceTrajectory).v_N[0, 2]))
                   or not s.armed)
    h, vz = np.array(log).T
    assert vz.max() == pytest.approx(1.5, abs=1e-6)  # MPC_Z_V_AUTO_DN above MPC_LAND_ALT1
    assert np.allclose(vz[(h < 4.5) & (h > 0.5)], 0.7, atol=0.02)  # MPC_LAND_SPEED below MPC_LAND_ALT2
    assert sim.vehicle.p[2] == 0.0


def test_mission_paused_by_hold_resumes_at_the_current_item():
    sim = Sim()
    items = square_mission()
    fly(sim, items, 60, until=lambda s: 1 in s.reached)
    sim.set_mode(4, 3)
    sim.run(2)
    assert sim.states[-1] == mav.MISSION_STATE_PAUSED
    sim.set_mode(4, 4)
    sim.run(60, until=lambda s: 4 in s.reached)
    assert sim.reached == [0, 1, 2, 3, 4]


def test_set_mission_current_jumps_and_reports_it():
    sim = Sim()
    items = square_mission()
    fly(sim, items, 60, until=lambda s: 0 in s.reached)
    assert sim.command(mav.DO_SET_MISSION_CURRENT, param1=3.0) == mav.RESULT_ACCEPTED
    sim.run(0.2)
    assert sim.bus.latest(MissionResult).seq_current == 3
    sim.run(60, until=lambda s: 4 in s.reached)
    assert sim.reached == [0, 3, 4]


def test_reference_trajectory_horizon_and_sampling():
    sim = Sim()
    sim.arm()
    sim.command(mav.NAV_TAKEOFF)
    sim.run(1)
    ref = sim.bus.latest(ReferenceTrajectory)
    dt = np.diff(ref.t_us) * 1e-6
    assert (ref.t_us[-1] - ref.t_us[0]) * 1e-6 >= 1.5 and np.all(dt <= 0.05 + 1e-9)
    assert ref.p_N.shape == (len(ref.t_us), 3) and ref.v_N.shape == ref.p_N.shape
    assert ref.a_N.shape == ref.p_N.shape and np.all(np.isfinite(ref.yaw_rad))
    assert ref.t_us[0] == ref.timestamp_us


def test_disarmed_and_landed_reference_is_idle_below_the_vehicle():
    sim = Sim()
    sim.run(0.5)
    ref = sim.bus.latest(ReferenceTrajectory)
    assert np.all(ref.p_N[:, 2] > sim.vehicle.p[2]) and np.allclose(ref.v_N, 0)
    assert sim.bus.latest(NavigatorStatus).setpoint_type == SetpointType.IDLE


def test_loiter_time_delay_and_set_home_items():
    sim = Sim()
    lat, lon, _ = ORIGIN.to_geo(4.0, 4.0, 0.0)
    items = (item_at(0, 0, 0, 5, mav.NAV_TAKEOFF), item_at(1, 6, 0, 5, mav.NAV_LOITER_TIME, param1=2.0),
             do_item(2, mav.NAV_DELAY, param1=1.5),
             MissionItem(3, mav.FRAME_GLOBAL_INT, mav.DO_SET_HOME, param1=0.0, x=int(lat * 1e7), y=int(lon * 1e7),
                         z=ORIGIN.ref_alt_m),
             item_at(4, 0, 0, 5))
    fly(sim, items, 60, until=lambda s: 4 in s.reached)
    t = dict(zip(sim.reached, sim.reached_at))
    assert sim.reached == [0, 1, 2, 3, 4]
    assert (t[2] - t[1]) * 1e-6 == pytest.approx(1.5, abs=0.1)  # NAV_DELAY
    home = sim.bus.latest(HomePosition)
    assert np.allclose(home.p_N, [4.0, 4.0, 0.0], atol=0.02)  # DO_SET_HOME item -> commander
    i1 = next(k for k, p in enumerate(sim.track) if np.linalg.norm(p - wp_ned(items[1])) <= 2.0)
    assert (t[1] - (i1 + 1) * 10_000) * 1e-6 >= 2.0 - 0.05  # NAV_LOITER_TIME held 2 s


def test_loiter_unlimited_is_never_reached():
    sim = Sim()
    items = (item_at(0, 0, 0, 5, mav.NAV_TAKEOFF), item_at(1, 5, 0, 5, mav.NAV_LOITER_UNLIM), item_at(2, 0, 0, 5))
    fly(sim, items, 25, until=lambda s: False)
    assert sim.reached == [0]
    assert sim.states[-1] == mav.MISSION_STATE_ACTIVE
    assert np.allclose(sim.vehicle.p, wp_ned(items[1]), atol=0.05)


def test_mission_land_item_lands_at_its_position_and_disarms():
    sim = Sim()
    items = (item_at(0, 0, 0, 5, mav.NAV_TAKEOFF), item_at(1, 8, 3, 0, mav.NAV_LAND))
    assert fly(sim, items, 60)
    assert np.allclose(sim.vehicle.p, [8.0, 3.0, 0.0], atol=0.1)
    assert sim.reached == [0, 1]


def test_clearing_the_mission_in_flight_brakes_and_holds():
    sim = Sim()
    fly(sim, (item_at(0, 0, 0, 5, mav.NAV_TAKEOFF), item_at(1, 40, 0, 5)), 30,
        until=lambda s: s.vehicle.speed > 4.5)
    sim.upload(())
    sim.run(6)
    assert sim.vehicle.speed < 0.05 and 5.0 < sim.vehicle.p[0] < 35.0
    assert sim.bus.latest(MissionResult).mission_state == mav.MISSION_STATE_NO_MISSION
