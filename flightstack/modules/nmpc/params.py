"""NMPC parameters. Articulation and profile come from M4_ARTICULATION / M4_CONFIG
(system_params); these shape the horizon, the cost and what the NMPC is told about faults."""
from flightstack.params import FLOAT, INT32, Param

PARAMS = [
    Param("M4_NMPC_N", INT32, 20, 2, 60, "", "NMPC horizon length (steps)"),
    Param("M4_NMPC_DT", FLOAT, 0.05, 0.01, 0.2, "s", "NMPC horizon step"),
    Param("M4_NMPC_FAULT", INT32, 1, 0, 2, "",
          "Fault information: 0 none (thesis), 1 rotor effectiveness estimate bounds thrust, "
          "2 disturbance observer"),
    Param("M4_NMPC_W_SCALE", FLOAT, 1.0, 0.01, 100.0, "", "Scale of every NMPC cost weight"),
    Param("M4_NMPC_W_POS", FLOAT, 1.0, 0.0, 100.0, "", "Multiplier on position and velocity weights"),
    Param("M4_NMPC_W_ATT", FLOAT, 1.0, 0.0, 100.0, "", "Multiplier on roll/pitch and their rate weights"),
    Param("M4_NMPC_W_YAW", FLOAT, 1.0, 0.0, 100.0, "",
          "Multiplier on yaw and yaw-rate weights (full articulation; sagittal-only leaves yaw free)"),
    Param("M4_NMPC_DRAG", INT32, 1, 0, 1, "",
          "The ROM predicts body and rotor drag (the model's AERO coefficients)"),
    Param("M4_NMPC_WIND", INT32, 1, 0, 1, "",
          "The ROM's drag acts in the wind the failure detector learns (with M4_NMPC_DRAG; 0: still air)"),
    Param("M4_NMPC_TILT_MAX", FLOAT, 8.0, 2.0, 90.0, "deg",
          "Soft roll/pitch bound of the fault-tolerant profile's plan (the agile profile keeps its "
          "own). Low on purpose: the plan rights the body from the first tick after a loss at "
          "speed, so the overshoot the dead rotor forces on it stays under 20 deg"),
    Param("M4_NMPC_TILT_FLT", FLOAT, 25.0, 2.0, 90.0, "deg",
          "Soft roll/pitch bound of the plan while a rotor is flagged failed, in either profile "
          "(the smaller bound wins): a loss in an agile turn becomes a deceleration at bounded tilt"),
    Param("M4_NMPC_RATE_MAX", FLOAT, 170.0, 0.0, 2000.0, "deg/s",
          "Soft bound on each body-rate axis of the fault-tolerant profile's plan (0 = none); "
          "sagittal-only leaves the yaw rate free"),
    Param("M4_NMPC_QP_ITER", INT32, 12, 1, 100, "", "Max active-set iterations of the RTI QP per tick"),
    Param("M4_NMPC_DL_US", INT32, 0, 0, 1000000, "us",
          "Wall-clock deadline of a solve; slower solves hold the previous plan (0 = off)"),
]
