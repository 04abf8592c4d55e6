"""Analytic ground-truth motions for testing and benchmarking the estimator (no plant needed).

Each motion is at rest for `rest_s` (ground alignment), then moves; `truth(t_us)` returns a
kinematically consistent GroundTruth (a_N = dv/dt, v_N = dp/dt, w_B from dq/dt) that the
SITL sensor models can sample. Positions of the turn are integrated on a fine grid, so query
times must be multiples of `grid_us` (the sensor ticks are).
"""
from __future__ import annotations

import math

import numpy as np

from flightstack.lib.rotation import euler_to_quat, quat_multiply
from flightstack.topics import GroundTruth

G_N = np.array([0.0, 0.0, 9.81])
_Z4 = np.zeros(4)


def raised_cosine(t: float, t0: float, tau: float) -> tuple[float, float, float]:
    """Smooth 0 -> 1 step starting at t0 over tau: (value, integral from t0, derivative)."""
    if t <= t0:
        return 0.0, 0.0, 0.0
    s = t - t0
    if s >= tau:
        return 1.0, s - 0.5 * tau, 0.0
    w = math.pi / tau
    return 0.5 * (1 - math.cos(w * s)), 0.5 * (s - math.sin(w * s) / w), 0.5 * w * math.sin(w * s)


def body_rates(att, t: float, h: float = 1e-5) -> np.ndarray:
    """w_B = 2 vec(q* dq/dt), central difference of the attitude function."""
    q0, q1, q = att(t - h), att(t + h), att(t)
    if np.dot(q0, q1) < 0:
        q1 = -q1
    dq = (q1 - q0) / (2 * h)
    qc = np.array([q[0], -q[1], -q[2], -q[3]])
    return 2 * quat_multiply(qc, dq)[1:]


