"""System-wide parameters (identity, failure injection gate, SITL speed)."""
from flightstack.params import FLOAT, INT32, Param

PARAMS = [
    Param("MAV_SYS_ID", INT32, 1, 1, 250, "", "MAVLink system id of this vehicle"),
    Param("MAV_TYPE", INT32, 2, 0, 40, "", "MAV_TYPE reported in HEARTBEAT (2 = quadrotor)"),
    Param("SYS_FAILURE_EN", INT32, 0, 0, 1, "", "Enable failure injection (MAV_CMD_INJECT_FAILURE)"),
    Param("M4_FAIL_SLOW_FR", FLOAT, 0.5, 0.0, 1.0, "", "Lost fraction for a motor SLOW injection sent without param5 (MAVSDK Failure)"),
    Param("M4_ARTICULATION", INT32, 1, 0, 1, "", "Leg articulation: 0 sagittal only, 1 full (sagittal + frontal)"),
    Param("M4_CONFIG", INT32, 0, 0, 1, "", "NMPC configuration: 0 fault-tolerant (30 N), 1 agile (50 N)"),
    Param("SIM_SPEED", FLOAT, 1.0, 0.0, 1000.0, "", "SITL speed factor (0 = as fast as possible)"),
]
