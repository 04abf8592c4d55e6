"""PX4's attitude failure check (FD_FAIL_R / FD_FAIL_P with trigger times).

|roll| > FD_FAIL_R for FD_FAIL_R_TTRI -> fd_roll (likewise pitch); clears as soon as the
angle is back inside (PX4's hysteresis is only on the way in)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flightstack.lib.rotation import quat_to_euler


@dataclass(frozen=True)
class AttitudeCheckConfig:
    fail_roll_deg: float = 60.0
    fail_pitch_deg: float = 60.0
    roll_trigger_s: float = 0.3
    pitch_trigger_s: float = 0.3


class AttitudeFailureCheck:
    def __init__(self, config: AttitudeCheckConfig = AttitudeCheckConfig()):
        self.config = config
        self.reset()

    def reset(self) -> None:
        self.fd_roll = self.fd_pitch = False
        self._roll_since = self._pitch_since = None

    def step(self, now_us: int, q_NB: np.ndarray) -> tuple[bool, bool]:
        c = self.config
        q = np.asarray(q_NB, dtype=float)
        if q.shape != (4,):
            return self.fd_roll, self.fd_pitch
        w, x, y, z = q.tolist()
        norm = math.sqrt(w * w + x * x + y * y + z * z)
        if not (math.isfinite(norm) and norm > 0):
            return self.fd_roll, self.fd_pitch
        roll, pitch, _ = quat_to_euler((w / norm, x / norm, y / norm, z / norm))
        over_r = abs(roll) > math.radians(c.fail_roll_deg)
        over_p = abs(pitch) > math.radians(c.fail_pitch_deg)
        self._roll_since, self.fd_roll = self._hyst(over_r, self._roll_since, now_us, c.roll_trigger_s)
        self._pitch_since, self.fd_pitch = self._hyst(over_p, self._pitch_since, now_us, c.pitch_trigger_s)
        return self.fd_roll, self.fd_pitch

    @staticmethod
    def _hyst(over: bool, since, now_us: int, trigger_s: float):
        if not over:
            return None, False
        since = now_us if since is None else since
        return since, now_us - since >= trigger_s * 1e6
