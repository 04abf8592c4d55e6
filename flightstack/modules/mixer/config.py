"""Parameter store -> lib configs for the mixer and failure-detector modules."""
from __future__ import annotations

import numpy as np

from flightstack.lib.allocation.allocator import AllocatorConfig
from flightstack.lib.allocation.mixer import MixerConfig
from flightstack.lib.allocation.motor_output import PwmConfig
from flightstack.lib.failure_detector.attitude_check import AttitudeCheckConfig
from flightstack.lib.failure_detector.effectiveness_estimator import EstimatorConfig
from flightstack.lib.failure_detector.failure_detector import FailureDetectorConfig
from flightstack.lib.failure_detector.isolation import IsolationConfig
from flightstack.lib.failure_detector.sudden_loss import SuddenLossConfig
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


def failure_detector_config(p: ParamStore) -> FailureDetectorConfig:
    g = p.get
    est = EstimatorConfig(lpf_hz=float(g("M4_FD_LPF")), q_per_sqrt_s=float(g("M4_FD_Q")),
                          sigma_torque_Nm=float(g("M4_FD_SIG_TAU")), sigma_force_N=float(g("M4_FD_SIG_F")),
                          gyro_noise_rad_s=float(g("EKF2_GYR_NOISE")), accel_noise_m_s2=float(g("EKF2_ACC_NOISE")),
                          raw_noise_scale=float(g("M4_FD_RAW_NSE")))
    sudden = SuddenLossConfig(g_min=float(g("M4_FD_SUD_G")), loss_min=float(g("M4_FD_SUD_MIN")))
    iso = IsolationConfig(threshold=float(g("M4_FD_EFF_THR")), trigger_s=float(g("M4_FD_TTRI")),
                          clear_s=float(g("M4_FD_CLR_T")), confidence_k=float(g("M4_FD_FLAG_K")))
    att = AttitudeCheckConfig(float(g("FD_FAIL_R")), float(g("FD_FAIL_P")),
                              float(g("FD_FAIL_R_TTRI")), float(g("FD_FAIL_P_TTRI")))
    return FailureDetectorConfig(est, iso, att, sudden, act_enabled=bool(g("FD_ACT_EN")),
                                 min_thrust_to_weight=float(g("M4_FD_MIN_TW")),
                                 min_judged_thrust_N=float(g("M4_FD_OBS_T")),
                                 sudden_enabled=bool(g("M4_FD_SUD_EN")))
