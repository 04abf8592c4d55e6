"""The mixer's usual tick in one compiled call (numba, cached on disk).

Most ticks need no QP: the rate loop adds its torque, the weighted least-squares answer lies
inside the thrust box, and commands and PWM follow. Done step by step from Python that tick
was some forty numpy calls and small allocations, each costing more than its arithmetic.
`usual_tick` does that whole path with the same compiled pieces the step-by-step path
uses (rate_control._rate_kernel, kernels.weighted_least_squares, motor_output._outputs_kernel)
and numpy's own matrix-vector products (np.dot: the same BLAS call as `B @ t`), so its
numbers are the step-by-step path's bit for bit. When the answer is not that simple (a
bound active, a removed rotor, bad input) it says so, having done only the rate loop, and
the mixer takes the general path (allocator.py) from the wrench it left.

Mixer._usual_tick is its Python face.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from flightstack.lib.allocation.kernels import solve_fixed, weighted_least_squares, well_conditioned
from flightstack.lib.allocation.motor_output import _outputs_kernel
from flightstack.lib.rate_control.rate_control import _rate_kernel

DONE = 1  # the unconstrained answer: every output filled
GENERAL = 0  # wrench and t_max filled (the rate loop has stepped); the allocator decides


@njit(cache=True)
def usual_tick(B, t_plan, has_rates, dt, a, w_ref, w, I, u, integrate, has_prev, kp, ki, kd, kff, lim, thr,
               integ, w_prev, dw_f, eta_alloc, eta_div, removed, stopped, T_max, scale, sqrt_w, probe, pwm, lam,
               wrench, rate_tau, t_max, t_pref, t, unalloc, sat, T_cmd, T_out, control, pwm_us):
    """One tick, in place. Rate-loop state: integ, w_prev, dw_f; pwm = (min, max, disarmed) us.
    Outputs: wrench (with the rate torque), rate_tau, t_max, t_pref (the allocator's, before
    its clip), and when DONE also the thrusts t, unallocated wrench, saturation, commands
    T_cmd and the motor outputs. Returns DONE or GENERAL."""
    n = t_plan.shape[0]
    removed_t = np.empty(n, dtype=np.bool_)  # the allocator's removed rotors: no thrust to give
    wb = np.dot(B, t_plan)
    for k in range(6):
        wrench[k] = wb[k]
    if has_rates:
        e, frozen = np.empty(3), np.zeros(3, dtype=np.bool_)
        _rate_kernel(dt, a, w_ref, w, I, u, integrate, has_prev, kp, ki, kd, kff, lim, thr, integ, w_prev, dw_f,
                     rate_tau, e, frozen)
    else:
        rate_tau[:] = 0.0
    for k in range(3):
        wrench[k] += rate_tau[k]
    tms = T_max * scale
    for i in range(n):
        t_max[i] = eta_alloc[i] * tms
        t_pref[i] = min(t_plan[i], t_max[i])
        removed_t[i] = t_max[i] <= 0.0
    # The allocator's bad-input test and its usual tick (ControlAllocator.allocate).
    total = 0.0
    for k in range(6):
        total += wrench[k]
        for i in range(n):
            total += B[k, i]
    t_min = math.inf
    for i in range(n):
        total += t_max[i] + t_pref[i]
        t_min = min(t_min, t_max[i])
    if not math.isfinite(total) or t_min < 0.0:
        return GENERAL
    f0, f1, f2 = wrench[3], wrench[4], wrench[5]
    axis = np.empty(3)
    if f0 * f0 + f1 * f1 + f2 * f2 > 1e-12:
        axis[0], axis[1], axis[2] = f0, f1, f2
    else:
        axis[0], axis[1], axis[2] = 0.0, 0.0, -1.0
    G, h, GtG, Gth, t_unc = np.empty((6, n)), np.empty(6), np.empty((n, n)), np.empty(n), np.empty(n)
    if not weighted_least_squares(B, wrench, sqrt_w, axis, G, h, GtG, Gth, t_unc):
        return GENERAL
    s, hi = 0.0, 1.0
    for i in range(n):
        s += t_unc[i]
        hi = max(hi, t_max[i])
    if not math.isfinite(s):
        return GENERAL
    tol_b = 1e-6 * hi
    inside = True
    for i in range(n):
        inside = inside and t_unc[i] > tol_b and t_max[i] - t_unc[i] > tol_b
    if inside:  # clear of every bound: the answer
        for i in range(n):
            t[i] = t_unc[i]
    elif not _removed_at_zero(G, h, GtG, Gth, t_plan, t_max, lam, removed_t, tol_b, t):
        return GENERAL
    # ControlAllocator._answer.
    for i in range(n):
        t[i] = min(max(t[i], 0.0), t_max[i])
    achieved = np.dot(B, t)
    for k in range(6):
        unalloc[k] = wrench[k] - achieved[k]
    for i in range(n):
        m = t_max[i]
        sat[i] = m > 0 and (t[i] <= 1e-7 * m or t[i] >= m * (1 - 1e-7))
        c = probe if removed[i] else (0.0 if eta_alloc[i] <= 0.0 else t[i] / eta_div[i])
        T_cmd[i] = min(max(c, 0.0), T_max)
    _outputs_kernel(T_cmd, T_max, stopped, pwm[0], pwm[1], pwm[2], T_out, control, pwm_us)
    return DONE


@njit(cache=True)
def _removed_at_zero(G, h, GtG, Gth, t_plan, t_max, lam, removed, tol_b, t):
    """Removed rotors at 0, the others' (lexicographic) optimum when it is clear of their
    bounds, into t: ControlAllocator's second usual answer (_lexicographic, _solve_fixed).
    False when no rotor or every rotor is removed, or the optimum touches a bound."""
    n = t.shape[0]
    n_removed = 0
    for i in range(n):
        n_removed += 1 if removed[i] else 0
    if n_removed == 0 or n_removed == n:
        return False
    t_pref = np.empty(n)
    for i in range(n):
        t_pref[i] = min(max(min(t_plan[i], t_max[i]), 0.0), t_max[i])
    M, b = GtG.copy(), Gth.copy()
    lam_used = 0.0
    if not well_conditioned(GtG):  # the regularised problem OSQP solves
        lam_used = lam
        for i in range(n):
            for j in range(n):
                M[i, j] = GtG[i, j] + lam * (1.0 if i == j else 0.0)
            b[i] = Gth[i] + lam * t_pref[i]
    if not solve_fixed(G, h, M, b, lam_used, t_pref, removed, t):
        return False
    for i in range(n):
        if not removed[i] and not (t_max[i] - t[i] > tol_b and t[i] > tol_b):
            return False
    return True
