"""Rate loop timelines: step response sign and size, integrator, anti-windup, D on measurement."""
import numpy as np
import pytest

from flightstack.lib.rate_control import RateControlConfig, RateController, interpolate_rates

I = np.diag([0.06, 0.23, 0.29])
DT_US = 4000


def _run(ctrl, w_ref, w, n, t0_us=0, unallocated=None):
    out = None
    for k in range(n):
        out = ctrl.step(t0_us + k * DT_US, w_ref, w, I, unallocated)
    return out


def test_step_in_rate_reference_gives_torque_of_the_right_sign_and_size():
    cfg = RateControlConfig()
    ctrl = RateController(cfg)
    out = _run(ctrl, np.zeros(3), np.zeros(3), 10)
    np.testing.assert_allclose(out.torque_B, 0.0)
    # Step: +1 rad/s roll, -0.5 rad/s yaw wanted, body at rest.
    out = ctrl.step(10 * DT_US, np.array([1.0, 0.0, -0.5]), np.zeros(3), I)
    assert out.torque_B[0] > 0 and out.torque_B[2] < 0 and out.torque_B[1] == pytest.approx(0.0)
    # Proportional part: I k_p e (+ one step of integral), no derivative kick from a reference step.
    expected = I @ (cfg.k_p * np.array([1.0, 0.0, -0.5]))
    np.testing.assert_allclose(out.torque_B, expected + out.integral_B, rtol=1e-9)
    assert out.integral_B[0] == pytest.approx(I[0, 0] * cfg.k_i[0] * 1.0 * 0.004)
    # The integrator keeps growing while the error persists.
    later = _run(ctrl, np.array([1.0, 0.0, -0.5]), np.zeros(3), 50, 11 * DT_US)
    assert later.integral_B[0] > 10 * out.integral_B[0]
    assert later.torque_B[0] > out.torque_B[0]


def test_derivative_acts_on_the_measured_rate():
    ctrl = RateController(RateControlConfig(k_p=np.zeros(3), k_i=np.zeros(3), k_d=np.array([0.1, 0.1, 0.1])))
    _run(ctrl, np.zeros(3), np.zeros(3), 5)
    # The body starts rolling positive: the D term opposes it.
    out = ctrl.step(5 * DT_US, np.zeros(3), np.array([0.5, 0, 0]), I)
    assert out.torque_B[0] < 0
    ctrl.reset()
    _run(ctrl, np.zeros(3), np.zeros(3), 5)
    out = ctrl.step(5 * DT_US, np.array([5.0, 0, 0]), np.zeros(3), I)  # reference step only
    np.testing.assert_allclose(out.torque_B, 0.0)


def test_anti_windup_from_allocator_saturation():
    cfg = RateControlConfig()
    ctrl = RateController(cfg)
    w_ref = np.array([1.0, -1.0, 0.0])
    # Allocator could not deliver +roll and -pitch: those integrators hold.
    short = np.array([0.5, -0.5, 0.0])
    out = _run(ctrl, w_ref, np.zeros(3), 100, unallocated=short)
    assert out.frozen[0] and out.frozen[1]
    np.testing.assert_allclose(out.integral_B[0:2], 0.0)
    # Errors of the opposite sign may still unwind the integrator.
    out = _run(ctrl, -w_ref, np.zeros(3), 10, 100 * DT_US, unallocated=short)
    assert out.integral_B[0] < 0 and out.integral_B[1] > 0 and not out.frozen[0]
    # Without saturation the integrator runs, bounded by its limit.
    ctrl.reset()
    out = _run(ctrl, np.array([50.0, 0, 0]), np.zeros(3), 2000)
    assert out.integral_B[0] == pytest.approx(cfg.int_lim_Nm[0])
    # Below the threshold the allocator's round-off does not freeze anything.
    ctrl.reset()
    out = _run(ctrl, w_ref, np.zeros(3), 10, unallocated=np.full(3, 1e-6))
    assert not out.frozen.any() and out.integral_B[0] > 0


def test_integrator_off_while_landed():
    ctrl = RateController()
    for k in range(50):
        out = ctrl.step(k * DT_US, np.array([1.0, 0, 0]), np.zeros(3), I, integrate=False)
    np.testing.assert_allclose(out.integral_B, 0.0)


def test_interpolates_the_nmpc_rate_trajectory():
    t = np.array([1_000_000, 1_050_000, 1_100_000])
    w = np.array([[0, 0, 0], [1.0, -1.0, 2.0], [3.0, 0.0, 0.0]])
    np.testing.assert_allclose(interpolate_rates(t, w, 1_025_000), [0.5, -0.5, 1.0])
    np.testing.assert_allclose(interpolate_rates(t, w, 1_075_000), [2.0, -0.5, 1.0])
    np.testing.assert_allclose(interpolate_rates(t, w, 900_000), w[0])  # before the plan: first
    np.testing.assert_allclose(interpolate_rates(t, w, 2_000_000), w[-1])  # beyond: held
    assert interpolate_rates(np.zeros(0), np.zeros((0, 3)), 5) is None
    assert interpolate_rates(t, w[:2], 5) is None  # malformed
