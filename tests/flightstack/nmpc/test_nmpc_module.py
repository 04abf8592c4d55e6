"""NmpcModule on a real Bus, Scheduler and ParamStore: topics in, NmpcPlan out (the mixer
is the one writer of JointCommand)."""
import numpy as np
import pytest

from flightstack.bus import Bus
from flightstack.lib.rotation import euler_to_quat
from flightstack.model.m4 import NOMINAL
from flightstack.modules.nmpc.config import nmpc_config
from flightstack.modules.nmpc.module import NmpcModule
from flightstack.params import ParamError, ParamStore
from flightstack.scheduler import Scheduler
from flightstack.topics import (ArmingState, FailureDetectorStatus, JointCommand, NmpcPlan, ReferenceTrajectory,
                                VehicleState, VehicleStatus)


def vstate(t_us, roll=0.0, p=(0.0, 0.0, -5.0)):
    return VehicleState(t_us, t_us, np.array(p, float), np.zeros(3), euler_to_quat(roll, 0.0, 0.0), np.zeros(3))


@pytest.fixture(scope="module")
def setup():
    params = ParamStore.default()
    bus = Bus()
    mod = NmpcModule(bus, params, NOMINAL)
    return bus, params, mod


def test_armed_hover_plan_and_no_second_joint_command_writer(setup):
    bus, params, mod = setup
    plans, joints = bus.subscribe(NmpcPlan), bus.subscribe(JointCommand)
    bus.publish(VehicleStatus(0, arming_state=ArmingState.ARMED))
    bus.publish(ReferenceTrajectory(0, np.array([0]), np.array([[0.0, 0.0, -5.0]]), np.zeros((1, 3)), np.zeros(1)))
    sched = Scheduler()
    sched.add(mod)
    for t in range(0, 100_001, 1000):
        bus.publish(vstate(t, roll=0.1 if t == 0 else 0.0))
        sched.run_until(t)
    out = list(plans.drain())
    assert len(out) == 11  # 100 Hz over 0.1 s
    last = out[-1]
    assert last.status in (0, 1) and last.T.shape == (4,)
    assert last.T.sum() == pytest.approx(NOMINAL.weight_N, rel=0.05)  # hovering
    assert last.t_us.shape == (21,) and last.w_B.shape == (21, 3) and last.T_plan.shape == (20, 4)
    assert len(joints) == 0  # the mixer clamps and publishes the plan's joint accelerations


def test_disarmed_is_zero(setup):
    bus, params, mod = setup
    bus.publish(VehicleStatus(200_000, arming_state=ArmingState.DISARMED))
    bus.publish(vstate(200_000))
    mod.update(200_000)
    p = bus.latest(NmpcPlan)
    assert np.all(p.T == 0) and np.all(p.phi_acc == 0) and np.all(p.psi_acc == 0)


def test_failure_detector_effectiveness_reaches_the_plan(setup):
    bus, params, mod = setup
    bus.publish(VehicleStatus(300_000, arming_state=ArmingState.ARMED))
    bus.publish(FailureDetectorStatus(300_000, effectiveness=np.array([1.0, 1.0, 0.5, 0.0])))
    for t in (300_000, 310_000):
        bus.publish(vstate(t))
        mod.update(t)
    p = bus.latest(NmpcPlan)
    # the plan is the thrust each rotor must deliver, inside what the estimate leaves it
    assert p.T[3] == 0.0 and p.T[2] <= 0.5 * NOMINAL.limits.thrust_max_N + 1e-9
    # with M4_NMPC_FAULT = 0 (the thesis: no fault information) the estimate is ignored
    params.set("M4_NMPC_FAULT", 0, persist=False)
    bus.publish(vstate(320_000))
    mod.update(320_000)
    p = bus.latest(NmpcPlan)
    assert mod.controller.cfg.fault_info == "none" and p.T[3] > 1.0  # a 'dead' rotor planned as healthy
    params.set("M4_NMPC_FAULT", 1, persist=False)


def test_params_shape_the_controller(setup):
    bus, params, mod = setup
    params.set("M4_NMPC_W_ATT", 2.0, persist=False)
    params.set("M4_ARTICULATION", 0, persist=False)
    mod.update_params()
    cfg = mod.controller.cfg
    assert cfg.articulation == "sagittal" and cfg.weights.yaw == 0.0  # yaw free
    assert cfg.weights.roll_pitch == pytest.approx(2.0 * nmpc_config(ParamStore.default()).weights.roll_pitch)
    bus.publish(vstate(400_000))
    mod.update(400_000)
    p = bus.latest(NmpcPlan)
    assert np.all(p.psi_acc == 0.0) and p.status in (0, 1)
    with pytest.raises(ParamError):
        params.set("M4_NMPC_N", 0)
    params.set("M4_ARTICULATION", 1, persist=False)
    params.set("M4_NMPC_W_ATT", 1.0, persist=False)


