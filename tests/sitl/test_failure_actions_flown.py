"""COM_ACT_FAIL_ACT flown in SITL: a rotor lost completely at cruise speed (3 m/s) on a short
low mission, detected by the stack (the injection changes the plant only), and each motor-failure
action taken and completed: 0 warns and the mission flies on to its landing, 1 holds, 2 lands
where it brakes to, 3 returns at the current altitude and lands at home. Every flight keeps
tilt <= 20 deg and body rate <= 200 deg/s on ground truth, and the ground station hears what
happened (the StatusText topic the MAVLink endpoint sends as STATUSTEXT)."""
import math

import numpy as np
import pytest

from flightstack import mav_enums as mav
from flightstack.lib.rotation import tilt_rad
from flightstack.topics import GroundTruth, NavState, ReferenceTrajectory, StatusText, VehicleStatus
from sitl.scenarios.plan import _item
from sitl.sim import SimOptions, Simulation

ALT_M, GOAL_N_M = 3.0, 14.0


class _Flight:
    def __init__(self, action: int, rotor: int, seed: int):
        self.sim = Simulation(SimOptions(seed=seed, params={
            "SYS_FAILURE_EN": 1, "MIS_TAKEOFF_ALT": ALT_M, "COM_ACT_FAIL_ACT": action, "COM_FAIL_ACT_T": 1.0}))
        self.texts: list[str] = []
        self.sim.bus.taps.append(lambda m: self.texts.append(m.text) if isinstance(m, StatusText) else None)
        self.rotor = rotor
        self.truth: list[GroundTruth] = []
        self.nav: list[int] = []
        self.ref_xy: list[np.ndarray] = []  # the navigator's reference now (where it aims)

    def status(self) -> VehicleStatus:
        return self.sim.bus.latest(VehicleStatus)

    def fly_to_fault(self) -> np.ndarray:
        sim = self.sim
        assert sim.run_until(lambda: (s := self.status()) is not None and s.prearm_ok, 40)
        proj = sim.projection
        sim.upload((_item(0, mav.NAV_TAKEOFF, proj, np.array([0.0, 0.0, -ALT_M]), ALT_M),
                    _item(1, mav.NAV_WAYPOINT, proj, np.array([GOAL_N_M, 0.0, -ALT_M]), ALT_M, param2=0.5),
                    _item(2, mav.NAV_LAND, proj, np.array([GOAL_N_M, 0.0, 0.0]), 0.0)))
        sim.run_for(0.1)
        sim.command(mav.DO_SET_MODE, mav.MODE_FLAG_CUSTOM_MODE_ENABLED, mav.MAIN_AUTO, mav.SUB_AUTO_MISSION)
        sim.run_for(0.1)
        sim.command(mav.COMPONENT_ARM_DISARM, 1.0)
        gt = lambda: sim.bus.latest(GroundTruth)  # noqa: E731
        assert sim.run_until(lambda: gt() is not None and np.linalg.norm(gt().v_N[:2]) > 3.0, 40)
        sim.command(mav.INJECT_FAILURE, mav.FAILURE_UNIT_SYSTEM_MOTOR, mav.FAILURE_TYPE_OFF, float(self.rotor))
        return gt().p_N.copy()

    def fly(self, seconds: float, until_disarmed: bool) -> None:
        sim = self.sim
        end = sim.now_us + int(seconds * 1e6)
        while sim.now_us < end:
            sim.run_for(0.05)
            self.truth.append(sim.bus.latest(GroundTruth))
            if int(self.status().arming_state) == 1:  # disarmed: back in the user's mode
                if until_disarmed:
                    break
                continue
            self.nav.append(int(self.status().nav_state))
            self.ref_xy.append(np.array(sim.bus.latest(ReferenceTrajectory).p_N[0, :2]))

    def check_attitude(self) -> None:
        airborne = [g for g in self.truth if not g.in_contact]
        tilt = max(math.degrees(tilt_rad(g.q_NB)) for g in airborne)
        rate = max(math.degrees(float(np.linalg.norm(g.w_B))) for g in airborne)
        assert tilt <= 20.0 and rate <= 200.0, (tilt, rate)
        print(f"\nrotor {self.rotor}: tilt {tilt:.1f} deg, body rate {rate:.0f} deg/s", end="")

    def heard(self, *fragments: str) -> None:
        for f in fragments:
            assert any(f in t for t in self.texts), (f, self.texts)

    def close(self) -> None:
        self.sim.close()


@pytest.fixture
def flight(request):
    action, rotor, seed = request.param
    f = _Flight(action, rotor, seed)
    yield f
    f.close()


