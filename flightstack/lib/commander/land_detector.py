"""Multicopter land detector (PX4 MulticopterLandDetector): ground contact -> maybe landed ->
landed, each stage held for a third of LNDMC_TRIG_TIME; leaving any stage is immediate, so
"in air" is seen at once when the thrust rises or the vehicle moves.

* ground contact: no vertical movement (|v_z| < LNDMC_Z_VEL_MAX), no horizontal movement
  (|v_xy| < LNDMC_XY_VEL_MAX) and either low thrust or a commanded descent that stopped;
* maybe landed: ground contact (held) and low thrust and not rotating (|w| < LNDMC_ROT_MAX);
* landed: maybe landed (held). Disarmed is always landed. Once landed, only rising thrust
  leaves it (ground motion at idle thrust does not).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


class Hysteresis:
    """PX4 systemlib::Hysteresis: the state follows a request only after the request has
    persisted for the time configured for that transition."""

    def __init__(self, initial: bool, time_from_false_us: int = 0, time_from_true_us: int = 0):
        self.state = initial
        self.time_from_false_us = time_from_false_us
        self.time_from_true_us = time_from_true_us
        self._requested = initial
        self._since_us = 0

    def update(self, now_us: int, requested: bool) -> bool:
        if requested != self._requested:
            self._requested, self._since_us = requested, now_us
        if requested != self.state:
            hold = self.time_from_false_us if not self.state else self.time_from_true_us
            if now_us - self._since_us >= hold:
                self.state = requested
        return self.state

    def force(self, state: bool, now_us: int) -> None:
        self.state = self._requested = state
        self._since_us = now_us


@dataclass(frozen=True)
class LandDetectorParams:
    z_vel_max: float = 0.5  # LNDMC_Z_VEL_MAX, m/s
    xy_vel_max: float = 1.5  # LNDMC_XY_VEL_MAX, m/s
    rot_max_rad_s: float = math.radians(20.0)  # LNDMC_ROT_MAX
    trig_time_s: float = 1.0  # LNDMC_TRIG_TIME: total time to declare landed
    low_thrust_ratio: float = 0.3  # LNDMC_LOW_T_THR: low thrust = total < ratio * weight


@dataclass(frozen=True)
class LandDetectorInput:
    armed: bool
    v_N: np.ndarray | None  # None: no velocity estimate
    w_B: np.ndarray | None
    thrust_total_N: float  # NaN when no motor command was seen
    weight_N: float
    descent_commanded: bool = False  # navigator is landing


@dataclass(frozen=True)
class LandDetectorOutput:
    landed: bool
    maybe_landed: bool
    ground_contact: bool


class LandDetector:
    def __init__(self, params: LandDetectorParams | None = None):
        self.params = params or LandDetectorParams()
        third = int(self.params.trig_time_s * 1e6 / 3)
        self._contact = Hysteresis(True, third, 0)
        self._maybe = Hysteresis(True, third, 0)
        self._landed = Hysteresis(True, third, 0)

    def set_params(self, params: LandDetectorParams) -> None:
        self.params = params
        third = int(params.trig_time_s * 1e6 / 3)
        for h in (self._contact, self._maybe, self._landed):
            h.time_from_false_us = third

    @property
    def landed(self) -> bool:
        return self._landed.state

    def step(self, now_us: int, inp: LandDetectorInput) -> LandDetectorOutput:
        p = self.params
        if not inp.armed:
            for h in (self._contact, self._maybe, self._landed):
                h.force(True, now_us)
            return LandDetectorOutput(True, True, True)
        thrust = inp.thrust_total_N
        low_thrust = (not math.isfinite(thrust)) or thrust < p.low_thrust_ratio * inp.weight_N
        if inp.v_N is not None:
            v = np.asarray(inp.v_N, dtype=float)
            vertical = abs(v[2]) > p.z_vel_max
            horizontal = math.hypot(v[0], v[1]) > p.xy_vel_max
        else:
            vertical = horizontal = False
        rotating = inp.w_B is not None and float(np.linalg.norm(inp.w_B)) > p.rot_max_rad_s
        if self._landed.state and low_thrust:
            # Landed stays landed until the thrust rises: a robot rocking on its wheels after
            # touchdown (one rotor dead, legs settling) is not taking off.
            return LandDetectorOutput(True, True, True)
        hit_ground = inp.descent_commanded and not vertical
        contact = self._contact.update(now_us, not (vertical or horizontal) and (low_thrust or hit_ground))
        maybe = self._maybe.update(now_us, contact and low_thrust and not rotating)
        landed = self._landed.update(now_us, maybe)
        return LandDetectorOutput(landed, maybe, contact)
