"""Body-rate loop between NMPC updates (PX4 mc_rate_control's RateControl, for the M4).

The NMPC's planned thrusts already carry the torque for its predicted motion; this loop adds
a corrective torque about the centre of mass so the body rates follow the NMPC's predicted
rate trajectory between (and despite) NMPC updates:

    alpha = K_p e + K_d (-d w / dt, filtered) + K_ff w_ref          (rad/s^2)
    tau   = I_c alpha + tau_i,      tau_i += I_c K_i e dt  (clamped to +-int_lim, N m)

Gains are per unit inertia (1/s, 1/s^2, -) so one set works in every posture; I_c is the
composite inertia about the centre of mass. The derivative acts on the measurement (no kick
on reference steps), as PX4. Anti-windup: an axis whose torque the allocator could not
deliver (unallocated torque beyond `aw_threshold_Nm`, same sign as the error) does not
integrate further in that direction.
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit


def _v3(x) -> np.ndarray:
    return np.asarray(x, dtype=float).reshape(3)


@dataclass(frozen=True)
class RateControlConfig:
    k_p: np.ndarray = field(default_factory=lambda: np.array([18.0, 18.0, 8.0]))  # 1/s
    k_i: np.ndarray = field(default_factory=lambda: np.array([20.0, 20.0, 6.0]))  # 1/s^2
    k_d: np.ndarray = field(default_factory=lambda: np.array([0.02, 0.02, 0.0]))  # -
    k_ff: np.ndarray = field(default_factory=lambda: np.zeros(3))  # 1/s
    int_lim_Nm: np.ndarray = field(default_factory=lambda: np.array([2.0, 2.0, 1.0]))
    d_cutoff_hz: float = 30.0  # low-pass on the rate derivative
    aw_threshold_Nm: float = 0.01
    dt_nominal_s: float = 0.004


@dataclass(frozen=True)
class RateOutput:
    torque_B: np.ndarray  # corrective torque about the centre of mass, N m
    error_B: np.ndarray  # w_ref - w, rad/s
    integral_B: np.ndarray  # integrator state, N m
    frozen: np.ndarray  # [3] bool: integrator held by anti-windup this step


class RateController:
    def __init__(self, config: RateControlConfig = RateControlConfig()):
        self.config = config
        self._gains(config)
        self.reset()

    def _gains(self, c: RateControlConfig) -> None:
        # Checked 3-vectors, converted once (the loop runs at 250 Hz).
        self._kp, self._ki, self._kd = _v3(c.k_p), _v3(c.k_i), _v3(c.k_d)
        self._kff, self._lim = _v3(c.k_ff), _v3(c.int_lim_Nm)

    def reset(self) -> None:
        """Forget the integrator and the derivative history (disarmed, landed)."""
        self._int = np.zeros(3)
        self._w_prev = np.zeros(3)
        self.has_prev = False
        self._dw_f = np.zeros(3)
        self._t_prev_us: int | None = None

    def configure(self, config: RateControlConfig) -> None:
        self.config = config
        self._gains(config)
        self._int = np.clip(self._int, -_v3(config.int_lim_Nm), _v3(config.int_lim_Nm))

    @property
    def integral(self) -> np.ndarray:
        return self._int.copy()

    def step(self, now_us: int, w_ref_B: np.ndarray, w_B: np.ndarray, inertia_B: np.ndarray,
             unallocated_torque_B: np.ndarray | None = None, integrate: bool = True) -> RateOutput:
        dt, a = self.advance(now_us)
        u = _NO_TORQUE if unallocated_torque_B is None else _v3(unallocated_torque_B)
        torque, e, frozen = np.empty(3), np.empty(3), np.zeros(3, dtype=np.bool_)
        _rate_kernel(dt, a, _v3(w_ref_B), _v3(w_B), np.asarray(inertia_B, dtype=float), u, integrate,
                     self.has_prev, *self.kernel_state(), torque, e, frozen)
        self.has_prev = True
        return RateOutput(torque, e, self._int.copy(), frozen)

    def advance(self, now_us: int) -> tuple[float, float]:
        """This step's (dt, derivative filter gain), the clock moved to now_us (step, or a
        fused kernel that runs _rate_kernel itself: then has_prev goes True after it)."""
        c = self.config
        if self._t_prev_us is None or now_us <= self._t_prev_us:
            dt = c.dt_nominal_s
        else:
            dt = min((now_us - self._t_prev_us) * 1e-6, 5 * c.dt_nominal_s)
        self._t_prev_us = now_us
        return dt, 1.0 - math.exp(-2 * math.pi * c.d_cutoff_hz * dt)

    def kernel_state(self) -> tuple:
        """_rate_kernel's gains and state arrays (kp, ki, kd, kff, lim, thr, integ, w_prev, dw_f),
        the state updated in place by the kernel."""
        return (self._kp, self._ki, self._kd, self._kff, self._lim, float(self.config.aw_threshold_Nm),
                self._int, self._w_prev, self._dw_f)


_NO_TORQUE = np.zeros(3)  # no unallocated torque reported: nothing to hold


@njit(cache=True)
def _rate_kernel(dt, a, w_ref, w, I, u, integrate, has_prev, kp, ki, kd, kff, lim, thr,
                 integ, w_prev, dw_f, torque, e, frozen):
    """One step of the loop in the module docstring, in place: integ, w_prev, dw_f are the
    state; torque, e, frozen the outputs. A non-finite u holds nothing (u is then ignored)."""
    alpha, d_int = np.empty(3), np.empty(3)
    for k in range(3):
        e[k] = w_ref[k] - w[k]
        dw = (w[k] - w_prev[k]) / dt if has_prev else 0.0  # derivative on the measurement
        w_prev[k] = w[k]
        dw_f[k] = dw_f[k] + a * (dw - dw_f[k])
        alpha[k] = kp[k] * e[k] - kd[k] * dw_f[k] + kff[k] * w_ref[k]
    if integrate:
        u_ok = math.isfinite(u[0] + u[1] + u[2])
        for r in range(3):
            d_int[r] = (I[r, 0] * (ki[0] * e[0]) + I[r, 1] * (ki[1] * e[1]) + I[r, 2] * (ki[2] * e[2])) * dt
            # Torque short of demand in the direction this increment pushes: hold.
            if u_ok and ((u[r] > thr and d_int[r] > 0) or (u[r] < -thr and d_int[r] < 0)):
                frozen[r] = True
                d_int[r] = 0.0
        for r in range(3):
            integ[r] = min(max(integ[r] + d_int[r], -lim[r]), lim[r])
    for r in range(3):
        torque[r] = I[r, 0] * alpha[0] + I[r, 1] * alpha[1] + I[r, 2] * alpha[2] + integ[r]


def interpolate_rates(t_us: np.ndarray, w_B: np.ndarray, now_us: int) -> np.ndarray | None:
    """The NMPC's predicted body rates at now_us (linear, held beyond the ends); None if
    the plan carries no rate trajectory."""
    t_us = np.asarray(t_us)
    w_B = np.asarray(w_B, dtype=float)
    if t_us.size == 0 or w_B.ndim != 2 or w_B.shape[0] != t_us.size or w_B.shape[1] != 3:
        return None
    if t_us.size == 1 or now_us <= t_us[0]:
        return w_B[0].copy()
    if now_us >= t_us[-1]:
        return w_B[-1].copy()
    k = bisect.bisect_right(t_us.tolist(), now_us) - 1  # np.searchsorted(side="right"), in plain ints
    t0, t1 = float(t_us[k]), float(t_us[k + 1])
    s = (now_us - t0) / (t1 - t0) if t1 > t0 else 0.0
    a, b = w_B[k].tolist(), w_B[k + 1].tolist()
    return np.array([ai + s * (bi - ai) for ai, bi in zip(a, b)])
