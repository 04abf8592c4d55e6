"""Parameter store -> lib config for the mixer module."""
from __future__ import annotations

import numpy as np

from flightstack.lib.allocation.allocator import AllocatorConfig
from flightstack.lib.allocation.mixer import MixerConfig
from flightstack.lib.allocation.motor_output import PwmConfig
from flightstack.lib.rate_control.rate_control import RateControlConfig
from flightstack.params import ParamStore

_AXES = ("ROLL", "PITCH", "YAW")


def mixer_config(p: ParamStore) -> MixerConfig:
    g = p.get
    rate = RateControlConfig(
        k_p=np.array([g(f"MC_{a}RATE_P") for a in _AXES], dtype=float),
        k_i=np.array([g(f"MC_{a}RATE_I") for a in _AXES], dtype=float),
        k_d=np.array([g(f"MC_{a}RATE_D") for a in _AXES], dtype=float),
        k_ff=np.array([g(f"MC_{a}RATE_FF") for a in _AXES], dtype=float),
        int_lim_Nm=np.array([g("MC_RR_INT_LIM"), g("MC_PR_INT_LIM"), g("MC_YR_INT_LIM")], dtype=float),
        d_cutoff_hz=float(g("MC_DTERM_CUTOFF")),
        aw_threshold_Nm=float(g("M4_RATE_AW_THR")))
    alloc = AllocatorConfig(
        w_roll_pitch=float(g("M4_CA_W_RP")), w_collective=float(g("M4_CA_W_THR")),
        w_yaw=float(g("M4_CA_W_YAW")), w_lateral=float(g("M4_CA_W_LAT")),
        w_regulariser=float(g("M4_CA_W_REG")), eps=float(g("M4_CA_EPS")),
        max_iter=int(g("M4_CA_MAX_ITER")), time_limit_s=float(g("M4_CA_TLIM")))
    pwm = PwmConfig(float(g("PWM_MAIN_MIN")), float(g("PWM_MAIN_MAX")), float(g("PWM_MAIN_DISARM")))
    return MixerConfig(alloc, rate, pwm, failure_mode=int(g("CA_FAILURE_MODE")),
                       eta_min=float(g("M4_CA_ETA_MIN")), probe_thrust_N=float(g("M4_CA_PROBE_T")))
