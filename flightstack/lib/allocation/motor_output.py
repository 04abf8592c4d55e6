"""Thrust commands -> normalised motor control and PWM, as PX4's actuator_motors / outputs.

control = T / T_max in [0, 1] (linear thrust model), PWM = min + control (max - min).
A disarmed or stopped motor reports control NaN and the disarmed PWM (PX4: 900 us) and
commands 0 N. Whatever arrives, the outputs are clamped to their ranges; a non-finite
thrust becomes 0 N (the mixer holds the last good output before it gets here).
"""
from __future__ import annotations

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
    T = np.asarray(T_cmd, dtype=float).copy()
    n = T.size
    off = np.zeros(n, dtype=bool) if stopped is None else np.asarray(stopped, dtype=bool).copy()
    if not armed:
        off[:] = True
    T[~np.isfinite(T)] = 0.0
    T = np.clip(T, 0.0, thrust_max_N)
    T[off] = 0.0
    control = T / thrust_max_N
    pwm_us = np.round(pwm.min_us + control * (pwm.max_us - pwm.min_us))
    pwm_us = np.clip(pwm_us, min(pwm.min_us, pwm.max_us), max(pwm.min_us, pwm.max_us))
    control[off] = np.nan
    pwm_us[off] = pwm.disarmed_us
    return MotorOutputs(T, control, pwm_us)
