"""The navigator's parameters as its core reads them (limits, take-off, land, RTL, POSCTL,
the reference's horizon; defaults = the parameters' defaults, modules/navigator/config.py
builds them from the parameter store); capped() fits them inside a degraded flight envelope."""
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
        up = max(0.5 * G * env.margin, 0.3)  # upward acceleration the thrust margin leaves
        # A descent ends in an upward acceleration too: its profile's one vertical acceleration
        # (speeding up, then braking) must fit the margin, or the stop takes the yaw authority.
        lim = replace(lim, speed_max=max(env.speed_max_m_s, 0.5), acc_hor=min(lim.acc_hor, acc),
                      acc_lat=min(lim.acc_lat, acc), v_up=min(lim.v_up, max(env.climb_max_m_s, 0.3)),
                      acc_up=min(lim.acc_up, up), acc_down=min(lim.acc_down, up))
        return replace(self, limits=lim, rtl_climb=env.climb_max_m_s > 0.05)


def agile_lateral_acc(model) -> float:
    """The agile set's lateral acceleration bound: a share of what full thrust allows sideways."""
    from flightstack.model.m4 import AGILE, N_ROTORS
    tw = N_ROTORS * AGILE.thrust_max_N / model.weight_N
    return AGILE_LATERAL_SHARE * model.g * math.sqrt(max(tw * tw - 1.0, 0.0))
