"""Time parametrisation of a Path within speed, acceleration and jerk limits.

1. Speed limit along the arc length: the leg's cruise speed and climb/descent limits
   (MPC_XY_CRUISE, MPC_Z_V_AUTO_UP/DN) projected on the leg direction; on a corner arc also
   sqrt(a_lat * r), the speed the lateral-acceleration limit allows.
2. Forward/backward passes with the tangential acceleration limit (MPC_ACC_HOR,
   MPC_ACC_UP/DOWN_MAX) give the time-optimal acceleration-limited speed profile.
3. A causal moving average of the speed over W = 2 a / j bounds the jerk by MPC_JERK_AUTO
   (a trapezoid's acceleration steps of at most 2a become ramps of length W). Averaging lifts
   the speed in the dips, so the limits are lowered where the smoothed speed exceeded them and
   the passes repeated (until < 1 % excess, at most eight rounds).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flightstack.lib.trajectory.path import Path

DT_GRID_S = 0.01
ARC_SPEED_LEAD = 0.6  # of v x the jerk window (see _hold_arc_speed)


@dataclass(frozen=True)
class TrajectoryLimits:
    cruise: float = 5.0  # MPC_XY_CRUISE, m/s
    acc_hor: float = 3.0  # MPC_ACC_HOR, m/s^2
    jerk: float = 4.0  # MPC_JERK_AUTO, m/s^3
    v_up: float = 3.0  # MPC_Z_V_AUTO_UP
    v_down: float = 1.5  # MPC_Z_V_AUTO_DN
    acc_up: float = 4.0  # MPC_ACC_UP_MAX
    acc_down: float = 3.0  # MPC_ACC_DOWN_MAX
    acc_lat: float = 3.0  # lateral acceleration through corners
    speed_max: float = math.inf  # hard cap on every leg's speed (the remaining envelope)


def leg_limits(u: np.ndarray, lim: TrajectoryLimits, cruise: float) -> tuple[float, float]:
    """(speed, acceleration) limits along unit direction u (NED: u_z < 0 climbs)."""
    h = math.hypot(u[0], u[1])
    v = cruise / h if h > 1e-6 else math.inf
    a = lim.acc_hor / h if h > 1e-6 else math.inf
    if u[2] < -1e-6:
        v, a = min(v, lim.v_up / -u[2]), min(a, lim.acc_up / -u[2])
    elif u[2] > 1e-6:
        v, a = min(v, lim.v_down / u[2]), min(a, lim.acc_down / u[2])
    return v, a


class TimedPath:
    """A Path with a jerk-limited speed profile, sampled on a uniform 10 ms grid."""

    def __init__(self, path: Path, limits: TrajectoryLimits, leg_speeds=None,
                 v_start: float = 0.0, v_end: float = 0.0):
        self.path, self.limits = path, limits
        n_legs = max(1, len(path.points) - 1)
        speeds = np.full(n_legs, limits.cruise) if leg_speeds is None else np.asarray(leg_speeds, float)
        self.leg_speeds = np.minimum(np.broadcast_to(speeds, (n_legs,)), limits.speed_max)
        self.v_start, self.v_end = max(0.0, float(v_start)), max(0.0, float(v_end))
        L = path.length
        if L < 1e-3:
            self.t = np.zeros(1)
            self.s = np.zeros(1)
            self.v = np.zeros(1)
            self.a = np.zeros(1)
            self.duration = 0.0
            return
        # Reversals and zero-margin corners are stops: profile each stretch between them
        # separately so the jerk filter never averages across a standstill.
        stops = sorted(float(path.vertex_s[v]) for v in range(1, len(path.points) - 1)
                       if path.corner_radius[v] == 0 and path.corner_theta[v] > 1e-3)
        bounds = [0.0] + [x for x in stops if 1e-6 < x < L - 1e-6] + [L]
        ts, ss, vs = [], [], []
        t_off = 0.0
        for k in range(len(bounds) - 1):
            sa, sb = bounds[k], bounds[k + 1]
            v0 = self.v_start if k == 0 else 0.0
            v1 = self.v_end if k == len(bounds) - 2 else 0.0
            t_f, s_f, v_f = self._stretch(sa, sb, v0, v1)
            start = 0 if k == 0 else 1
            ts.append(t_f[start:] + t_off)
            ss.append(s_f[start:] + sa)
            vs.append(v_f[start:])
            t_off += t_f[-1]
        self.t, self.s, self.v = np.concatenate(ts), np.concatenate(ss), np.concatenate(vs)
        self.a = np.gradient(self.v, DT_GRID_S) if len(self.v) > 1 else np.zeros_like(self.v)
        self.duration = float(self.t[-1])

    def _stretch(self, sa: float, sb: float, v0: float, v1: float):
        L = sb - sa
        n = int(min(6000, max(20, math.ceil(L / 0.05))))
        s_grid = np.linspace(sa, sb, n + 1)
        v_lim, a_lim = self._limits_along(s_grid)
        window = 2.0 * float(np.max(a_lim)) / max(self.limits.jerk, 1e-3)
        v_cap = self._hold_arc_speed(s_grid, v_lim, window)
        for _ in range(8):
            t_u, v_u = self._accel_limited(s_grid - sa, v_cap, a_lim, v0, v1)
            t_f, s_f, v_f = self._smooth(t_u, v_u, window, L, v0, v1)
            excess = np.interp(s_grid - sa, s_f, v_f) - v_lim
            if np.all(excess <= 0.01 * np.maximum(v_lim, 0.1)):
                break
            # Lower the cap where the smoothed speed overshot, by a little more than half the
            # excess each round: converges from above without over-slowing the corner.
            v_cap = np.maximum(v_cap - 0.6 * np.clip(excess, 0.0, None), 0.02 * v_lim)
        return t_f, s_f, v_f

    def _hold_arc_speed(self, s_grid: np.ndarray, v_lim: np.ndarray, window: float) -> np.ndarray:
        """The cap with each arc's speed held ARC_SPEED_LEAD x v W beyond both of its ends.

        The causal average runs about half a window behind the raw profile, so a raw profile
        that brakes right up to the arc still brakes inside it (braking on top of the lateral
        acceleration), and lowering the cap there makes the speed dip below the arc's limit.
        Braking that ends, and acceleration that starts, a little beyond the arc keeps the
        smoothed speed constant, at the arc's limit, all the way round."""
        cap = v_lim.copy()
        for pc in self.path.pieces:
            if not pc.is_arc:
                continue
            inside = (s_grid >= pc.s0) & (s_grid <= pc.s0 + pc.length)
            if not inside.any():
                continue
            v_arc = float(v_lim[inside].min())
            lead = ARC_SPEED_LEAD * v_arc * window
            near = (s_grid >= pc.s0 - lead) & (s_grid <= pc.s0 + pc.length + lead)
            cap[near] = np.minimum(cap[near], v_arc)
        return cap

    def _limits_along(self, s_grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        path, lim = self.path, self.limits
        idx = path.piece_index(s_grid)
        v_lim = np.empty_like(s_grid)
        a_lim = np.empty_like(s_grid)
        leg_dirs = np.diff(path.points, axis=0)
        leg_dirs /= np.linalg.norm(leg_dirs, axis=1)[:, None]
        leg_va = [leg_limits(leg_dirs[k], lim, self.leg_speeds[k]) for k in range(len(leg_dirs))]
        for j in np.unique(idx):
            pc = path.pieces[j]
            sel = idx == j
            if pc.is_arc:
                (v1, a1), (v2, a2) = leg_va[pc.leg - 1], leg_va[pc.leg]
                v_lim[sel] = min(v1, v2, math.sqrt(lim.acc_lat * pc.radius))
                a_lim[sel] = min(a1, a2)
            else:
                v_lim[sel], a_lim[sel] = leg_va[pc.leg]
        return v_lim, a_lim

    @staticmethod
    def _accel_limited(s: np.ndarray, v_lim: np.ndarray, a_lim: np.ndarray, v0: float, v1: float):
        ds = np.diff(s)
        n = len(s)
        vf = np.empty(n)
        vf[0] = v0
        # Overspeed at the start (braking plans) decays at the acceleration limit.
        brake = np.sqrt(np.maximum(0.0, v0 ** 2 - 2 * a_lim[0] * s))
        cap = np.maximum(v_lim, brake)
        for i in range(n - 1):
            vf[i + 1] = min(cap[i + 1], math.sqrt(vf[i] ** 2 + 2 * a_lim[i] * ds[i]))
        vb = vf
        vb[-1] = min(vb[-1], v1)
        for i in range(n - 2, -1, -1):
            vb[i] = min(vb[i], math.sqrt(vb[i + 1] ** 2 + 2 * a_lim[i] * ds[i]))
        vmean = np.maximum(0.5 * (vb[1:] + vb[:-1]), 1e-6)
        t = np.concatenate([[0.0], np.cumsum(ds / vmean)])
        t_u = np.arange(0.0, t[-1] + DT_GRID_S, DT_GRID_S)
        return t_u, np.interp(t_u, t, vb)

    @staticmethod
    def _smooth(t_u, v_u, window: float, L: float, v0: float, v1: float):
        n_w = max(1, int(round(window / DT_GRID_S)))
        pad = np.concatenate([np.full(n_w - 1, v0), v_u, np.full(n_w - 1, v1)])
        v_f = np.convolve(pad, np.full(n_w, 1.0 / n_w), mode="valid")
        s_f = np.concatenate([[0.0], np.cumsum(0.5 * (v_f[1:] + v_f[:-1]) * DT_GRID_S)])
        if s_f[-1] > 1e-9:
            scale = L / s_f[-1]  # padding with v_start adds distance on braking plans
            s_f, v_f = s_f * scale, v_f * scale
        t_f = np.arange(len(v_f)) * DT_GRID_S
        return t_f, s_f, v_f

    # ---- sampling -----------------------------------------------------------------------
    def state(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Arc length, speed and tangential acceleration at plan times t (s, clipped)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if self.duration <= 0:
            z = np.zeros_like(t)
            return z, z + self.v_end * 0, z
        s = np.interp(t, self.t, self.s)
        v = np.interp(t, self.t, self.v, right=self.v_end)
        a = np.interp(t, self.t, self.a, left=0.0, right=0.0)
        return s, v, a

    def sample(self, t):
        """Position, velocity and acceleration [K,3] at plan times t."""
        s, v, a = self.state(t)
        p, tan, curv = self.path.evaluate(s)
        vel = tan * v[:, None]
        acc = tan * a[:, None] + curv * (v ** 2)[:, None]
        return p, vel, acc

    def time_at(self, s_query: float) -> float:
        """First plan time at which the arc length reaches s_query."""
        if self.duration <= 0:
            return 0.0
        return float(np.interp(min(s_query, self.s[-1]), self.s, self.t))

    @property
    def end(self) -> np.ndarray:
        return self.path.points[-1].copy()