def _touchdown_within_1m_of_its_aim(flight, p_fault):
    """The reference at the first ground contact; asserts the touchdown is within 1 m of it."""
    touch = next(i for i, g in enumerate(flight.truth) if g.in_contact)
    aim = flight.ref_xy[touch]
    err = float(np.linalg.norm(flight.truth[touch].p_N[:2] - aim))
    print(f", touched down {err:.2f} m from its aim, {np.linalg.norm(aim - p_fault[:2]):.2f} m past the loss")
    assert err <= 1.0
    return aim


@pytest.mark.parametrize("flight", [(0, 2, 1)], indirect=True)
def test_warn_keeps_flying_the_mission_to_its_landing(flight):
    flight.fly_to_fault()
    flight.fly(40.0, until_disarmed=True)
    assert int(flight.status().arming_state) == 1, "did not land and disarm"
    assert set(flight.nav) == {NavState.AUTO_MISSION}  # a warning, no mode change
    flight.check_attitude()
    err = float(np.linalg.norm(flight.truth[-1].p_N[:2] - [GOAL_N_M, 0.0]))
    print(f", landed {err:.2f} m from the mission's goal")
    assert err <= 1.0
    flight.heard("Warning: motor failure detected", f"Motor {flight.rotor} failure detected", "Envelope: thrust margin")


@pytest.mark.parametrize("flight", [(1, 4, 1)], indirect=True)
def test_hold_stops_and_stays(flight):
    p_fault = flight.fly_to_fault()
    flight.fly(10.0, until_disarmed=False)
    assert int(flight.status().arming_state) == 2  # still flying
    assert set(flight.nav[2:]) == {NavState.AUTO_LOITER}  # from the detection (within 0.1 s) on
    flight.check_attitude()
    p = np.array([g.p_N for g in flight.truth])
    speed = np.array([np.linalg.norm(g.v_N) for g in flight.truth])
    rest = int(np.argmax(speed < 0.3))  # first at rest after the brake
    assert speed[rest] < 0.3 and rest < len(p) - 60, "never came to rest with 3 s of holding left"
    assert float(np.linalg.norm(p[rest, :2] - p_fault[:2])) < 7.0  # braked from 3 m/s
    held = p[rest]
    drift = float(np.linalg.norm(p[rest:] - held, axis=1).max())
    print(f", came to rest {np.linalg.norm(held[:2] - p_fault[:2]):.2f} m on, then within {drift:.2f} m of it")
    assert drift <= 1.0
    flight.heard("Failsafe: motor failure detected, Hold", f"Motor {flight.rotor} failure detected")


@pytest.mark.parametrize("flight", [(2, 4, 1)], indirect=True)
def test_land_touches_down_where_it_aims(flight):
    p_fault = flight.fly_to_fault()
    flight.fly(40.0, until_disarmed=True)
    assert int(flight.status().arming_state) == 1, "did not land and disarm"
    nav = flight.nav
    assert NavState.AUTO_LAND in nav and nav[-1] == NavState.AUTO_LAND
    assert NavState.AUTO_LOITER in nav[:nav.index(NavState.AUTO_LAND)]  # COM_FAIL_ACT_T's hold first
    flight.check_attitude()
    aim = _touchdown_within_1m_of_its_aim(flight, p_fault)
    assert float(np.linalg.norm(aim - p_fault[:2])) < 7.0  # where it braked to, not the mission's goal
    flight.heard("Failsafe: motor failure detected, Land", f"Motor {flight.rotor} failure detected")


@pytest.mark.parametrize("flight", [(3, 2, 1)], indirect=True)
def test_return_lands_home(flight):
    p_fault = flight.fly_to_fault()
    flight.fly(40.0, until_disarmed=True)
    assert int(flight.status().arming_state) == 1, "did not land and disarm"
    assert NavState.AUTO_RTL in flight.nav and flight.nav[-1] == NavState.AUTO_RTL
    flight.check_attitude()
    assert min(g.p_N[2] for g in flight.truth) > p_fault[2] - 0.5  # no climb on one rotor's margin
    err = float(np.linalg.norm(flight.truth[-1].p_N[:2]))
    print(f", landed {err:.2f} m from home")
    assert err <= 1.0  # home
    flight.heard("Failsafe: motor failure detected, Return", f"Motor {flight.rotor} failure detected")


@pytest.mark.parametrize("flight", [(2, 1, 1), (2, 3, 1)], indirect=True, ids=["rotor1", "rotor3"])
def test_front_rotor_loss_stays_inside_the_tilt_bound(flight):
    # A front rotor lost at 3 m/s pitches the body into the braking direction; without the
    # NMPC's fault-tolerant tilt bound (M4_NMPC_TILT_MAX) this reached 20-22 deg.
    p_fault = flight.fly_to_fault()
    flight.fly(40.0, until_disarmed=True)
    assert int(flight.status().arming_state) == 1, "did not land and disarm"
    assert flight.nav[-1] == NavState.AUTO_LAND
    flight.check_attitude()
    _touchdown_within_1m_of_its_aim(flight, p_fault)
