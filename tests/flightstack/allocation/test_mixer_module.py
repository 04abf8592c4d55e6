"""MixerModule timelines on a real bus and parameter store: arming, allocation, bad input,
stopped motors, effectiveness scaling, joint commands, parameters."""
import numpy as np
import pytest

from flightstack.bus import Bus
from flightstack.lib.allocation.mass_properties import mass_properties
from flightstack.model.m4 import AGILE, NOMINAL, effectiveness_matrix
from flightstack.modules.mixer.module import MixerModule
from flightstack.params import ParamError, ParamStore
from flightstack.topics import (ActuatorMotors, ArmingState, ControlAllocatorStatus, FailureDetectorStatus,
                                JointCommand, NavState, NmpcPlan, VehicleState, VehicleStatus)

MD = NOMINAL
HOVER_T = MD.hover_thrust_N


def _state(now, phi=None, psi=None, w=None):
    return VehicleState(now, now, np.zeros(3), np.zeros(3), np.array([1.0, 0, 0, 0]),
                        np.zeros(3) if w is None else np.asarray(w, float),
                        phi=np.zeros(4) if phi is None else np.asarray(phi, float),
                        psi=np.zeros(4) if psi is None else np.asarray(psi, float))


def _plan(now, T=None, w_ref=(0, 0, 0), phi_acc=None, psi_acc=None):
    T = np.full(4, HOVER_T) if T is None else np.asarray(T, float)
    return NmpcPlan(now, now, T, np.zeros(4) if phi_acc is None else np.asarray(phi_acc, float),
                    np.zeros(4) if psi_acc is None else np.asarray(psi_acc, float), 0.05,
                    np.array([now, now + 1_000_000]), np.vstack([w_ref, w_ref]).astype(float))


class Timeline:
    def __init__(self, params=None, model=MD):
        self.bus = Bus()
        self.params = ParamStore.default()
        if params:
            self.params.set_many(params)
        self.mixer = MixerModule(self.bus, self.params, model)
        self.now = 0

    def arm(self, armed=True):
        self.bus.publish(VehicleStatus(self.now, NavState.AUTO_LOITER,
                                       ArmingState.ARMED if armed else ArmingState.DISARMED))

    def tick(self, n=1):
        for _ in range(n):
            self.mixer.update(self.now)
            self.now += 4000
        b = self.bus
        return b.latest(ActuatorMotors), b.latest(ControlAllocatorStatus), b.latest(JointCommand)


def test_disarmed_outputs_the_disarmed_value_and_still_joints():
    tl = Timeline()
    tl.bus.publish(_state(0))
    tl.bus.publish(_plan(0, phi_acc=[10, 10, 10, 10]))
    m, s, j = tl.tick()
    assert np.all(np.isnan(m.control)) and np.all(m.pwm_us == 900) and np.all(m.T == 0)
    np.testing.assert_array_equal(j.phi_acc, 0.0)
    tl.arm(False)
    m, s, j = tl.tick()
    assert np.all(m.pwm_us == 900)


def test_armed_hover_allocates_the_plan():
    tl = Timeline()
    tl.arm()
    m, s, _ = tl.tick()  # armed, no plan yet: idle
    np.testing.assert_array_equal(m.T, 0.0)
    np.testing.assert_array_equal(m.pwm_us, 1000)
    tl.bus.publish(_state(tl.now))
    tl.bus.publish(_plan(tl.now))
    m, s, _ = tl.tick()
    np.testing.assert_allclose(m.T, HOVER_T, atol=1e-9)
    np.testing.assert_allclose(m.control, HOVER_T / 30.0, atol=1e-9)
    np.testing.assert_allclose(m.pwm_us, 1000 + 1000 * HOVER_T / 30.0, atol=0.5 + 1e-9)
    assert s.ok and not s.saturated.any() and s.fallback_count == 0
    np.testing.assert_allclose(s.unallocated_torque_B, 0.0, atol=1e-9)


