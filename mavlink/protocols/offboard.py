"""Offboard setpoints (pure): SET_POSITION_TARGET_LOCAL_NED -> OffboardSetpoint, or a refusal.

As PX4's receiver: type_mask bits say which fields are ignored (X/Y/Z 1/2/4, VX/VY/VZ
8/16/32, AX/AY/AZ 64/128/256, FORCE 512, YAW 1024, YAW_RATE 2048); frames LOCAL_NED,
LOCAL_OFFSET_NED, BODY_NED and BODY_OFFSET_NED. Body frames are rotated by the current
heading (yaw only, as PX4), offset and body frames are relative to the current position.

Refused, with a reason for a STATUSTEXT and no setpoint (so an offboard stream made only of
bad setpoints times out like a silent one): another frame, a used field that is not finite,
acceleration or force setpoints without position or velocity (this vehicle's reference has
no acceleration-only mode), and a message whose every field is ignored.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flightstack.lib.rotation import quat_to_euler
from flightstack.mav_enums import FRAME_BODY_NED, FRAME_BODY_OFFSET_NED, FRAME_LOCAL_NED, FRAME_LOCAL_OFFSET_NED
from flightstack.topics import OffboardSetpoint, VehicleState

FRAMES = (FRAME_LOCAL_NED, FRAME_LOCAL_OFFSET_NED, FRAME_BODY_NED, FRAME_BODY_OFFSET_NED)
IGNORE_POS, IGNORE_VEL, IGNORE_ACC, FORCE, IGNORE_YAW, IGNORE_YAW_RATE = 0x7, 0x38, 0x1C0, 512, 1024, 2048
_NAMES = ("x", "y", "z", "vx", "vy", "vz")


@dataclass(frozen=True)
class OffboardRefusal:
    reason: str

    @property
    def text(self) -> str:
        return f"Offboard ignored: {self.reason}"  # one STATUSTEXT chunk (50)


def setpoint_from_message(now_us: int, m, state: VehicleState | None) -> OffboardSetpoint | OffboardRefusal:
    """position_target() for one SET_POSITION_TARGET_LOCAL_NED message, relative to the
    current estimate (position and heading; None before the first one)."""
    return position_target(now_us, m.type_mask, m.coordinate_frame, (m.x, m.y, m.z), (m.vx, m.vy, m.vz),
                           m.yaw, m.yaw_rate, None if state is None else state.p_N,
                           None if state is None else float(quat_to_euler(state.q_NB)[2]))


def position_target(now_us: int, mask: int, frame: int, pos, vel, yaw: float, yaw_rate: float,
                    p_N=None, heading: float | None = None) -> OffboardSetpoint | OffboardRefusal:
    """The setpoint one SET_POSITION_TARGET_LOCAL_NED means. `p_N` and `heading` are the
    current estimate, needed only by the offset and body frames (None: not known yet)."""
    mask, frame = int(mask), int(frame)
    if frame not in FRAMES:
        return OffboardRefusal(f"frame {frame} unsupported")
    values = [float(v) for v in (*pos, *vel)]
    used = [not mask & (1 << i) for i in range(6)]
    for name, v, u in zip(_NAMES, values, used):
        if u and not math.isfinite(v):
            return OffboardRefusal(f"{name} is {v}")
    yaw_used, rate_used = not mask & IGNORE_YAW, not mask & IGNORE_YAW_RATE
    if (yaw_used and not math.isfinite(yaw)) or (rate_used and not math.isfinite(yaw_rate)):
        return OffboardRefusal("yaw not finite")
    if not any(used):
        if (mask & IGNORE_ACC) != IGNORE_ACC or mask & FORCE:
            return OffboardRefusal("accel/force unsupported")
        if not (yaw_used or rate_used):
            return OffboardRefusal("no field used")
    p = np.array([v if u else np.nan for v, u in zip(values[:3], used[:3])])
    v = np.array([x if u else np.nan for x, u in zip(values[3:], used[3:])])
    yaw_out = float(yaw) if yaw_used else math.nan
    if frame != FRAME_LOCAL_NED:
        if p_N is None or heading is None:
            return OffboardRefusal("no position estimate")
        if frame in (FRAME_BODY_NED, FRAME_BODY_OFFSET_NED):
            c, s = math.cos(heading), math.sin(heading)
            rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            p, v = _rotate(rot, p), _rotate(rot, v)
            if yaw_used:
                yaw_out += heading
        p = p + np.asarray(p_N, dtype=float)
    return OffboardSetpoint(timestamp_us=now_us, p_N=p, v_N=v, yaw_rad=yaw_out,
                            yaw_rate_rad_s=float(yaw_rate) if rate_used else math.nan)


def _rotate(rot: np.ndarray, a: np.ndarray) -> np.ndarray:
    """rot @ a with ignored (NaN) axes taken as 0 and left ignored."""
    out = rot @ np.nan_to_num(a, nan=0.0)
    out[np.isnan(a)] = np.nan
    return out
