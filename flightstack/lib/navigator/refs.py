"""Reference sources: each samples position, velocity and acceleration [K,3] at times t_rel
(seconds from now) for the ReferenceTrajectory. They are advanced once per navigator cycle."""
from __future__ import annotations

import math

import numpy as np

from flightstack.lib.trajectory.profile import TimedPath, TrajectoryLimits

IDLE_PRESS_M = 1.0  # on the ground the reference sits this far below the vehicle: no thrust
DESCENT_LEAD_M = 1.0  # a landing reference never runs further than this below the vehicle


class RefSource:
    def advance(self, now_us: int, p: np.ndarray, v: np.ndarray) -> None:
        pass

    def sample(self, t_rel: np.ndarray):  # -> (p, v, a), each [K, 3]
        raise NotImplementedError

    @property
    def done(self) -> bool:
        return True

    @property
    def end(self) -> np.ndarray:
        return self.sample(np.array([1e6]))[0][0]


class HoldRef(RefSource):
    def __init__(self, p):
        self.p = np.array(p, dtype=float)

    def sample(self, t_rel):
        k = len(t_rel)
        return np.tile(self.p, (k, 1)), np.zeros((k, 3)), np.zeros((k, 3))

    @property
    def end(self):
        return self.p.copy()


class IdleRef(RefSource):
    """Landed and not taking off: hold the ground position, pressed down (PX4 setpoint IDLE)."""

    def __init__(self, p):
        self.p = np.array(p, dtype=float)

    def advance(self, now_us, p, v):
        self.p = np.array(p, dtype=float)

    def sample(self, t_rel):
        k = len(t_rel)
        q = self.p + np.array([0.0, 0.0, IDLE_PRESS_M])
        return np.tile(q, (k, 1)), np.zeros((k, 3)), np.zeros((k, 3))


class PlanRef(RefSource):
    """A TimedPath on its own clock: the clock slows, then stops, while the vehicle lags the
    reference by more than lag_max metres, so the reference never runs away."""

    def __init__(self, timed: TimedPath, now_us: int, lag_max_m: float = 3.0):
        self.tp = timed
        self.tau = 0.0
        self._last_us = now_us
        self.lag_max = lag_max_m

    def advance(self, now_us, p, v):
        dt = max(0.0, (now_us - self._last_us) * 1e-6)
        self._last_us = now_us
        p_ref = self.tp.sample(np.array([self.tau]))[0][0]
        err = float(np.linalg.norm(np.asarray(p) - p_ref))
        rate = 1.0 if err <= self.lag_max else max(0.0, 1.0 - (err - self.lag_max) / self.lag_max)
        self.tau = min(self.tau + dt * rate, self.tp.duration)

    def sample(self, t_rel):
        return self.tp.sample(self.tau + np.asarray(t_rel))

    @property
    def done(self):
        return self.tau >= self.tp.duration

    @property
    def s_now(self) -> float:
        return float(self.tp.state(np.array([self.tau]))[0][0])

    @property
    def end(self):
        return self.tp.end


class BrakeRef(RefSource):
    """Stop from the current velocity along a smoothstep speed profile v0 (1 - 3 tau^2 + 2 tau^3),
    T long enough for the acceleration (1.5 v0 / T) and jerk (6 v0 / T^2) limits."""

    def __init__(self, p0, v0, now_us: int, lim: TrajectoryLimits):
        self.p0 = np.array(p0, dtype=float)
        self.v0 = np.array(v0, dtype=float)
        self.t0_us = now_us
        vh, vz = math.hypot(self.v0[0], self.v0[1]), abs(self.v0[2])
        a_z = lim.acc_down if self.v0[2] > 0 else lim.acc_up
        speed = float(np.linalg.norm(self.v0))
        self.T = max(1.5 * vh / lim.acc_hor, 1.5 * vz / a_z, math.sqrt(6 * speed / max(lim.jerk, 1e-3)), 0.2)
        self._now_us = now_us

    def advance(self, now_us, p, v):
        self._now_us = now_us

    def sample(self, t_rel):
        t = (self._now_us - self.t0_us) * 1e-6 + np.asarray(t_rel, dtype=float)
        tau = np.clip(t / self.T, 0.0, 1.0)[:, None]
        p = self.p0 + self.v0 * self.T * (tau - tau ** 3 + 0.5 * tau ** 4)
        v = self.v0 * (1 - 3 * tau ** 2 + 2 * tau ** 3)
        a = self.v0 * (-6 * tau + 6 * tau ** 2) / self.T
        return p, v, a

    @property
    def done(self):
        return (self._now_us - self.t0_us) * 1e-6 >= self.T

    @property
    def end(self):
        return self.p0 + 0.5 * self.v0 * self.T


