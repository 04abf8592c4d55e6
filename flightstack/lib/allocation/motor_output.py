"""Thrust commands -> normalised motor control and PWM, as PX4's actuator_motors / outputs.

control = T / T_max in [0, 1] (linear thrust model), PWM = min + control (max - min).
A disarmed or stopped motor reports control NaN and the disarmed PWM (PX4: 900 us) and
commands 0 N. Whatever arrives, the outputs are clamped to their ranges; a non-finite
thrust becomes 0 N (the mixer holds the last good output before it gets here).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit


@dataclass(frozen=True)
class PwmConfig:
    min_us: float = 1000.0
    max_us: float = 2000.0
    disarmed_us: float = 900.0


@dataclass(frozen=True)
class MotorOutputs:
    T: np.ndarray  # commanded thrust, N (0 for stopped motors)
    control: np.ndarray  # [0, 1], NaN = stopped / disarmed
    pwm_us: np.ndarray


def motor_outputs(T_cmd: np.ndarray, thrust_max_N: float, armed: bool, stopped: np.ndarray | None = None,
                  pwm: PwmConfig = PwmConfig()) -> MotorOutputs:
    T = np.ascontiguousarray(T_cmd, dtype=float).ravel()
    n = T.shape[0]
    off = np.ones(n, dtype=np.bool_) if not armed else (np.zeros(n, dtype=np.bool_) if stopped is None else
                                                         np.ascontiguousarray(stopped, dtype=np.bool_).ravel())
    Ts, control, pwm_us = np.empty(n), np.empty(n), np.empty(n)
    _outputs_kernel(T, float(thrust_max_N), off, float(pwm.min_us), float(pwm.max_us), float(pwm.disarmed_us),
                    Ts, control, pwm_us)
    return MotorOutputs(Ts, control, pwm_us)


@njit(cache=True)
def _outputs_kernel(T, t_max, off, pwm_min, pwm_max, pwm_disarmed, Ts, control, pwm_us):
    """Compiled: a handful of numbers per tick, where numpy's per-call cost dominates."""
    lo, hi = min(pwm_min, pwm_max), max(pwm_min, pwm_max)
    span = pwm_max - pwm_min
    for i in range(T.shape[0]):
        t = T[i]
        t = 0.0 if not math.isfinite(t) else min(max(t, 0.0), t_max)
        if off[i]:
            Ts[i], control[i], pwm_us[i] = 0.0, math.nan, pwm_disarmed
            continue
        c = t / t_max
        Ts[i], control[i] = t, c
        pwm_us[i] = min(max(float(round(pwm_min + c * span)), lo), hi)
