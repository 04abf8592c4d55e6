"""Navigator, geofence and reference-trajectory parameters (PX4 names and defaults where PX4
has the concept; M4_ for ours)."""
from flightstack.params import FLOAT, INT32, Param

PARAMS = [
    # mission / navigator
    Param("MIS_TAKEOFF_ALT", FLOAT, 2.5, 0.0, 80.0, "m", "Takeoff altitude above home (NaN takeoff, missions starting on the ground)"),
    Param("NAV_ACC_RAD", FLOAT, 2.0, 0.05, 200.0, "m", "Default waypoint acceptance radius"),
    Param("NAV_MC_ALT_RAD", FLOAT, 0.8, 0.05, 200.0, "m", "Waypoint altitude acceptance"),
    Param("RTL_RETURN_ALT", FLOAT, 60.0, 0.0, 1000.0, "m", "Return altitude above home (climb to it unless higher)"),
    Param("RTL_DESCEND_ALT", FLOAT, 30.0, 2.0, 1000.0, "m", "Descend to this altitude above home before landing"),
    Param("RTL_CONE_ANG", FLOAT, 45.0, 0.0, 90.0, "deg", "Half angle of the cone above home inside which RTL returns lower (0/90: off)"),
    Param("RTL_LAND_DELAY", FLOAT, 0.0, -1.0, 300.0, "s", "Hover at RTL_DESCEND_ALT this long before landing (-1 stay)"),
    # geofence (read by the commander's failsafe too)
    Param("GF_ACTION", INT32, 2, 0, 5, "", "Geofence breach: 0 none, 1 warn, 2 Hold, 3 Return, 4 Terminate, 5 Land"),
    Param("GF_MAX_HOR_DIST", FLOAT, 0.0, 0.0, 10000.0, "m", "Maximum horizontal distance from home (0 off)"),
    Param("GF_MAX_VER_DIST", FLOAT, 0.0, 0.0, 10000.0, "m", "Maximum height above home (0 off)"),
    # reference trajectory limits
    Param("MPC_XY_CRUISE", FLOAT, 5.0, 0.5, 30.0, "m/s", "Cruise speed in auto modes"),
    Param("MPC_ACC_HOR", FLOAT, 3.0, 0.5, 40.0, "m/s^2", "Horizontal acceleration in auto modes"),
    Param("MPC_JERK_AUTO", FLOAT, 4.0, 1.0, 300.0, "m/s^3", "Jerk limit in auto modes"),
    Param("MPC_Z_V_AUTO_UP", FLOAT, 3.0, 0.5, 10.0, "m/s", "Climb speed in auto modes"),
    Param("MPC_Z_V_AUTO_DN", FLOAT, 1.5, 0.5, 4.0, "m/s", "Descent speed in auto modes"),
    Param("MPC_ACC_UP_MAX", FLOAT, 4.0, 1.0, 15.0, "m/s^2", "Upward acceleration limit"),
    Param("MPC_ACC_DOWN_MAX", FLOAT, 3.0, 1.0, 15.0, "m/s^2", "Downward acceleration limit"),
    Param("MPC_TKO_SPEED", FLOAT, 1.5, 0.5, 5.0, "m/s", "Takeoff climb speed"),
    Param("MPC_LAND_SPEED", FLOAT, 0.7, 0.2, 3.0, "m/s", "Landing speed below MPC_LAND_ALT2"),
    Param("MPC_LAND_ALT1", FLOAT, 10.0, 0.0, 122.0, "m", "Above this height land descends at MPC_Z_V_AUTO_DN"),
    Param("MPC_LAND_ALT2", FLOAT, 5.0, 0.0, 122.0, "m", "Below this height land descends at MPC_LAND_SPEED"),
    Param("MPC_YAW_MODE", INT32, 0, 0, 5, "", "Auto yaw: 0 towards waypoint, 1 towards home, 2 away from home, 3 along trajectory, 5 hold heading (M4)"),
    Param("MPC_YAWRAUTO_MAX", FLOAT, 45.0, 5.0, 360.0, "deg/s", "Yaw rate limit of the reference in auto modes"),
    Param("MPC_VEL_MANUAL", FLOAT, 10.0, 1.0, 30.0, "m/s", "POSCTL: horizontal speed at full stick"),
    Param("MPC_ACC_HOR_MAX", FLOAT, 5.0, 1.0, 40.0, "m/s^2", "POSCTL: horizontal acceleration"),
    Param("MPC_MAN_Y_MAX", FLOAT, 150.0, 10.0, 400.0, "deg/s", "POSCTL: yaw rate at full stick"),
    Param("M4_ACC_LAT_MAX", FLOAT, 0.0, 0.0, 60.0, "m/s^2", "Lateral acceleration through corners (0: MPC_ACC_HOR; agile config: 0.75 g sqrt((T/W)^2-1) = 24)"),
    Param("M4_TRAJ_HORIZON", FLOAT, 2.0, 1.5, 10.0, "s", "Length of the published reference trajectory"),
    Param("M4_TRAJ_DT", FLOAT, 0.05, 0.01, 0.05, "s", "Sample spacing of the published reference trajectory"),
    Param("M4_TRAJ_COLLOC", INT32, 2, 0, 2, "", "Collocated intermediate references from the current state: 0 off, 1 on, 2 in agile config"),
    Param("M4_TRAJ_COLL_T", FLOAT, 1.0, 0.1, 10.0, "s", "Collocation: the start error is blended out over this time (keep <= the NMPC horizon)"),
    Param("M4_TRAJ_LAG_MAX", FLOAT, 3.0, 0.5, 50.0, "m", "Reference slows down when the vehicle lags it by more than this"),
]