def test_tilted_posture_demand_is_about_the_centre_of_mass():
    """The NMPC's thrusts at an asymmetric posture give a wrench about the centre of mass;
    with no rate error the mixer reproduces exactly those thrusts."""
    tl = Timeline()
    tl.arm()
    phi, psi = np.array([0.4, 0.1, 0.2, 0.6]), np.array([0.1, 0.3, 0.0, 0.2])
    T = np.array([12.0, 17.0, 15.0, 14.0])
    tl.bus.publish(_state(tl.now, phi, psi))
    tl.bus.publish(_plan(tl.now, T=T))
    m, s, _ = tl.tick()
    np.testing.assert_allclose(m.T, T, atol=1e-7)
    out = tl.mixer.last
    c = mass_properties(MD, phi, psi).com_B
    B = effectiveness_matrix(MD, phi, psi)
    np.testing.assert_allclose(out.wrench_demand[:3], B[:3] @ T - np.cross(c, B[3:] @ T), atol=1e-9)


def test_rate_loop_torque_reaches_the_thrusts():
    tl = Timeline()
    tl.arm()
    tl.bus.publish(_state(tl.now))
    tl.bus.publish(_plan(tl.now, w_ref=(1.0, 0.0, 0.0)))  # roll right wanted, body at rest
    m, s, _ = tl.tick()
    out = tl.mixer.last
    assert out.rate_torque_B[0] > 0
    # Positive roll: left rotors (2, 3) push harder than right ones (1, 4).
    assert m.T[1] > m.T[0] and m.T[2] > m.T[3]
    assert m.T.sum() == pytest.approx(4 * HOVER_T, abs=1e-6)


def test_non_finite_inputs_never_reach_the_motors():
    tl = Timeline()
    tl.arm()
    tl.bus.publish(_state(tl.now))
    tl.bus.publish(_plan(tl.now, w_ref=(0.3, 0, 0)))
    good, _, _ = tl.tick()
    bad_inputs = [
        (_state(tl.now, phi=[0, np.nan, 0, 0]), _plan(tl.now)),
        (_state(tl.now, w=[np.inf, 0, 0]), _plan(tl.now)),
        (_state(tl.now), _plan(tl.now, T=[np.nan, 1, 1, 1])),
        (_state(tl.now), _plan(tl.now, w_ref=(np.nan, 0, 0))),
    ]
    for k, (st, plan) in enumerate(bad_inputs, start=1):
        tl.bus.publish(st)
        tl.bus.publish(plan)
        m, s, j = tl.tick()
        np.testing.assert_array_equal(m.T, good.T)  # held
        assert np.all(np.isfinite(m.control)) and np.all(np.isfinite(m.T))
        assert not s.ok and s.rejected_count == k
    tl.bus.publish(_state(tl.now))
    tl.bus.publish(_plan(tl.now))
    m, s, _ = tl.tick()
    assert s.ok and s.rejected_count == 4


def test_joint_accelerations_are_clamped_and_cleaned():
    tl = Timeline()
    tl.arm()
    tl.bus.publish(_state(tl.now))
    tl.bus.publish(_plan(tl.now, phi_acc=[100, -100, 10, np.nan], psi_acc=[-60, 49, np.inf, 0]))
    _, _, j = tl.tick()
    np.testing.assert_allclose(j.phi_acc, [50, -50, 10, 0])
    np.testing.assert_allclose(j.psi_acc, [-50, 49, 0, 0])


