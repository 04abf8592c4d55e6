"""Commander, failsafe and land-detector parameters (PX4 names and defaults)."""
from flightstack.params import FLOAT, INT32, Param

PARAMS = [
    # arming
    Param("COM_ARM_BAT_MIN", FLOAT, 0.15, 0.0, 0.9, "", "Minimum battery remaining (0..1) to arm"),
    Param("COM_DISARM_LAND", FLOAT, 2.0, -1.0, 20.0, "s", "Auto-disarm this long after landing (<= 0 off)"),
    Param("COM_DISARM_PRFLT", FLOAT, 10.0, -1.0, 20.0, "s", "Auto-disarm if no takeoff this long after arming (<= 0 off)"),
    Param("COM_LKDOWN_TKO", FLOAT, 3.0, 0.0, 10.0, "s", "Attitude failure within this time after takeoff disarms (lockdown)"),
    Param("CBRK_FLIGHTTERM", INT32, 121212, 0, 121212, "", "Flight termination circuit breaker (121212 = attitude failure only warns)"),
    # failsafe framework
    Param("COM_FAIL_ACT_T", FLOAT, 5.0, 0.0, 25.0, "s", "Hold this long before a Return/Land failsafe action (user can take over)"),
    Param("NAV_DLL_ACT", INT32, 0, 0, 6, "", "Data-link loss action: 0 off, 1 Hold, 2 Return, 3 Land, 5 Terminate, 6 Disarm"),
    Param("COM_DL_LOSS_T", FLOAT, 10.0, 1.0, 300.0, "s", "GCS heartbeat timeout (simulated time) before data-link loss"),
    Param("NAV_RCL_ACT", INT32, 2, 0, 6, "", "Manual-control loss action in POSCTL: 0 off, 1 Hold, 2 Return, 3 Land, 5 Terminate, 6 Disarm"),
    Param("COM_RC_LOSS_T", FLOAT, 0.5, 0.1, 35.0, "s", "MANUAL_CONTROL timeout before manual-control loss"),
    Param("COM_OF_LOSS_T", FLOAT, 1.0, 0.0, 60.0, "s", "Offboard setpoint timeout before offboard loss"),
    Param("COM_OBL_RC_ACT", INT32, 0, 0, 5, "", "Offboard loss action: 0-2 Position (Hold without sticks), 3 Return, 4 Land, 5 Hold"),
    Param("COM_LOW_BAT_ACT", INT32, 0, 0, 3, "", "Battery failsafe: 0 warn, 1 Return, 2 Land, 3 Return at critical / Land at emergency"),
    Param("BAT_LOW_THR", FLOAT, 0.15, 0.12, 0.5, "", "Low battery level (remaining 0..1)"),
    Param("BAT_CRIT_THR", FLOAT, 0.07, 0.05, 0.25, "", "Critical battery level (remaining 0..1)"),
    Param("BAT_EMERGEN_THR", FLOAT, 0.05, 0.03, 0.1, "", "Emergency battery level (remaining 0..1)"),
    Param("COM_ACT_FAIL_ACT", INT32, 0, 0, 4, "", "Motor failure action: 0 warn, 1 Hold, 2 Land, 3 Return, 4 Terminate"),
    # land detector
    Param("LNDMC_Z_VEL_MAX", FLOAT, 0.5, 0.1, 10.0, "m/s", "Land detector: maximum vertical speed when landed"),
    Param("LNDMC_XY_VEL_MAX", FLOAT, 1.5, 0.1, 10.0, "m/s", "Land detector: maximum horizontal speed when landed"),
    Param("LNDMC_ROT_MAX", FLOAT, 20.0, 5.0, 360.0, "deg/s", "Land detector: maximum rotation rate when landed"),
    Param("LNDMC_TRIG_TIME", FLOAT, 1.0, 0.1, 10.0, "s", "Land detector: time to declare landed"),
    Param("LNDMC_LOW_T_THR", FLOAT, 0.3, 0.1, 0.9, "", "Land detector: low thrust as a fraction of the weight"),
]
