"""What the navigator does in each automatic mode (PX4 navigator "modes": Takeoff, Loiter,
Land, RTL; POSCTL and OFFBOARD, whose setpoints come from outside, are in external.py). Each
activity owns a RefSource; `idle(ctx)` says whether it wants the motors at idle on the ground
(PX4 setpoint type IDLE)."""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from flightstack.lib.geo import LocalProjection
from flightstack.lib.navigator.config import NavigatorParams
from flightstack.lib.navigator.refs import BrakeRef, DescentRef, HoldRef, RefSource, plan
from flightstack.topics import HomePosition, SetpointType

BRAKE_MIN_SPEED = 0.3
HOLD_REANCHOR_M = 0.5  # a brake that ends farther than this from its plan holds where it stopped


@dataclass
class NavContext:
    now_us: int
    p: np.ndarray
    v: np.ndarray
    yaw: float
    landed: bool
    armed: bool
    home: HomePosition | None
    home_p: np.ndarray  # NED of home (the origin when there is no home)
    params: NavigatorParams
    origin: LocalProjection

    @property
    def height(self) -> float:
        return float(self.home_p[2] - self.p[2])

    def land_speed(self, z: float) -> float:
        """PX4 land speed schedule: MPC_Z_V_AUTO_DN above MPC_LAND_ALT1, MPC_LAND_SPEED below ALT2."""
        p = self.params
        h = self.home_p[2] - z
        hi, lo = max(p.land_alt1, p.land_alt2), min(p.land_alt1, p.land_alt2)
        v_dn, v_land = p.limits.v_down, min(p.land_speed, p.limits.v_down)
        if h >= hi:
            return v_dn
        if h <= lo or hi - lo < 1e-6:
            return v_land
        return v_land + (v_dn - v_land) * (h - lo) / (hi - lo)


class Activity:
    kind = SetpointType.POSITION
    landing = False
    finished = False
    grounded = False  # created on the ground: stays at idle there

    def __init__(self, ctx: NavContext):
        self.grounded = ctx.landed
        self.src: RefSource = HoldRef(ctx.p)
        self.yaw: float = math.nan  # fixed yaw target, NaN = the navigator's yaw policy
        self.follows_path = False  # yaw may follow the path (MPC_YAW_MODE)

    def step(self, ctx: NavContext) -> RefSource:
        return self.src

    def idle(self, ctx: NavContext) -> bool:
        return ctx.landed and self.grounded


def hold_or_brake(ctx: NavContext) -> RefSource:
    if float(np.linalg.norm(ctx.v)) > BRAKE_MIN_SPEED:
        return BrakeRef(ctx.p, ctx.v, ctx.now_us, ctx.params.limits)
    return HoldRef(ctx.p)


class Takeoff(Activity):
    kind = SetpointType.TAKEOFF

    def __init__(self, ctx: NavContext, target_z: float, xy=None):
        super().__init__(ctx)
        p = ctx.params
        self.grounded = False
        xy = np.array(ctx.p[:2] if xy is None or not np.all(np.isfinite(xy)) else xy, dtype=float)
        self.target = np.array([xy[0], xy[1], target_z])
        lim = replace(p.limits, v_up=min(p.limits.v_up, p.tko_speed))
        if ctx.p[2] - target_z <= p.nav_mc_alt_rad:  # already at or above it
            self.finished = True
            self.src = hold_or_brake(ctx)
        else:
            pts = [ctx.p.copy(), [ctx.p[0], ctx.p[1], target_z]]
            if np.linalg.norm(xy - ctx.p[:2]) > 0.1:
                pts.append(self.target)
            self.src = plan(pts, lim, ctx.now_us, margins=0.5, lag_max_m=p.lag_max)

    def step(self, ctx):
        self.src.advance(ctx.now_us, ctx.p, ctx.v)
        if not self.finished and abs(ctx.p[2] - self.target[2]) <= ctx.params.nav_mc_alt_rad and \
                np.linalg.norm(ctx.p[:2] - self.target[:2]) <= ctx.params.nav_acc_rad:
            self.finished = True
        if self.finished:
            self.kind = SetpointType.LOITER
        return self.src

    def idle(self, ctx):
        return False


class Loiter(Activity):
    kind = SetpointType.LOITER

    def __init__(self, ctx: NavContext, hold_point=None):
        super().__init__(ctx)
        self.src = HoldRef(hold_point) if hold_point is not None else hold_or_brake(ctx)
        self._repositioning = False
        self.target: np.ndarray | None = None  # where a reposition is flying to, until there

    def reposition(self, ctx: NavContext, target: np.ndarray, speed: float, yaw: float) -> None:
        """DO_REPOSITION: fly to target (NaN axes keep the current value) and hold there."""
        tgt = np.where(np.isfinite(target), target, ctx.p)
        lim = ctx.params.limits
        if math.isfinite(speed) and speed > 0:
            lim = replace(lim, cruise=speed)
        self.src = plan([ctx.p.copy(), tgt], lim, ctx.now_us, lag_max_m=ctx.params.lag_max)
        self.yaw = yaw if math.isfinite(yaw) else math.nan
        self.follows_path = not math.isfinite(yaw)
        self.kind = SetpointType.POSITION
        self._repositioning = True
        self.target = tgt
        self.grounded = False

    def step(self, ctx):
        self.src.advance(ctx.now_us, ctx.p, ctx.v)
        src = self.src
        if isinstance(src, BrakeRef) and src.done and float(np.linalg.norm(ctx.v)) < BRAKE_MIN_SPEED and \
                float(np.linalg.norm(ctx.p[:2] - src.end[:2])) > HOLD_REANCHOR_M:
            # Stopped past the planned point (a vehicle that just lost a rotor brakes slower than
            # planned): hold where it came to rest rather than fly back, at the planned altitude.
            self.src = HoldRef(np.array([ctx.p[0], ctx.p[1], src.end[2]]))
        if self._repositioning and self.src.done:
            self.kind = SetpointType.LOITER
            self.follows_path = False
            self.target = None
        return self.src


