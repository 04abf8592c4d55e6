"""The mixer core: NMPC plan + measured posture and rates -> rotor commands, each tick.

    B_c      = effectiveness about the centre of mass at the measured joint angles (the
               shared posture term, lib/allocation/posture.py)
    wrench   = B_c t_plan + [rate-loop corrective torque; 0]   (t_plan: the delivered thrust planned)
    t        = allocate(B_c, wrench, 0 <= t <= eta_alloc T_max, near t_plan)
    T_cmd    = t / eta_alloc                     (commands, what the ESCs are asked for)

This is the one place delivered thrust becomes commands: the plan carries delivered thrust, and
ControlAllocatorStatus.thrust_delivered_N carries t back for whoever needs what was delivered.
eta_alloc follows CA_FAILURE_MODE: 0 all ones, 1 flagged rotors removed (PX4), 2 the
estimated effectiveness (rotors below eta_min removed). Removed rotors (not stopped ones) get
a small probe thrust so the failure detector keeps seeing whether they work. A non-finite
demand or joint/rate measurement never reaches the motors: the last good commands are held
and `rejected_count` goes up.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from flightstack.lib.allocation.allocator import AllocatorConfig, ControlAllocator
from flightstack.lib.allocation.posture import PostureTerms
from flightstack.lib.allocation.motor_output import MotorOutputs, PwmConfig, motor_outputs
from flightstack.lib.allocation.tick_kernel import DONE, usual_tick
from flightstack.lib.rate_control.rate_control import RateControlConfig, RateController, interpolate_rates
from flightstack.lib.finite import all_finite
from flightstack.model.m4 import N_ROTORS, M4Model
from flightstack.topics import (ActuatorMotors, ControlAllocatorStatus, FailureDetectorStatus, JointCommand,
                                NmpcPlan, VehicleState)

FAILURE_MODES = (0, 1, 2)
_NO_RATES = np.zeros(3)  # the kernel's w_ref when the plan carries no rates (unused there)


@dataclass(frozen=True)
class MixerConfig:
    allocator: AllocatorConfig = field(default_factory=AllocatorConfig)
    rate: RateControlConfig = field(default_factory=RateControlConfig)
    pwm: PwmConfig = field(default_factory=PwmConfig)
    failure_mode: int = 2
    eta_min: float = 0.15
    probe_thrust_N: float = 3.0


@dataclass(frozen=True)
class MixerInputs:
    armed: bool
    plan: NmpcPlan | None = None
    state: VehicleState | None = None
    failure: FailureDetectorStatus | None = None
    landed: bool = False
    thrust_scale: float = 1.0  # each rotor's reachable share of its rated thrust (the battery)


@dataclass(frozen=True)
class MixerOutputs:
    motors: ActuatorMotors
    status: ControlAllocatorStatus
    joints: JointCommand
    wrench_demand: np.ndarray  # [tau_c; F] asked of the allocator (NaN when not computed)
    rate_torque_B: np.ndarray  # the rate loop's corrective torque


def _pwm_array(p: PwmConfig) -> np.ndarray:
    return np.array([p.min_us, p.max_us, p.disarmed_us], dtype=float)


class Mixer:
    def __init__(self, model: M4Model, config: MixerConfig = MixerConfig(), posture: PostureTerms | None = None):
        """posture: the vehicle's shared posture term (one is made if not given)."""
        self.model = model
        self.config = config
        self.posture = posture if posture is not None else PostureTerms(model)
        self.allocator = ControlAllocator(N_ROTORS, config.allocator)
        self.rate = RateController(config.rate)
        self.rejected_count = 0
        self._last_T = np.zeros(N_ROTORS)
        self._unallocated_tau = np.zeros(3)
        self._eta_key = None
        self._eta_cached: tuple | None = None
        self._plan_terms: tuple | None = None  # (plan, its checked and clamped terms)
        self._pwm = _pwm_array(config.pwm)

    def configure(self, config: MixerConfig) -> None:
        if config.failure_mode not in FAILURE_MODES:
            raise ValueError(f"failure_mode must be one of {FAILURE_MODES}, got {config.failure_mode}")
        self.allocator.configure(config.allocator)
        self.rate.configure(config.rate)
        self.config = config
        self._pwm = _pwm_array(config.pwm)

    @property
    def fallback_count(self) -> int:
        return self.allocator.fallback_count

    def allocation_effectiveness(self, failure: FailureDetectorStatus | None) -> tuple[np.ndarray, np.ndarray]:
        """(eta_alloc, stopped) from the failure detector's view and CA_FAILURE_MODE."""
        view = self._eta_view(failure)
        return view[0].copy(), view[1].copy()

    def _eta_view(self, failure: FailureDetectorStatus | None) -> tuple:
        """(eta_alloc, stopped, removed, handled mask, eta to divide by): derived once per
        distinct view (the detector republishes the same one most ticks)."""
        n = N_ROTORS
        c = self.config
        if failure is None:
            key = None
        else:
            key = (failure.motor_failure_mask, c.failure_mode, c.eta_min)
            if c.failure_mode == 2:
                key += (np.asarray(failure.effectiveness, dtype=float).tobytes(),)
        if self._eta_cached is not None and key == self._eta_key:
            return self._eta_cached
        # Plain floats: four numbers, a new view on most ticks (the estimate moves).
        eta = [1.0] * n
        if failure is not None:
            if c.failure_mode == 1:
                mask = int(failure.motor_failure_mask)
                eta = [0.0 if (mask >> i) & 1 else 1.0 for i in range(n)]
            elif c.failure_mode == 2:
                est = np.asarray(failure.effectiveness, dtype=float)
                if est.shape == (n,) and all_finite(est):
                    eta = [min(max(e, 0.0), 1.0) for e in est.tolist()]
                    eta = [0.0 if e < c.eta_min else e for e in eta]
        off = [e <= 0.0 for e in eta]
        stopped = np.zeros(n, dtype=bool)  # no rotor is switched off by the flight software
        view = (np.array(eta), stopped, np.array(off), sum(1 << i for i in range(n) if off[i]),
                np.array([1.0 if o else e for o, e in zip(off, eta)]))
        self._eta_key, self._eta_cached = key, view
        return view

    def step(self, now_us: int, inp: MixerInputs) -> MixerOutputs:
        md, c = self.model, self.config
        n = N_ROTORS
        T_max = md.limits.thrust_max_N
        eta_alloc, stopped, removed, handled, eta_div = self._eta_view(inp.failure)
        joints = self._joint_command(now_us, inp)
        if not inp.armed:
            self.rate.reset()
            self._last_T = np.zeros(n)
            self._unallocated_tau = np.zeros(3)
            out = motor_outputs(np.zeros(n), T_max, False, stopped, c.pwm)
            return self._outputs(now_us, out, np.zeros(3), np.zeros(3), np.zeros(n, bool), True, handled,
                                 joints, np.full(6, np.nan), np.zeros(3))
        plan, st = inp.plan, inp.state
        if plan is None:
            # Armed, nothing planned yet: idle (0 N), as PX4 spins at its armed minimum.
            self.rate.reset()
            self._last_T = np.zeros(n)
            out = motor_outputs(self._last_T, T_max, True, stopped, c.pwm)
            return self._outputs(now_us, out, np.zeros(3), np.zeros(3), np.zeros(n, bool), True, handled,
                                 joints, np.full(6, np.nan), np.zeros(3))
        w_ref = interpolate_rates(plan.t_us, plan.w_B, now_us)
        plan_ok, t_plan, _, _ = self._terms_of(plan)
        good = (st is not None and plan_ok and all_finite(st.phi, st.psi, st.w_B)
                and (w_ref is None or all_finite(w_ref)))
        if not good:
            return self._hold(now_us, T_max, stopped, handled, joints)
        phi = np.asarray(st.phi, dtype=float)
        psi = np.asarray(st.psi, dtype=float)
        w = np.asarray(st.w_B, dtype=float)
        term = self.posture.at(phi, psi)
        mp, B_c = term.mass, term.B_c
        integrate = not inp.landed
        if inp.landed:
            self.rate.reset()
        # The battery bounds what a rotor can deliver: allocate inside it, not into the plant's clip.
        scale = inp.thrust_scale if 0.0 < inp.thrust_scale <= 1.0 else 1.0
        done, wrench, rate_tau, t_max, t_pref, tick = self._usual_tick(
            now_us, B_c, t_plan, w_ref, w, mp.inertia_com_B, integrate, T_max, float(scale), eta_alloc, eta_div,
            removed, stopped)
        if done:
            t, unalloc, sat, T_cmd, out = tick
            self.allocator.accept(t)
        else:
            alloc = self.allocator.allocate(B_c, wrench, t_max, t_pref)
            if not alloc.ok:
                return self._hold(now_us, T_max, stopped, handled, joints)
            t, unalloc, sat = alloc.t, alloc.unallocated, alloc.saturated
            # Elementwise in plain floats (numpy's per-call cost on four numbers): t / eta, a
            # rotor allocated nothing at 0, a removed one probed, all within [0, T_max].
            probe = c.probe_thrust_N
            T_cmd = np.array([min(max(probe if rm else (0.0 if ea <= 0.0 else ti / ed), 0.0), T_max)
                              for ti, ed, ea, rm in zip(t.tolist(), eta_div.tolist(), eta_alloc.tolist(),
                                                        removed.tolist())])
            out = motor_outputs(T_cmd, T_max, True, stopped, c.pwm)
        self._last_T = T_cmd
        self._unallocated_tau = unalloc[0:3]
        return self._outputs(now_us, out, unalloc[0:3], unalloc[3:6], sat, True, handled, joints, wrench, rate_tau,
                             delivered=t)

    def _usual_tick(self, now_us, B_c, t_plan, w_ref, w, inertia, integrate, T_max, scale, eta_alloc, eta_div,
                    removed, stopped):
        """The rate loop, the wrench and, when the weighted least-squares answer lies inside the
        thrust box, the whole allocation and motor outputs, in one compiled call
        (tick_kernel.usual_tick). Returns (done, wrench, rate torque, t_max, t_pref, and when
        done (t, unallocated, saturated, T_cmd, MotorOutputs))."""
        c, f = self.config, np.ascontiguousarray
        n = N_ROTORS
        rate = self.rate
        has_rates = w_ref is not None
        if has_rates:
            dt, a = rate.advance(now_us)
            has_prev = rate.has_prev
            rate.has_prev = True
            w_ref = f(w_ref, dtype=float)
        else:
            dt = a = 0.0
            has_prev = False
            w_ref = _NO_RATES
        wrench, rate_tau, t_max, t_pref = np.empty(6), np.empty(3), np.empty(n), np.empty(n)
        t, unalloc, sat, T_cmd = np.empty(n), np.empty(6), np.empty(n, dtype=np.bool_), np.empty(n)
        T_out, control, pwm_us = np.empty(n), np.empty(n), np.empty(n)
        done = usual_tick(f(B_c, dtype=float), t_plan, has_rates, dt, a, w_ref, f(w, dtype=float),
                          f(inertia, dtype=float), f(self._unallocated_tau, dtype=float), bool(integrate), has_prev,
                          *rate.kernel_state(), eta_alloc, eta_div, removed, stopped, float(T_max), scale,
                          self.allocator.sqrt_weights, float(c.probe_thrust_N), self._pwm, self.allocator.regulariser,
                          wrench, rate_tau, t_max, t_pref, t, unalloc, sat, T_cmd, T_out, control, pwm_us) == DONE
        tick = (t, unalloc, sat, T_cmd, MotorOutputs(T_out, control, pwm_us)) if done else None
        return done, wrench, rate_tau, t_max, t_pref, tick

    def _hold(self, now_us, T_max, stopped, handled, joints) -> MixerOutputs:
        self.rejected_count += 1
        out = motor_outputs(self._last_T, T_max, True, stopped, self.config.pwm)
        return self._outputs(now_us, out, np.zeros(3), np.zeros(3), np.zeros(N_ROTORS, bool), False, handled,
                             joints, np.full(6, np.nan), np.zeros(3))

    def _terms_of(self, plan: NmpcPlan):
        """(usable, delivered thrust, clamped phi_acc, clamped psi_acc) of one plan: the NMPC
        plans at 100 Hz and the mixer runs at 250 Hz, so each plan is checked once."""
        cached = self._plan_terms
        if cached is not None and cached[0] is plan:
            return cached[1]
        n = N_ROTORS
        T_max = self.model.limits.thrust_max_N
        T_plan = np.asarray(plan.T, dtype=float)
        ok = T_plan.shape == (n,) and all_finite(T_plan)
        t_plan = np.minimum(np.maximum(T_plan, 0.0), T_max) if ok else None
        lim = self.model.limits.joint_acc_max_rad_s2

        def clamp(a):
            a = np.asarray(a, dtype=float)
            if a.shape != (n,):
                return np.zeros(n)
            return np.array([min(max(x if math.isfinite(x) else 0.0, -lim), lim) for x in a.tolist()])

        terms = (ok, t_plan, clamp(plan.phi_acc), clamp(plan.psi_acc))
        self._plan_terms = (plan, terms)
        return terms

    def _joint_command(self, now_us: int, inp: MixerInputs) -> JointCommand:
        plan = inp.plan
        if not inp.armed or plan is None:
            return JointCommand(now_us, np.zeros(N_ROTORS), np.zeros(N_ROTORS))
        _, _, phi_acc, psi_acc = self._terms_of(plan)
        return JointCommand(now_us, phi_acc, psi_acc)

    def _outputs(self, now_us, out, un_tau, un_force, sat, ok, handled, joints, wrench, rate_tau,
                 delivered=None) -> MixerOutputs:
        motors = ActuatorMotors(now_us, out.T, out.control, out.pwm_us)
        status = ControlAllocatorStatus(now_us, np.asarray(un_tau, float), np.asarray(un_force, float),
                                        np.asarray(sat, bool), self.allocator.fallback_count, ok, handled,
                                        self.rejected_count,
                                        np.zeros(N_ROTORS) if delivered is None else np.asarray(delivered, float))
        return MixerOutputs(motors, status, joints, wrench, rate_tau)
