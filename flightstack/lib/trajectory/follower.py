"""A kinematic vehicle that tracks a ReferenceTrajectory: for navigator timelines and dry runs
without physics. Second-order error dynamics (natural frequency omega, damping zeta) around
the interpolated reference, acceleration clipped to a_max."""
from __future__ import annotations

import math

import numpy as np

from flightstack.lib.rotation import euler_to_quat, wrap_pi
from flightstack.topics import ReferenceTrajectory, VehicleState


class KinematicFollower:
    def __init__(self, p0=(0.0, 0.0, 0.0), yaw0: float = 0.0, omega: float = 3.0, zeta: float = 0.9,
                 a_max: float = 40.0):
        self.p = np.array(p0, dtype=float)
        self.v = np.zeros(3)
        self.a = np.zeros(3)
        self.yaw = yaw0
        self.yaw_rate = 0.0
        self.omega, self.zeta, self.a_max = omega, zeta, a_max
        self.on_ground = self.p[2] >= -1e-6

    def step(self, now_us: int, dt: float, ref: ReferenceTrajectory | None, thrust_on: bool = True) -> None:
        if ref is None or not thrust_on or len(ref.t_us) == 0:
            if self.p[2] < 0:  # fall gently back down when there is nothing to fly
                self.v[:2] = 0.0
                self.v[2] = min(self.v[2] + 9.81 * dt, 3.0)
            else:
                self.v[:] = 0.0
            self.a[:] = 0.0
        else:
            t = (now_us - ref.t_us[0]) * 1e-6
            tk = (ref.t_us - ref.t_us[0]) * 1e-6
            p_ref = np.array([np.interp(t, tk, ref.p_N[:, i]) for i in range(3)])
            v_ref = np.array([np.interp(t, tk, ref.v_N[:, i]) for i in range(3)])
            a_ff = (np.array([np.interp(t, tk, ref.a_N[:, i]) for i in range(3)])
                    if len(ref.a_N) == len(tk) else np.zeros(3))
            w, z = self.omega, self.zeta
            acc = a_ff + w * w * (p_ref - self.p) + 2 * z * w * (v_ref - self.v)
            n = np.linalg.norm(acc)
            if n > self.a_max:
                acc *= self.a_max / n
            self.a = acc
            self.v = self.v + acc * dt
            yaw_ref = float(np.interp(t, tk, np.unwrap(ref.yaw_rad))) if np.all(np.isfinite(ref.yaw_rad)) else self.yaw
            err = wrap_pi(yaw_ref - self.yaw)
            self.yaw_rate = max(-3.0, min(3.0, 4.0 * err))
            self.yaw = wrap_pi(self.yaw + self.yaw_rate * dt)
        self.p = self.p + self.v * dt
        if self.p[2] > 0.0:  # the ground at z = 0
            self.p[2] = 0.0
            self.v[2] = min(self.v[2], 0.0)
            self.v[:2] *= 0.5
        self.on_ground = self.p[2] >= -1e-3

    def state(self, now_us: int) -> VehicleState:
        return VehicleState(now_us, now_us, self.p.copy(), self.v.copy(), euler_to_quat(0.0, 0.0, self.yaw),
                            np.array([0.0, 0.0, self.yaw_rate]), self.a.copy())

    @property
    def speed(self) -> float:
        return float(math.sqrt(self.v @ self.v))