class Motion:
    rest_s = 2.0
    duration_s = 10.0
    grid_us = 1000

    def pva(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError

    def att(self, t: float) -> np.ndarray:
        raise NotImplementedError

    def truth(self, t_us: int) -> GroundTruth:
        t = t_us * 1e-6
        p, v, a = self.pva(t)
        q = self.att(t)
        return GroundTruth(t_us, p, v, q, body_rates(self.att, t), a, _Z4, _Z4, _Z4, _Z4,
                           np.full(4, 14.7), np.ones(4))


class AnalyticMotion(Motion):
    """Position given in closed form; velocity and acceleration by central differences."""

    def pos(self, t: float) -> np.ndarray:
        raise NotImplementedError

    def pva(self, t):
        h1, h2 = 1e-5, 1e-3
        p = self.pos(t)
        v = (self.pos(t + h1) - self.pos(t - h1)) / (2 * h1)
        a = (self.pos(t + h2) - 2 * p + self.pos(t - h2)) / (h2 * h2)
        return p, v, a


def _envelope(t: float, t0: float, tau: float = 2.0) -> float:
    """Quintic smoothstep 0 -> 1 (C2, so accelerations stay continuous)."""
    s = min(1.0, max(0.0, (t - t0) / tau))
    return s * s * s * (10 - 15 * s + 6 * s * s)


class HoverMotion(AnalyticMotion):
    """Hover at 10 m with +-0.4 m wander, +-40 deg slow yaw sweep and +-3 deg tilt wobble."""

    duration_s = 30.0

    def pos(self, t):
        e = _envelope(t, self.rest_s)
        return np.array([0.4 * e * math.sin(0.7 * t), 0.3 * e * math.sin(0.45 * t + 1.0),
                         -10.0 + 0.2 * e * math.sin(0.9 * t)])

    def att(self, t):
        e = _envelope(t, self.rest_s)
        return euler_to_quat(math.radians(3) * e * math.sin(1.3 * t), math.radians(3) * e * math.sin(1.1 * t + 0.5),
                             0.3 + math.radians(40) * e * math.sin(0.35 * t))


class YawSpinMotion(AnalyticMotion):
    """Hover, then the body spins up in yaw to `rate_dps` (as after a rotor loss), tilting and drifting."""

    duration_s = 16.0

    def __init__(self, rate_dps: float = 240.0, spin_start_s: float = 4.0, spin_up_s: float = 1.5):
        self.rate = math.radians(rate_dps)
        self.t_spin, self.tau = spin_start_s, spin_up_s

    def pos(self, t):
        e = _envelope(t, self.rest_s)
        d = _envelope(t, self.t_spin, 3.0)
        return np.array([0.3 * e * math.sin(0.6 * t) + 1.5 * d, 0.3 * e * math.sin(0.5 * t),
                         -10.0 + 0.5 * d + 0.1 * e * math.sin(1.2 * t)])

    def att(self, t):
        d = _envelope(t, self.t_spin, 1.0)
        _, yaw, _ = raised_cosine(t, self.t_spin, self.tau)
        return euler_to_quat(math.radians(8) * d * math.sin(2.0 * t), math.radians(6) * d * math.cos(1.7 * t),
                             self.rate * yaw)


class CoordinatedTurnMotion(Motion):
    """Accelerate north to `speed` m/s, then a coordinated `turn_deg` turn (bank from the
    centripetal acceleration, body z along minus the specific force), then straight on."""

    duration_s = 18.0

    def __init__(self, speed: float = 14.5, turn_deg: float = 120.0, turn_s: float = 2.5,
                 accel_s: float = 5.0, turn_start_s: float = 9.0, ramp_s: float = 0.6):
        self.speed, self.t_acc, self.accel_s = speed, self.rest_s, accel_s
        self.t_turn, self.ramp = turn_start_s, ramp_s
        # chi_dot = W * (rc(t_turn) - rc(t_turn + hold)): up over ramp_s, down over ramp_s,
        # the turn lasts hold + ramp_s = turn_s and its angle is W * hold
        self.hold = turn_s - ramp_s
        self.W = math.radians(turn_deg) / self.hold
        self._build_grid()

    def _heading(self, t):
        r1, i1, d1 = raised_cosine(t, self.t_turn, self.ramp)
        r2, i2, d2 = raised_cosine(t, self.t_turn + self.hold, self.ramp)
        return self.W * (i1 - i2), self.W * (r1 - r2)

    def _speed(self, t):
        r, _, d = raised_cosine(t, self.t_acc, self.accel_s)
        return self.speed * r, self.speed * d

    def _va(self, t):
        chi, chi_dot = self._heading(t)
        V, V_dot = self._speed(t)
        c, s = math.cos(chi), math.sin(chi)
        return (np.array([V * c, V * s, 0.0]),
                np.array([V_dot * c - V * chi_dot * s, V_dot * s + V * chi_dot * c, 0.0]))

    def _build_grid(self):
        dt = self.grid_us * 1e-6
        n = int(self.duration_s / dt) + 2
        p = np.array([0.0, 0.0, -10.0])
        v0, a0 = self._va(0.0)
        self._p = np.zeros((n, 3))
        for k in range(n):
            self._p[k] = p
            v1, a1 = self._va((k + 1) * dt)
            p = p + 0.5 * dt * (v0 + v1) + dt * dt / 12 * (a0 - a1)  # 4th-order trapezoid
            v0, a0 = v1, a1

    def pva(self, t):
        k = int(round(t * 1e6 / self.grid_us))
        v, a = self._va(t)
        return self._p[k].copy(), v, a

    def att(self, t):
        _, a = self._va(t)
        chi, _ = self._heading(t)
        f = a - G_N
        z = -f / np.linalg.norm(f)
        x_c = np.array([math.cos(chi), math.sin(chi), 0.0])
        y = np.cross(z, x_c)
        y /= np.linalg.norm(y)
        x = np.cross(y, z)
        return _dcm_to_quat(np.column_stack([x, y, z]))


def _dcm_to_quat(R: np.ndarray) -> np.ndarray:
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = 2 * math.sqrt(1 + tr)
        q = np.array([0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s])
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2 * math.sqrt(1 + R[i, i] - R[j, j] - R[k, k])
        q = np.zeros(4)
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    if q[0] < 0:
        q = -q
    return q / np.linalg.norm(q)


def attitude_error_deg(q_est: np.ndarray, q_true: np.ndarray) -> float:
    d = abs(float(np.dot(q_est, q_true)))
    return math.degrees(2 * math.acos(min(1.0, d)))
