"""The estimator's tunables, one field per parameter (flightstack/modules/estimator/params.py)."""
from __future__ import annotations

from dataclasses import dataclass, fields

from flightstack.lib.ekf.filter import EkfNoise


@dataclass(frozen=True)
class EstimatorConfig:
    """Every tunable of the estimator, named after its parameter (see modules/estimator/params.py)."""

    gyr_noise: float = 0.003
    acc_noise: float = 0.03
    gyr_b_noise: float = 0.0002
    acc_b_noise: float = 0.002
    abl_lim: float = 0.4
    abias_init: float = 0.02
    gps_p_noise: float = 0.05
    gps_v_noise: float = 0.03
    baro_noise: float = 0.05
    mag_noise: float = 0.002
    mag_decl_deg: float = 4.09
    gps_p_gate: float = 5.0
    gps_v_gate: float = 5.0
    baro_gate: float = 5.0
    hdg_gate: float = 3.0
    gps_delay_ms: float = 0.0
    baro_delay_ms: float = 0.0
    mag_delay_ms: float = 0.0
    req_eph: float = 3.0
    req_epv: float = 5.0
    req_nsats: int = 6
    eph_max: float = 0.5
    evh_max: float = 1.0
    epv_max: float = 2.0
    gps_reset_s: float = 3.0
    zvu_noise: float = 0.05

    PARAM_NAMES = {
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

    @classmethod
    def from_params(cls, store) -> "EstimatorConfig":
        return cls(**{f.name: store.get(cls.PARAM_NAMES[f.name]) for f in fields(cls)})

    def noise(self) -> EkfNoise:
        return EkfNoise(gyro_noise=self.gyr_noise, accel_noise=self.acc_noise,
                        gyro_bias_noise=self.gyr_b_noise, accel_bias_noise=self.acc_b_noise,
                        accel_bias_limit=self.abl_lim)