class Land(Activity):
    """Brake (or fly to the given horizontal position), then descend until the land detector
    says landed."""

    kind = SetpointType.LAND
    landing = True

    def __init__(self, ctx: NavContext, xy=None):
        super().__init__(ctx)
        self._approach = None
        if xy is not None and np.all(np.isfinite(xy)) and np.linalg.norm(np.asarray(xy) - ctx.p[:2]) > 0.5:
            self._approach = plan([ctx.p.copy(), [xy[0], xy[1], ctx.p[2]]], ctx.params.limits, ctx.now_us,
                                  lag_max_m=ctx.params.lag_max)
            self.src = self._approach
            self.kind = SetpointType.POSITION
            self.follows_path = True
        else:
            self._start_descent(ctx, hold_or_brake(ctx) if not self.grounded else HoldRef(ctx.p))

    def _start_descent(self, ctx, horizontal: RefSource) -> None:
        self.src = DescentRef(horizontal, ctx.p[2], ctx.v[2], ctx.land_speed, ctx.params.limits.acc_down)
        self.kind = SetpointType.LAND
        self.follows_path = False
        self._descending = True

    def step(self, ctx):
        self.src.advance(ctx.now_us, ctx.p, ctx.v)
        if self._approach is not None and self.src is self._approach and self._approach.done and \
                np.linalg.norm(ctx.p[:2] - self._approach.end[:2]) <= ctx.params.nav_acc_rad:
            self._start_descent(ctx, HoldRef(self._approach.end))
        if ctx.landed and self.src is not self._approach:
            self.finished = True
        return self.src

    def idle(self, ctx):
        return ctx.landed and (self.finished or self.grounded)


class Rtl(Activity):
    """PX4 RTL: climb to the return altitude, fly home, descend to RTL_DESCEND_ALT, wait
    RTL_LAND_DELAY (-1: forever), land. The return altitude is RTL_RETURN_ALT, lowered inside
    the RTL_CONE_ANG cone above home (not below RTL_DESCEND_ALT), never below the current one."""

    kind = SetpointType.POSITION

    def __init__(self, ctx: NavContext):
        super().__init__(ctx)
        p = ctx.params
        self.phase = "return"
        self._land: Land | None = None
        self._wait_until_us: int | None = None
        home = ctx.home_p
        h_ret = p.rtl_return_alt
        if 0 < p.rtl_cone_ang < 90:
            dist = float(np.hypot(*(ctx.p[:2] - home[:2])))
            h_cone = dist / math.tan(math.radians(p.rtl_cone_ang))
            h_ret = max(min(h_ret, h_cone), min(p.rtl_descend_alt, h_ret))
        h_ret = max(h_ret, ctx.height) if p.rtl_climb else ctx.height
        h_desc = min(p.rtl_descend_alt, h_ret)
        z_ret, z_desc = home[2] - h_ret, home[2] - h_desc
        pts = [ctx.p.copy(), [ctx.p[0], ctx.p[1], z_ret], [home[0], home[1], z_ret], [home[0], home[1], z_desc]]
        self.descend_point = np.array(pts[-1])
        if self.grounded:
            self.src = HoldRef(ctx.p)
            self.finished = True
            return
        self.src = plan(pts, p.limits, ctx.now_us, margins=min(1.0, p.nav_acc_rad / 2), lag_max_m=p.lag_max)
        self.follows_path = True

    def step(self, ctx):
        p = ctx.params
        if self.phase == "return":
            self.src.advance(ctx.now_us, ctx.p, ctx.v)
            if self.src.done and np.linalg.norm(ctx.p[:2] - self.descend_point[:2]) <= p.nav_acc_rad:
                self.phase, self.kind, self.follows_path = "wait", SetpointType.LOITER, False
                self._wait_until_us = ctx.now_us + int(max(p.rtl_land_delay, 0.0) * 1e6)
        if self.phase == "wait":
            if p.rtl_land_delay >= 0 and ctx.now_us >= self._wait_until_us:
                self.phase = "land"
                self._land = Land(ctx)
                self._land.src = DescentRef(HoldRef(self.descend_point), ctx.p[2], ctx.v[2], ctx.land_speed,
                                            p.limits.acc_down)
                self.kind, self.landing = SetpointType.LAND, True
            else:
                return self.src
        if self.phase == "land":
            self.src = self._land.step(ctx)
            self.finished = self._land.finished
        return self.src

    def idle(self, ctx):
        return ctx.landed and (self.finished or self.grounded)

