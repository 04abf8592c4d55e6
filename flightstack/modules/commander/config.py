"""Parameter store -> the commander core's CommanderParams."""
from __future__ import annotations

import math

from flightstack.lib.commander.config import CommanderParams
from flightstack.lib.commander.failsafe import FailsafeParams
from flightstack.lib.commander.land_detector import LandDetectorParams
from flightstack.lib.commander.preflight import PreflightParams
from flightstack.params import ParamStore


def commander_config(store: ParamStore) -> CommanderParams:
    g = store.get
    return CommanderParams(
        failsafe=FailsafeParams(nav_dll_act=int(g("NAV_DLL_ACT")), nav_rcl_act=int(g("NAV_RCL_ACT")),
                                com_low_bat_act=int(g("COM_LOW_BAT_ACT")), gf_action=int(g("GF_ACTION")),
                                com_act_fail_act=int(g("COM_ACT_FAIL_ACT")),
                                com_obl_rc_act=int(g("COM_OBL_RC_ACT")),
                                cbrk_flightterm=int(g("CBRK_FLIGHTTERM")),
                                com_fail_act_t=float(g("COM_FAIL_ACT_T"))),
        preflight=PreflightParams(com_arm_bat_min=float(g("COM_ARM_BAT_MIN")),
                                  nav_dll_act=int(g("NAV_DLL_ACT")), gf_action=int(g("GF_ACTION"))),
        land=LandDetectorParams(z_vel_max=float(g("LNDMC_Z_VEL_MAX")), xy_vel_max=float(g("LNDMC_XY_VEL_MAX")),
                                rot_max_rad_s=math.radians(float(g("LNDMC_ROT_MAX"))),
                                trig_time_s=float(g("LNDMC_TRIG_TIME")),
                                low_thrust_ratio=float(g("LNDMC_LOW_T_THR"))),
        com_dl_loss_t=float(g("COM_DL_LOSS_T")), sim_speed=float(g("SIM_SPEED")), com_of_loss_t=float(g("COM_OF_LOSS_T")),
        com_rc_loss_t=float(g("COM_RC_LOSS_T")), com_disarm_land=float(g("COM_DISARM_LAND")),
        com_disarm_prflt=float(g("COM_DISARM_PRFLT")), com_lkdown_tko=float(g("COM_LKDOWN_TKO")),
        bat_low_thr=float(g("BAT_LOW_THR")), bat_crit_thr=float(g("BAT_CRIT_THR")),
        bat_emergen_thr=float(g("BAT_EMERGEN_THR")), gf_max_hor_dist=float(g("GF_MAX_HOR_DIST")),
        gf_max_ver_dist=float(g("GF_MAX_VER_DIST")), sys_failure_en=int(g("SYS_FAILURE_EN")),
        fail_slow_loss=float(g("M4_FAIL_SLOW_FR")),
    )
