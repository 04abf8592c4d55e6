"""Parameter store -> the failure detector core's FailureDetectorConfig."""
from __future__ import annotations

from flightstack.lib.failure_detector.attitude_check import AttitudeCheckConfig
from flightstack.lib.failure_detector.effectiveness_estimator import EstimatorConfig
from flightstack.lib.failure_detector.failure_detector import FailureDetectorConfig
from flightstack.lib.failure_detector.isolation import IsolationConfig
from flightstack.lib.failure_detector.sudden_loss import SuddenLossConfig
from flightstack.lib.failure_detector.wind import WindConfig
from flightstack.params import ParamStore


def failure_detector_config(p: ParamStore) -> FailureDetectorConfig:
    g = p.get
    est = EstimatorConfig(lpf_hz=float(g("M4_FD_LPF")), q_per_sqrt_s=float(g("M4_FD_Q")),
                          sigma_torque_Nm=float(g("M4_FD_SIG_TAU")), sigma_force_N=float(g("M4_FD_SIG_F")),
                          gyro_noise_rad_s=float(g("EKF2_GYR_NOISE")), accel_noise_m_s2=float(g("EKF2_ACC_NOISE")),
                          raw_noise_scale=float(g("M4_FD_RAW_NSE")), drag=bool(g("M4_FD_DRAG_EN")))
    sudden = SuddenLossConfig(g_min=float(g("M4_FD_SUD_G")), loss_min=float(g("M4_FD_SUD_MIN")))
    iso = IsolationConfig(threshold=float(g("M4_FD_EFF_THR")), trigger_s=float(g("M4_FD_TTRI")),
                          clear_s=float(g("M4_FD_CLR_T")), confidence_k=float(g("M4_FD_FLAG_K")))
    att = AttitudeCheckConfig(float(g("FD_FAIL_R")), float(g("FD_FAIL_P")),
                              float(g("FD_FAIL_R_TTRI")), float(g("FD_FAIL_P_TTRI")))
    wind = WindConfig(enabled=bool(g("M4_FD_WIND_EN")), q_m_s_per_sqrt_s=float(g("M4_FD_WIND_Q")),
                      sigma_force_N=float(g("M4_FD_WIND_SIG")))
    return FailureDetectorConfig(est, iso, att, sudden, wind=wind, act_enabled=bool(g("FD_ACT_EN")),
                                 min_thrust_to_weight=float(g("M4_FD_MIN_TW")),
                                 min_judged_thrust_N=float(g("M4_FD_OBS_T")),
                                 sudden_enabled=bool(g("M4_FD_SUD_EN")),
                                 sudden_flag_min=float(g("M4_FD_SUD_FLAG")))