def test_dead_rotor_gets_the_probe_thrust_and_others_take_over():
    tl = Timeline()
    tl.arm()
    tl.bus.publish(_state(tl.now))
    tl.bus.publish(_plan(tl.now))
    tl.bus.publish(FailureDetectorStatus(tl.now, np.array([0.0, 1.0, 1.0, 1.0]), 0b0001, False, False))
    m, s, _ = tl.tick()
    assert m.T[0] == pytest.approx(ParamStore.default().get("M4_CA_PROBE_T"))
    assert np.all(m.pwm_us[1:] >= 1000)
    assert s.handled_motor_failure_mask == 0b0001
    # Roll, pitch and collective still met by rotors 2-4 (yaw is not).
    np.testing.assert_allclose(s.unallocated_torque_B[0:2], 0.0, atol=0.05)
    assert m.T[1:].sum() == pytest.approx(MD.weight_N, rel=0.01)


@pytest.mark.parametrize("mode", [0, 1, 2])
def test_failure_mode_chooses_how_estimates_shape_allocation(mode):
    tl = Timeline({"CA_FAILURE_MODE": mode})
    tl.arm()
    tl.bus.publish(_state(tl.now))
    tl.bus.publish(_plan(tl.now))
    eta = np.array([1.0, 1.0, 1.0, 0.5])
    tl.bus.publish(FailureDetectorStatus(tl.now, eta, 0b1000, False, False))
    m, s, _ = tl.tick()
    if mode == 0:  # ignore the detector
        np.testing.assert_allclose(m.T, HOVER_T, atol=1e-9)
        assert s.handled_motor_failure_mask == 0
    elif mode == 1:  # PX4: drop the flagged rotor, probe it lightly
        assert m.T[3] == pytest.approx(tl.params.get("M4_CA_PROBE_T"))
        assert s.handled_motor_failure_mask == 0b1000
    else:  # scale: command rotor 4 twice what it should deliver
        delivered = m.T * eta
        B = effectiveness_matrix(MD, np.zeros(4), np.zeros(4))
        np.testing.assert_allclose(B @ delivered, B @ np.full(4, HOVER_T), atol=1e-7)
        assert m.T[3] > HOVER_T
        assert s.handled_motor_failure_mask == 0


def test_plan_is_delivered_thrust_and_the_mixer_divides_once():
    """The plan carries the thrust each rotor must deliver; the mixer, the one place that turns
    delivered thrust into commands, divides by the estimate once and reports what it expects."""
    tl = Timeline({"CA_FAILURE_MODE": 2})
    tl.arm()
    eta = np.array([1.0, 1.0, 1.0, 0.5])
    delivered = np.array([14.0, 15.0, 14.5, 14.5])
    tl.bus.publish(_state(tl.now))
    tl.bus.publish(_plan(tl.now, T=delivered))
    tl.bus.publish(FailureDetectorStatus(tl.now, eta, 0, False, False))
    m, s, _ = tl.tick()
    np.testing.assert_allclose(m.T, delivered / eta, atol=1e-7)  # rotor 4 asked for 29 N
    np.testing.assert_allclose(s.thrust_delivered_N, delivered, atol=1e-7)


def test_agile_model_and_parameter_changes():
    tl = Timeline(model=MD.with_limits(AGILE))
    tl.arm()
    tl.bus.publish(_state(tl.now))
    tl.bus.publish(_plan(tl.now, T=np.full(4, 40.0)))
    m, s, _ = tl.tick()
    np.testing.assert_allclose(m.T, 40.0, atol=1e-9)
    np.testing.assert_allclose(m.control, 0.8, atol=1e-9)
    tl.params.set("PWM_MAIN_MAX", 1900)
    tl.params.set("MC_ROLLRATE_P", 0.0)
    tl.bus.publish(_plan(tl.now, T=np.full(4, 40.0), w_ref=(1.0, 0, 0)))
    tl.params.set("MC_ROLLRATE_I", 0.0)
    m, s, _ = tl.tick()
    np.testing.assert_allclose(m.pwm_us, 1000 + 900 * 0.8, atol=0.5)
    assert tl.mixer.last.rate_torque_B[0] == pytest.approx(0.0)  # P and I now zero
    with pytest.raises(ParamError):
        tl.params.set("CA_FAILURE_MODE", 3)