class DescentRef(RefSource):
    """Land: descend at speed_fn(height) with the downward acceleration limit, over the
    horizontal reference of `horizontal` (a brake or a hold), never more than
    DESCENT_LEAD_M below the vehicle (so on the ground it presses down without winding up)."""

    def __init__(self, horizontal: RefSource, z0: float, vz0: float, speed_fn, acc_down: float):
        self.h = horizontal
        self.z = float(z0)
        self.vz = max(0.0, float(vz0))
        self.speed_fn = speed_fn
        self.acc = acc_down
        self._last_us: int | None = None
        self._z_vehicle = float(z0)

    def advance(self, now_us, p, v):
        self.h.advance(now_us, p, v)
        dt = 0.0 if self._last_us is None else max(0.0, (now_us - self._last_us) * 1e-6)
        self._last_us = now_us
        self._z_vehicle = float(p[2])
        target = self.speed_fn(float(p[2]))
        self.vz = min(target, self.vz + self.acc * dt)
        self.z = min(self.z + self.vz * dt, self._z_vehicle + DESCENT_LEAD_M)

    def sample(self, t_rel):
        t_rel = np.asarray(t_rel, dtype=float)
        p, v, a = self.h.sample(t_rel)
        target = self.speed_fn(self._z_vehicle)
        vz = np.minimum(target, self.vz + self.acc * t_rel)
        dt = np.diff(t_rel, prepend=t_rel[0])
        z = self.z + np.cumsum(0.5 * (vz + np.concatenate([[vz[0]], vz[:-1]])) * dt)
        p[:, 2] = z
        v[:, 2] = vz
        a[:, 2] = np.gradient(vz, t_rel) if len(t_rel) > 1 else 0.0
        return p, v, a

    @property
    def done(self):
        return False


class VelocityRef(RefSource):
    """POSCTL / velocity offboard: a reference state that follows a commanded velocity within
    acceleration limits; the horizon extrapolates the same command."""

    def __init__(self, p, v, acc_hor: float, acc_up: float, acc_down: float, leash_m: float = 2.0):
        self.p = np.array(p, dtype=float)
        self.v = np.array(v, dtype=float)
        self.v_cmd = np.zeros(3)
        self.acc = (acc_hor, acc_up, acc_down)
        self.leash = leash_m
        self._last_us: int | None = None

    def _step_v(self, v, dt):
        dv = self.v_cmd - v
        h = np.linalg.norm(dv[:2])
        if h > self.acc[0] * dt:
            dv[:2] *= self.acc[0] * dt / h
        lim_z = self.acc[1] if dv[2] < 0 else self.acc[2]
        dv[2] = max(-lim_z * dt, min(lim_z * dt, dv[2]))
        return v + dv

    def advance(self, now_us, p, v):
        dt = 0.0 if self._last_us is None else max(0.0, (now_us - self._last_us) * 1e-6)
        self._last_us = now_us
        self.v = self._step_v(self.v.copy(), dt)
        self.p = self.p + self.v * dt
        off = self.p - np.asarray(p, dtype=float)  # keep the reference on a leash
        n = np.linalg.norm(off)
        if n > self.leash:
            self.p = np.asarray(p, dtype=float) + off * self.leash / n

    def sample(self, t_rel):
        t_rel = np.asarray(t_rel, dtype=float)
        k = len(t_rel)
        P, V = np.zeros((k, 3)), np.zeros((k, 3))
        p, v = self.p.copy(), self.v.copy()
        prev = t_rel[0]
        for i, t in enumerate(t_rel):
            dt = t - prev
            prev = t
            v_new = self._step_v(v.copy(), dt)
            p = p + 0.5 * (v + v_new) * dt
            v = v_new
            P[i], V[i] = p, v
        A = np.gradient(V, t_rel, axis=0) if k > 1 else np.zeros((k, 3))
        return P, V, A

    @property
    def done(self):
        return False


def plan(points, lim: TrajectoryLimits, now_us: int, margins=None, leg_speeds=None,
         lag_max_m: float = 3.0) -> PlanRef:
    from flightstack.lib.trajectory.path import Path  # local: keeps this module light to import
    return PlanRef(TimedPath(Path(points, margins), lim, leg_speeds), now_us, lag_max_m)
