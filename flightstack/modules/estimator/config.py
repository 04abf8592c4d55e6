"""Parameter store -> the estimator core's EstimatorConfig: one parameter per field."""
from __future__ import annotations

from dataclasses import fields

from flightstack.lib.ekf import EstimatorConfig
from flightstack.params import ParamStore

PARAM_NAMES = {  # EstimatorConfig field -> parameter
    "gyr_noise": "EKF2_GYR_NOISE", "acc_noise": "EKF2_ACC_NOISE", "gyr_b_noise": "EKF2_GYR_B_NOISE",
    "acc_b_noise": "EKF2_ACC_B_NOISE", "abl_lim": "EKF2_ABL_LIM",
    "abias_init": "EKF2_ABIAS_INIT", "gps_p_noise": "EKF2_GPS_P_NOISE", "gps_v_noise": "EKF2_GPS_V_NOISE",
    "baro_noise": "EKF2_BARO_NOISE", "mag_noise": "EKF2_MAG_NOISE", "mag_decl_deg": "EKF2_MAG_DECL",
    "gps_p_gate": "EKF2_GPS_P_GATE", "gps_v_gate": "EKF2_GPS_V_GATE", "baro_gate": "EKF2_BARO_GATE",
    "hdg_gate": "EKF2_HDG_GATE", "gps_delay_ms": "EKF2_GPS_DELAY", "baro_delay_ms": "EKF2_BARO_DELAY",
    "mag_delay_ms": "EKF2_MAG_DELAY", "req_eph": "EKF2_REQ_EPH", "req_epv": "EKF2_REQ_EPV",
    "req_nsats": "EKF2_REQ_NSATS", "eph_max": "M4_EKF_EPH_MAX", "evh_max": "M4_EKF_EVH_MAX",
    "epv_max": "M4_EKF_EPV_MAX", "gps_reset_s": "M4_EKF_GPS_RST",
    "zvu_noise": "M4_EKF_ZVU_NOISE",
}


def estimator_config(store: ParamStore) -> EstimatorConfig:
    return EstimatorConfig(**{f.name: store.get(PARAM_NAMES[f.name]) for f in fields(EstimatorConfig)})
