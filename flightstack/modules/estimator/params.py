"""Estimator (EKF) parameters: PX4 ekf2 names and units where PX4 has the concept.

Noise values are per-sample standard deviations at the sensor rate (as ekf2 treats them).
Defaults match the SITL sensor models' default noise (sitl/sensors.py SensorConfig).
"""
from flightstack.params import FLOAT, INT32, Param

PARAMS = [
    # process noise
    Param("EKF2_GYR_NOISE", FLOAT, 0.003, 0.0001, 0.1, "rad/s", "Rate gyro noise for covariance prediction"),
    Param("EKF2_ACC_NOISE", FLOAT, 0.03, 0.001, 1.0, "m/s^2", "Accelerometer noise for covariance prediction"),
    Param("EKF2_GYR_B_NOISE", FLOAT, 0.0002, 0.0, 0.01, "rad/s^2", "Process noise for gyro bias prediction"),
    Param("EKF2_ACC_B_NOISE", FLOAT, 0.002, 0.0, 0.05, "m/s^3", "Process noise for accelerometer bias prediction"),
    Param("EKF2_ABL_LIM", FLOAT, 0.4, 0.0, 0.8, "m/s^2", "Accelerometer bias learning limit"),
    Param("EKF2_ABIAS_INIT", FLOAT, 0.02, 0.0, 0.5, "m/s^2", "1-sigma accelerometer bias uncertainty at switch-on"),
    # measurement noise
    Param("EKF2_GPS_P_NOISE", FLOAT, 0.05, 0.01, 10.0, "m", "Minimum GPS horizontal position noise (eph is used when larger)"),
    Param("EKF2_GPS_V_NOISE", FLOAT, 0.03, 0.01, 5.0, "m/s", "GPS velocity noise"),
    Param("EKF2_BARO_NOISE", FLOAT, 0.05, 0.01, 15.0, "m", "Barometric height noise"),
    Param("EKF2_MAG_NOISE", FLOAT, 0.002, 0.0001, 1.0, "gauss", "Magnetometer noise (heading noise = this / horizontal field)"),
    Param("EKF2_MAG_DECL", FLOAT, 4.09, -180.0, 180.0, "deg", "Magnetic declination"),
    # innovation gates (standard deviations)
    Param("EKF2_GPS_P_GATE", FLOAT, 5.0, 1.0, 20.0, "SD", "Gate size for GPS position fusion"),
    Param("EKF2_GPS_V_GATE", FLOAT, 5.0, 1.0, 20.0, "SD", "Gate size for GPS velocity fusion"),
    Param("EKF2_BARO_GATE", FLOAT, 5.0, 1.0, 20.0, "SD", "Gate size for barometric height fusion"),
    Param("EKF2_HDG_GATE", FLOAT, 3.0, 1.0, 20.0, "SD", "Gate size for magnetic heading fusion"),
    # latency not already reflected in timestamp_sample_us
    Param("EKF2_GPS_DELAY", FLOAT, 0.0, 0.0, 300.0, "ms", "GPS latency beyond the sample timestamp"),
    Param("EKF2_BARO_DELAY", FLOAT, 0.0, 0.0, 300.0, "ms", "Baro latency beyond the sample timestamp"),
    Param("EKF2_MAG_DELAY", FLOAT, 0.0, 0.0, 300.0, "ms", "Magnetometer latency beyond the sample timestamp"),
    # GPS quality needed to start using GPS
    Param("EKF2_REQ_EPH", FLOAT, 3.0, 0.5, 100.0, "m", "Required EPH to use GPS"),
    Param("EKF2_REQ_EPV", FLOAT, 5.0, 0.5, 100.0, "m", "Required EPV to use GPS"),
    Param("EKF2_REQ_NSATS", INT32, 6, 4, 12, "", "Required satellite count to use GPS"),
    # health (ours)
    Param("M4_EKF_EPH_MAX", FLOAT, 0.5, 0.1, 100.0, "m", "position_valid drops when the horizontal position std exceeds this"),
    Param("M4_EKF_EVH_MAX", FLOAT, 1.0, 0.05, 100.0, "m/s", "velocity_valid drops when the velocity std exceeds this"),
    Param("M4_EKF_EPV_MAX", FLOAT, 2.0, 0.1, 100.0, "m", "height_valid drops when the vertical position std exceeds this"),
    Param("M4_EKF_GPS_RST", FLOAT, 3.0, 0.5, 60.0, "s", "Reset position/velocity to GPS after this long of continuous GPS rejection"),
    Param("M4_EKF_ZVU_NOISE", FLOAT, 0.05, 0.005, 1.0, "m/s", "Zero-velocity observation noise while landed and at rest"),
]
