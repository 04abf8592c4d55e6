"""The navigator's modes whose setpoints come from outside: POSCTL (MANUAL_CONTROL sticks)
and OFFBOARD (SET_POSITION_TARGET_LOCAL_NED from a companion computer or a script)."""
from __future__ import annotations

import math

import numpy as np

from flightstack.lib.navigator.activities import Activity, NavContext
from flightstack.lib.navigator.refs import RefSource, VelocityRef
from flightstack.lib.rotation import wrap_pi
from flightstack.topics import ManualControl, OffboardSetpoint, SetpointType

STICK_DEADZONE = 0.1


class PosCtl(Activity):
    """POSCTL from MANUAL_CONTROL: x/y sticks = body-horizontal velocity (MPC_VEL_MANUAL),
    z = climb/descent around 0.5, r = yaw rate (MPC_MAN_Y_MAX); centred sticks brake and hold."""

    kind = SetpointType.VELOCITY

    def __init__(self, ctx: NavContext):
        super().__init__(ctx)
        p = ctx.params
        self.src = VelocityRef(ctx.p, ctx.v, p.acc_hor_max, p.limits.acc_up, p.limits.acc_down)
        self.yaw = ctx.yaw
        self._last_us = ctx.now_us
        self._throttle_up = False

    @staticmethod
    def _dz(x: float) -> float:
        x = max(-1.0, min(1.0, x))
        return 0.0 if abs(x) < STICK_DEADZONE else math.copysign((abs(x) - STICK_DEADZONE) / (1 - STICK_DEADZONE), x)

    def step_manual(self, ctx: NavContext, mc: ManualControl | None, stale: bool) -> RefSource:
        p = ctx.params
        dt = max(0.0, (ctx.now_us - self._last_us) * 1e-6)
        self._last_us = ctx.now_us
        x, y, z, r = (0.0, 0.0, 0.5, 0.0) if mc is None or stale else (mc.x, mc.y, mc.z, mc.r)
        vx, vy = self._dz(x) * p.vel_manual, self._dz(y) * p.vel_manual
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        climb = self._dz(2.0 * (z - 0.5))
        vz = -climb * (p.limits.v_up if climb > 0 else p.limits.v_down)
        self._throttle_up = climb > 0
        self.src.v_cmd = np.array([c * vx - s * vy, s * vx + c * vy, vz])
        if ctx.landed and self.grounded and not self._throttle_up:
            self.src.p, self.src.v = ctx.p.copy(), np.zeros(3)
        else:
            self.grounded = False
        self.yaw = wrap_pi(self.yaw + self._dz(r) * p.man_y_max * dt)
        self.src.advance(ctx.now_us, ctx.p, ctx.v)
        return self.src

    def idle(self, ctx):
        return ctx.landed and self.grounded and not self._throttle_up


class Offboard(Activity):
    """SET_POSITION_TARGET_LOCAL_NED: position axes where given (with velocity feed-forward),
    velocity axes anchored at the vehicle, the rest held; yaw as given, or turned at the
    given yaw rate."""

    kind = SetpointType.POSITION

    def __init__(self, ctx: NavContext):
        super().__init__(ctx)
        self._hold = ctx.p.copy()
        self.yaw = ctx.yaw
        self._sp: OffboardSetpoint | None = None
        self._p = ctx.p.copy()
        self._last_us: int | None = None
        self.src = _OffboardRef(self)

    def step_offboard(self, ctx: NavContext, sp: OffboardSetpoint | None) -> RefSource:
        dt = 0.0 if self._last_us is None else max(0.0, (ctx.now_us - self._last_us) * 1e-6)
        self._sp, self._p, self._last_us = sp, ctx.p.copy(), ctx.now_us
        if sp is not None and math.isfinite(sp.yaw_rad):
            self.yaw = sp.yaw_rad
        elif sp is not None and math.isfinite(sp.yaw_rate_rad_s):  # yaw rate: turn the yaw target
            self.yaw = wrap_pi(self.yaw + sp.yaw_rate_rad_s * dt)
        climbs = sp is not None and ((math.isfinite(sp.p_N[2]) and sp.p_N[2] < ctx.p[2] - 0.3) or
                                     (math.isfinite(sp.v_N[2]) and sp.v_N[2] < -0.1))
        if climbs:
            self.grounded = False
        self.kind = SetpointType.VELOCITY if sp is not None and not np.any(np.isfinite(sp.p_N)) \
            else SetpointType.POSITION
        return self.src


class _OffboardRef(RefSource):
    def __init__(self, owner: Offboard):
        self.o = owner

    def sample(self, t_rel):
        t = np.asarray(t_rel, dtype=float)[:, None]
        k = len(t_rel)
        sp = self.o._sp
        P = np.tile(self.o._hold, (k, 1))
        V = np.zeros((k, 3))
        if sp is not None:
            pn, vn = np.asarray(sp.p_N, float), np.asarray(sp.v_N, float)
            for i in range(3):
                v_i = vn[i] if math.isfinite(vn[i]) else 0.0
                if math.isfinite(pn[i]):
                    P[:, i] = pn[i] + v_i * t[:, 0]
                    self.o._hold[i] = pn[i]
                elif math.isfinite(vn[i]):
                    P[:, i] = self.o._p[i] + v_i * t[:, 0]
                    self.o._hold[i] = self.o._p[i]
                V[:, i] = v_i
        return P, V, np.zeros((k, 3))

    @property
    def done(self):
        return False