def test_no_state_or_bad_state_flags_and_holds(setup):
    bus, params, mod = setup
    mod.update_params()
    bus.publish(VehicleStatus(500_000, arming_state=ArmingState.ARMED))
    bus.publish(vstate(500_000))
    mod.update(500_000)
    good = bus.latest(NmpcPlan)
    bad = vstate(510_000)
    bad.q_NB[0] = np.nan
    bus.publish(bad)
    mod.update(510_000)
    p = bus.latest(NmpcPlan)
    assert p.status == 3 and np.allclose(p.T, good.T_plan[0])


def test_tilt_and_rate_bounds_reach_the_fault_tolerant_plan_only():
    from flightstack.lib.nmpc.ocp import Ocp
    params = ParamStore.default()
    params.set("M4_NMPC_TILT_MAX", 12.0, persist=False)
    params.set("M4_NMPC_RATE_MAX", 150.0, persist=False)
    ocp = Ocp(NOMINAL, nmpc_config(params))
    L = ocp.L
    bound = dict(zip(ocp.idxbx.tolist(), ocp.uc[:len(ocp.idxbx)].tolist()))
    assert bound[L.eul.start] == pytest.approx(np.radians(12.0)) == bound[L.eul.start + 1]
    assert all(bound[i] == pytest.approx(np.radians(150.0)) for i in range(L.w.start, L.w.stop))
    assert np.all(ocp.lc[:len(ocp.idxbx)] <= -0.0)  # symmetric or joint lower stops
    params.set("M4_ARTICULATION", 0, persist=False)  # sagittal-only: the yaw rate stays free
    sag = Ocp(NOMINAL, nmpc_config(params))
    assert [i for i in sag.idxbx if sag.L.w.start <= i < sag.L.w.stop] == [sag.L.w.start, sag.L.w.start + 1]
    params.set("M4_ARTICULATION", 1, persist=False)
    params.set("M4_CONFIG", 1, persist=False)  # agile: the profile's own limits, no rate bound
    agile = Ocp(NOMINAL, nmpc_config(params))
    assert agile.nc == ocp.nc - 3 and agile.uc[0] == pytest.approx(np.pi / 2)
    with pytest.raises(ParamError):
        params.set("M4_NMPC_TILT_MAX", 1.0)


def test_a_flagged_rotor_bounds_the_plans_tilt_until_it_clears():
    """M4_NMPC_TILT_FLT applies while FailureDetectorStatus flags a rotor, in the agile profile
    (which banks freely otherwise), and is lifted when the flag clears."""
    import math
    from flightstack.model.m4 import AGILE
    params = ParamStore.default()
    params.set("M4_CONFIG", 1)  # agile
    bus = Bus()
    mod = NmpcModule(bus, params, NOMINAL.with_limits(AGILE))
    own = mod.controller.cfg.limits.tilt_max_rad
    assert own > math.radians(60.0)
    bus.publish(VehicleStatus(0, arming_state=ArmingState.ARMED))
    bus.publish(ReferenceTrajectory(0, np.array([0]), np.array([[0.0, 0.0, -5.0]]), np.zeros((1, 3)), np.zeros(1)))
    for t_us, mask, want in ((0, 0, own), (10_000, 0b1000, math.radians(25.0)), (20_000, 0, own)):
        bus.publish(FailureDetectorStatus(t_us, effectiveness=np.array([1.0, 1.0, 1.0, 0.0 if mask else 1.0]),
                                          motor_failure_mask=mask))
        bus.publish(vstate(t_us))
        mod.update(t_us)
        assert mod.controller.tilt_max_rad == pytest.approx(want)
        assert mod.controller.solver.qp.uc[:, 1] == pytest.approx(want)  # pitch, every node


def test_the_detectors_wind_reaches_the_roms_drag_once_learnt():
    """M4_NMPC_DRAG and M4_NMPC_WIND: the Wind topic becomes the ROM's wind parameter (one
    parameter vector for the horizon); a wind of unknown variance (not learnt) or M4_NMPC_WIND 0 leaves still air."""
    from flightstack.topics import Wind
    params = ParamStore.default()
    params.set("M4_NMPC_DRAG", 1)
    bus = Bus()
    mod = NmpcModule(bus, params, NOMINAL)
    seen = []
    solve = mod.controller.solver.solve

    def spy(x0, Xref, Uref, Qw, lbu, ubu, P, elapsed):
        seen.append(np.array(P[10:12]))
        return solve(x0, Xref, Uref, Qw, lbu, ubu, P, elapsed)
    mod.controller.solver.solve = spy
    bus.publish(VehicleStatus(0, arming_state=ArmingState.ARMED))
    bus.publish(ReferenceTrajectory(0, np.array([0]), np.array([[0.0, 0.0, -5.0]]), np.zeros((1, 3)), np.zeros(1)))
    cases = [(Wind(0, 0), 0, (0.0, 0.0)), (Wind(10_000, 0, 4.0, -1.5, 0.3, 0.3), 1, (4.0, -1.5)),
             (Wind(20_000, 0, 4.0, -1.5, 0.3, 0.3), 0, (0.0, 0.0))]
    for w, en, want in cases:
        params.set("M4_NMPC_WIND", en)
        bus.publish(w)
        bus.publish(vstate(w.timestamp_us))
        mod.update(w.timestamp_us)
        assert np.all(seen[-1] == want)
