"""Parameters of the remaining-envelope computation (MPC_Z_V_AUTO_UP and M4_CA_ETA_MIN are
read from their own modules)."""
from flightstack.params import FLOAT, INT32, Param

PARAMS = [
    Param("M4_ENV_MRG_FULL", FLOAT, 0.3, 0.0, 5.0, "",
          "Thrust margin (thrust ratio - 1) from which the full auto climb speed is allowed"),
    Param("M4_ENV_MRG_CLB", FLOAT, 0.1, 0.0, 5.0, "",
          "Thrust margin below which no climb is asked (RTL returns at the current altitude)"),
    Param("M4_ENV_TILT_SH", FLOAT, 0.6, 0.05, 1.0, "",
          "Share of the steady-flight tilt bound acos(1/thrust ratio) a flight task may use"),
    Param("M4_ENV_STOP_T", FLOAT, 2.0, 0.2, 20.0, "s",
          "Speed cap: what the allowed deceleration stops within this time"),
    Param("M4_BAT_THR_EN", INT32, 1, 0, 1, "",
          "Each rotor's reachable thrust follows the measured pack voltage (envelope, NMPC and "
          "allocator bounds, failure detector's rotor model); 0: the rated thrust always"),
    Param("BAT_V_CHARGED", FLOAT, 4.058, 3.0, 4.5, "V",
          "Cell voltage at full charge under the hover load, where a rotor gives its rated thrust "
          "(the envelope scales the reachable thrust by (V / V_charged)^2)"),
]
