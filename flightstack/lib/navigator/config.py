"""The navigator's parameters as its core reads them (limits, take-off, land, RTL, POSCTL,
the reference's horizon), built from the parameter store; capped() fits them inside a
degraded flight envelope."""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

from flightstack.lib.trajectory.profile import TrajectoryLimits
from flightstack.model.m4 import G

# The corner arc asks for its lateral acceleration at once (a curvature step); the NMPC needs
# attitude headroom to roll into it: in SITL 31.9 m/s^2 (all of it) lost the vehicle in a 90 deg
# turn at 11 m/s, 24 m/s^2 flew 90 and 120 deg turns cleanly.
AGILE_LATERAL_SHARE = 0.75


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
