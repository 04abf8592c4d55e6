"""The estimator's tunables, one field per parameter (flightstack/modules/estimator/params.py;
modules/estimator/config.py builds them from the parameter store)."""
from __future__ import annotations

from dataclasses import dataclass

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

    def noise(self) -> EkfNoise:
        return EkfNoise(gyro_noise=self.gyr_noise, accel_noise=self.acc_noise,
                        gyro_bias_noise=self.gyr_b_noise, accel_bias_noise=self.acc_b_noise,
                        accel_bias_limit=self.abl_lim)
