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
    # Plain floats: a handful of numbers per tick, where numpy's per-call cost dominates.
    T = np.asarray(T_cmd, dtype=float).ravel().tolist()
    n = len(T)
    off = [True] * n if not armed else ([False] * n if stopped is None else
                                        np.asarray(stopped, dtype=bool).ravel().tolist())
    lo, hi = min(pwm.min_us, pwm.max_us), max(pwm.min_us, pwm.max_us)
    span = pwm.max_us - pwm.min_us
    Ts, control, pwm_us = [], [], []
    for t, o in zip(T, off):
        t = 0.0 if (t != t or t in (math.inf, -math.inf)) else min(max(t, 0.0), thrust_max_N)
        if o:
            Ts.append(0.0)
            control.append(math.nan)
            pwm_us.append(pwm.disarmed_us)
            continue
        c = t / thrust_max_N
        Ts.append(t)
        control.append(c)
        pwm_us.append(min(max(float(round(pwm.min_us + c * span)), lo), hi))
    return MotorOutputs(np.array(Ts), np.array(control), np.array(pwm_us))
