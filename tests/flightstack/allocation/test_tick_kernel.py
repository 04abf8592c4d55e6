"""The mixer's compiled usual tick against the step-by-step path it replaces: the rate loop,
the allocator's two usual answers and the motor outputs, bit for bit; anything else handed
back to the allocator with the same wrench and bounds."""
import numpy as np

from flightstack.lib.allocation.allocator import ControlAllocator
from flightstack.lib.allocation.motor_output import PwmConfig, motor_outputs
from flightstack.lib.allocation.posture import posture_term
from flightstack.lib.allocation.tick_kernel import DONE, usual_tick
from flightstack.lib.rate_control.rate_control import RateController
from flightstack.model.m4 import NOMINAL

T_MAX = 30.0
PROBE = 3.0
USUAL = ("unconstrained", "unconstrained, removed rotors at 0")


def _step_by_step(rate, alloc, now_us, B, t_plan, w_ref, w, I, u, eta, scale):
    wrench = B @ t_plan
    tau = rate.step(now_us, w_ref, w, I, u, True).torque_B
    wrench[0:3] += tau
    t_max = eta * (T_MAX * scale)
    a = alloc.allocate(B, wrench, t_max, np.minimum(t_plan, t_max))
    off = eta <= 0.0
    T_cmd = np.minimum(np.maximum(np.where(off, PROBE, a.t / np.where(off, 1.0, eta)), 0.0), T_MAX)
    return wrench, tau, t_max, a, T_cmd, motor_outputs(T_cmd, T_MAX, True, np.zeros(4, bool), PwmConfig())


def _compiled(rate, alloc, now_us, B, t_plan, w_ref, w, I, u, eta, scale):
    dt, a = rate.advance(now_us)
    has_prev, rate.has_prev = rate.has_prev, True
    off = eta <= 0.0
    out = [np.empty(6), np.empty(3), np.empty(4), np.empty(4), np.empty(4), np.empty(6), np.empty(4, dtype=bool),
           np.empty(4), np.empty(4), np.empty(4), np.empty(4)]
    code = usual_tick(B, t_plan, True, dt, a, w_ref, w, I, u, True, has_prev, *rate.kernel_state(), eta,
                      np.where(off, 1.0, eta), off, np.zeros(4, bool), T_MAX, scale, alloc.sqrt_weights, PROBE,
                      np.array([1000.0, 2000.0, 900.0]), alloc.regulariser, *out)
    return code, out


def test_usual_tick_is_the_step_by_step_path_bit_for_bit():
    rng = np.random.default_rng(11)
    codes = {"done": 0, "general": 0, "removed": 0}
    for case in range(300):
        phi, psi = rng.uniform(0.1, 1.4, 4), rng.uniform(0.0, 1.0, 4)
        mp, B = posture_term(NOMINAL, phi, psi)
        t_plan = np.clip(NOMINAL.hover_thrust_N + rng.normal(0, 6.0 if case % 3 else 1.0, 4), 0, T_MAX)
        eta = np.ones(4)
        if case % 4 == 1:
            eta[rng.integers(4)] = 0.0  # a removed rotor
        elif case % 4 == 2:
            eta[rng.integers(4)] = rng.uniform(0.3, 0.9)
        w_ref, w, u = rng.normal(0, 0.5, 3), rng.normal(0, 0.5, 3), rng.normal(0, 0.02, 3)
        scale = 1.0 if case % 2 else rng.uniform(0.8, 1.0)
        ref_rate = RateController()
        ref = _step_by_step(ref_rate, ControlAllocator(), 4000, B, t_plan, w_ref, w, mp.inertia_com_B, u, eta, scale)
        rate, alloc = RateController(), ControlAllocator()
        code, out = _compiled(rate, alloc, 4000, B, t_plan, w_ref, w, mp.inertia_com_B, u, eta, scale)
        wrench, tau, t_max, a, T_cmd, mo = ref
        for got, want in zip(out[:3], (wrench, tau, t_max)):
            np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(rate.integral, ref_rate.integral)
        if a.status in USUAL:
            assert code == DONE
            codes["done"] += 1
            codes["removed"] += a.status != "unconstrained"
            for got, want in zip(out[4:], (a.t, a.unallocated, a.saturated, T_cmd, mo.T, mo.control, mo.pwm_us)):
                np.testing.assert_array_equal(got, want)
        else:
            assert code != DONE
            codes["general"] += 1
    # Every kind of tick came up.
    assert codes["done"] > 50 and codes["general"] > 10 and codes["removed"] >= 5, codes


def test_usual_tick_steps_the_rate_loop_as_its_step_does():
    rng = np.random.default_rng(4)
    mp, B = posture_term(NOMINAL, np.full(4, 0.5), np.full(4, 0.2))
    a_rate, b_rate, alloc = RateController(), RateController(), ControlAllocator()
    for k in range(20):
        now = 4000 * (k + 1)
        w_ref, w, u = rng.normal(0, 0.5, 3), rng.normal(0, 0.5, 3), np.zeros(3)
        want = a_rate.step(now, w_ref, w, mp.inertia_com_B, u, True).torque_B
        _, out = _compiled(b_rate, alloc, now, B, np.full(4, NOMINAL.hover_thrust_N), w_ref, w, mp.inertia_com_B,
                           u, np.ones(4), 1.0)
        np.testing.assert_array_equal(out[1], want)
        np.testing.assert_array_equal(b_rate.integral, a_rate.integral)
