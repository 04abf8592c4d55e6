"""Parameter store -> the navigator core's NavigatorParams."""
from __future__ import annotations

import math

from flightstack.lib.navigator.config import NavigatorParams, agile_lateral_acc
from flightstack.lib.trajectory.profile import TrajectoryLimits
from flightstack.params import ParamStore


def navigator_config(store: ParamStore, model=None) -> NavigatorParams:
    g = lambda n: float(store.get(n))  # noqa: E731
    config = int(store.get("M4_CONFIG")) if "M4_CONFIG" in store else 0
    acc_lat = g("M4_ACC_LAT_MAX")
    if acc_lat <= 0:
        acc_lat = g("MPC_ACC_HOR")
        if config == 1 and model is not None:
            acc_lat = agile_lateral_acc(model)
    colloc = int(store.get("M4_TRAJ_COLLOC"))
    lim = TrajectoryLimits(cruise=g("MPC_XY_CRUISE"), acc_hor=g("MPC_ACC_HOR"), jerk=g("MPC_JERK_AUTO"),
                           v_up=g("MPC_Z_V_AUTO_UP"), v_down=g("MPC_Z_V_AUTO_DN"),
                           acc_up=g("MPC_ACC_UP_MAX"), acc_down=g("MPC_ACC_DOWN_MAX"), acc_lat=acc_lat)
    return NavigatorParams(mis_takeoff_alt=g("MIS_TAKEOFF_ALT"), nav_acc_rad=g("NAV_ACC_RAD"),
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
