"""Closed-loop failsafe and manual/offboard timelines: commander + navigator + kinematic vehicle."""
import numpy as np

from nav_harness import Sim, item_at, square_mission
from flightstack import mav_enums as mav
from flightstack.topics import FailsafeAction, ManualControl, NavState, OffboardSetpoint


def _mission_flight(sim, items, until_reached):
    sim.upload(items)
    sim.set_mode(4, 4)
    assert sim.arm() == mav.RESULT_ACCEPTED, sim.texts
    assert sim.run(60, until=lambda s: until_reached in s.reached)


def test_datalink_loss_returns_and_lands():
    sim = Sim({"NAV_DLL_ACT": 2, "COM_DL_LOSS_T": 3.0, "COM_FAIL_ACT_T": 1.0, "RTL_RETURN_ALT": 12.0}, gcs=True)
    _mission_flight(sim, square_mission(side=15.0), 1)
    sim.gcs = False
    assert sim.run(10, until=lambda s: s.status.nav_state == NavState.AUTO_RTL)
    assert sim.run(90, until=lambda s: not s.armed)
    assert np.linalg.norm(sim.vehicle.p[:2]) < 0.5 and sim.vehicle.p[2] == 0.0


def test_geofence_breach_holds_with_gf_action_2():
    sim = Sim({"GF_MAX_HOR_DIST": 12.0})
    items = (item_at(0, 0, 0, 5, mav.NAV_TAKEOFF), item_at(1, 30, 0, 5))
    _mission_flight(sim, items, 0)
    assert sim.run(30, until=lambda s: s.status.failsafe_action == FailsafeAction.HOLD)
    assert sim.status.nav_state == NavState.AUTO_LOITER
    sim.run(5)
    assert 11.9 < sim.vehicle.p[0] < 12.0 + 7.5  # braked (5 m/s, jerk-limited) past the fence, holds
    assert np.linalg.norm(sim.vehicle.v) < 0.05


def test_critical_battery_lands_and_disarms():
    sim = Sim({"COM_LOW_BAT_ACT": 2, "COM_FAIL_ACT_T": 1.0})
    _mission_flight(sim, square_mission(), 1)
    sim.battery = 0.06
    assert sim.run(5, until=lambda s: s.status.nav_state == NavState.AUTO_LAND)
    x_land = sim.vehicle.p.copy()
    assert sim.run(60, until=lambda s: not s.armed)
    assert np.linalg.norm(sim.vehicle.p[:2] - x_land[:2]) < 3.0  # landed where it was (after braking)
    assert sim.vehicle.p[2] == 0.0


def test_posctl_from_manual_control():
    sim = Sim()
    sim.arm()
    sim.command(mav.NAV_TAKEOFF)
    sim.run(10, until=lambda s: s.status.nav_state == NavState.AUTO_LOITER)

    def stick(x=0.0, y=0.0, z=0.5, r=0.0):
        sim.bus.publish(ManualControl(sim.now_us, x, y, z, r))
    stick()
    assert sim.set_mode(3) == mav.RESULT_ACCEPTED
    speeds = []
    for _ in range(300):  # full forward stick for 3 s (yaw 0: north)
        stick(x=1.0)
        sim.run(0.01)
        speeds.append(sim.vehicle.v[0])
    assert max(speeds) > 8.0  # heading for MPC_VEL_MANUAL = 10 m/s at MPC_ACC_HOR_MAX
    for _ in range(500):  # centred: brake and hold
        stick()
        sim.run(0.01)
    assert np.linalg.norm(sim.vehicle.v) < 0.1
    for _ in range(100):  # throttle up climbs
        stick(z=1.0)
        sim.run(0.01)
    assert sim.vehicle.v[2] < -1.0
    sim.run(1.0)  # sticks stop arriving: manual-control loss -> NAV_RCL_ACT 2, Return after the hold
    assert sim.status.failsafe and sim.status.nav_state == NavState.AUTO_LOITER
    sim.run(5.0)
    assert sim.status.nav_state == NavState.AUTO_RTL


def test_offboard_position_setpoints_and_loss():
    sim = Sim({"COM_OF_LOSS_T": 0.5})
    sim.arm()
    sim.command(mav.NAV_TAKEOFF)
    sim.run(10, until=lambda s: s.status.nav_state == NavState.AUTO_LOITER)
    target = np.array([5.0, 3.0, -4.0])
    for _ in range(15):  # 1.5 s of setpoints at 10 Hz before the switch
        sim.bus.publish(OffboardSetpoint(sim.now_us, p_N=target))
        sim.run(0.1)
    assert sim.set_mode(6) == mav.RESULT_ACCEPTED
    for _ in range(80):
        sim.bus.publish(OffboardSetpoint(sim.now_us, p_N=target))
        sim.run(0.1)
    assert np.allclose(sim.vehicle.p, target, atol=0.05)
    assert sim.run(2.0, until=lambda s: s.status.nav_state != NavState.OFFBOARD)
    assert sim.status.nav_state == NavState.AUTO_LOITER and sim.status.failsafe  # COM_OBL_RC_ACT 0: Hold


def test_geofence_hold_stops_a_reposition_in_hold():
    sim = Sim({"GF_MAX_HOR_DIST": 15.0})
    sim.arm()
    sim.command(mav.NAV_TAKEOFF)
    sim.run(10, until=lambda s: s.status.nav_state == NavState.AUTO_LOITER)
    from nav_harness import ORIGIN
    lat, lon, _ = ORIGIN.to_geo(40.0, 0.0, 0.0)
    assert sim.command(mav.DO_REPOSITION, param2=1.0, param5=lat, param6=lon) == mav.RESULT_ACCEPTED
    assert sim.run(20, until=lambda s: s.status.failsafe)
    sim.run(6)
    assert sim.vehicle.p[0] < 15.0 + 7.5 and sim.vehicle.speed < 0.05  # stopped, not at 40 m
