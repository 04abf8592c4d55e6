"""What the navigator does in each mode (PX4 navigator "modes": Takeoff, Loiter, Land, RTL,
plus the POSCTL and OFFBOARD setpoint sources). Each activity owns a RefSource; `idle(ctx)`
says whether it wants the motors at idle on the ground (PX4 setpoint type IDLE)."""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from flightstack.lib.geo import LocalProjection
from flightstack.lib.navigator.refs import (BrakeRef, DescentRef, HoldRef, RefSource, VelocityRef,
                                            plan)
from flightstack.lib.rotation import wrap_pi
from flightstack.lib.trajectory.profile import TrajectoryLimits
from flightstack.model.m4 import G
from flightstack.topics import HomePosition, ManualControl, OffboardSetpoint, SetpointType

BRAKE_MIN_SPEED = 0.3
# The corner arc asks for its lateral acceleration at once (a curvature step); the NMPC needs
# attitude headroom to roll into it: in SITL 31.9 m/s^2 (all of it) lost the vehicle in a 90 deg
# turn at 11 m/s, 24 m/s^2 flew 90 and 120 deg turns cleanly.
AGILE_LATERAL_SHARE = 0.75
STICK_DEADZONE = 0.1


@dataclass(frozen=True)
class NavigatorParams:
    mis_takeoff_alt: float = 2.5
    nav_acc_rad: float = 2.0
    nav_mc_alt_rad: float = 0.8
    rtl_return_alt: float = 60.0
    rtl_descend_alt: float = 30.0
    rtl_land_delay: float = 0.0
    rtl_cone_ang: float = 45.0
    limits: TrajectoryLimits = TrajectoryLimits()
    tko_speed: float = 1.5
    land_speed: float = 0.7
    land_alt1: float = 10.0
    land_alt2: float = 5.0
    yaw_mode: int = 0
    yawrate_max: float = math.radians(45.0)
    vel_manual: float = 10.0
    acc_hor_max: float = 5.0
    man_y_max: float = math.radians(150.0)
    horizon_s: float = 2.0
    dt_s: float = 0.05
    collocation: bool = False
    collocation_s: float = 1.0
    lag_max: float = 3.0
    rtl_climb: bool = True  # False: the envelope leaves no margin to climb, RTL returns level

    def capped(self, env) -> "NavigatorParams":
        """These limits inside a degraded FlightEnvelope (None or healthy: unchanged)."""
        if env is None or not env.degraded:
            return self
        lim = self.limits
        acc = max(env.acc_hor_max_m_s2, 0.3)
        lim = replace(lim, speed_max=max(env.speed_max_m_s, 0.5), acc_hor=min(lim.acc_hor, acc),
                      acc_lat=min(lim.acc_lat, acc), v_up=min(lim.v_up, max(env.climb_max_m_s, 0.3)),
                      acc_up=min(lim.acc_up, max(0.5 * G * env.margin, 0.3)))
        return replace(self, limits=lim, rtl_climb=env.climb_max_m_s > 0.05)

    @classmethod
    def from_store(cls, store, model=None) -> "NavigatorParams":
        g = lambda n: float(store.get(n))  # noqa: E731
        config = int(store.get("M4_CONFIG")) if "M4_CONFIG" in store else 0
        acc_lat = g("M4_ACC_LAT_MAX")
        if acc_lat <= 0:
            acc_lat = g("MPC_ACC_HOR")
            if config == 1 and model is not None:  # agile: a share of what full thrust allows sideways
                from flightstack.model.m4 import AGILE, N_ROTORS
                tw = N_ROTORS * AGILE.thrust_max_N / model.weight_N
                acc_lat = AGILE_LATERAL_SHARE * model.g * math.sqrt(max(tw * tw - 1.0, 0.0))
        colloc = int(store.get("M4_TRAJ_COLLOC"))
        lim = TrajectoryLimits(cruise=g("MPC_XY_CRUISE"), acc_hor=g("MPC_ACC_HOR"), jerk=g("MPC_JERK_AUTO"),
                               v_up=g("MPC_Z_V_AUTO_UP"), v_down=g("MPC_Z_V_AUTO_DN"),
                               acc_up=g("MPC_ACC_UP_MAX"), acc_down=g("MPC_ACC_DOWN_MAX"), acc_lat=acc_lat)
        return cls(mis_takeoff_alt=g("MIS_TAKEOFF_ALT"), nav_acc_rad=g("NAV_ACC_RAD"),
                   nav_mc_alt_rad=g("NAV_MC_ALT_RAD"), rtl_return_alt=g("RTL_RETURN_ALT"),
                   rtl_descend_alt=g("RTL_DESCEND_ALT"), rtl_land_delay=g("RTL_LAND_DELAY"),
                   rtl_cone_ang=g("RTL_CONE_ANG"), limits=lim,
                   tko_speed=g("MPC_TKO_SPEED"), land_speed=g("MPC_LAND_SPEED"), land_alt1=g("MPC_LAND_ALT1"),
                   land_alt2=g("MPC_LAND_ALT2"), yaw_mode=int(store.get("MPC_YAW_MODE")),
                   yawrate_max=math.radians(g("MPC_YAWRAUTO_MAX")), vel_manual=g("MPC_VEL_MANUAL"),
                   acc_hor_max=g("MPC_ACC_HOR_MAX"), man_y_max=math.radians(g("MPC_MAN_Y_MAX")),
                   horizon_s=g("M4_TRAJ_HORIZON"), dt_s=g("M4_TRAJ_DT"),
                   collocation=colloc == 1 or (colloc == 2 and config == 1), collocation_s=g("M4_TRAJ_COLL_T"),
                   lag_max=g("M4_TRAJ_LAG_MAX"))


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
