"""Failure-detector parameters: PX4's attitude failure check (FD_FAIL_*) and the M4's rotor
effectiveness estimator, isolation and sudden-loss test (M4_FD_*). It also reads the
estimator's IMU noise (EKF2_GYR_NOISE, EKF2_ACC_NOISE)."""
from flightstack.params import FLOAT, INT32, Param

PARAMS = [
    Param("FD_FAIL_R", FLOAT, 60.0, 60.0, 180.0, "deg", "Roll angle beyond which the attitude failure triggers"),
    Param("FD_FAIL_P", FLOAT, 60.0, 60.0, 180.0, "deg", "Pitch angle beyond which the attitude failure triggers"),
    Param("FD_FAIL_R_TTRI", FLOAT, 0.3, 0.02, 5.0, "s", "Roll failure trigger time"),
    Param("FD_FAIL_P_TTRI", FLOAT, 0.3, 0.02, 5.0, "s", "Pitch failure trigger time"),
    Param("FD_ACT_EN", INT32, 1, 0, 1, "", "Enable actuator (rotor effectiveness) failure detection"),
    Param("M4_FD_EFF_THR", FLOAT, 0.8, 0.05, 0.99, "", "Effectiveness below which a rotor is flagged failed"),
    Param("M4_FD_TTRI", FLOAT, 0.1, 0.0, 2.0, "s", "Time the effectiveness must stay below threshold to flag"),
    Param("M4_FD_CLR_T", FLOAT, 1.0, 0.0, 30.0, "s", "Time above threshold + 0.1 before a flag clears"),
    Param("M4_FD_OBS_T", FLOAT, 2.0, 0.0, 50.0, "N",
          "A rotor asked for less thrust than this is not judged failed by the slow path (unobservable)"),
    Param("M4_FD_FLAG_K", FLOAT, 2.0, 0.0, 10.0, "",
          "Flag a rotor only when its estimate + this many std is below M4_FD_EFF_THR (confidence)"),
    Param("M4_FD_LPF", FLOAT, 8.0, 0.5, 60.0, "Hz", "Low-pass cutoff on the FDI residual signals"),
    Param("M4_FD_Q", FLOAT, 0.08, 0.0, 10.0, "1/sqrt(s)", "Effectiveness random-walk std per sqrt(s)"),
    Param("M4_FD_SIG_TAU", FLOAT, 0.05, 1e-4, 10.0, "N m", "FDI torque measurement std (filtered)"),
    Param("M4_FD_SIG_F", FLOAT, 0.5, 1e-3, 100.0, "N", "FDI force measurement std (filtered)"),
    Param("M4_FD_MIN_TW", FLOAT, 0.3, 0.0, 2.0, "", "Total thrust / weight below which the FDI does not learn"),
    Param("M4_FD_DRAG_EN", INT32, 1, 0, 1, "",
          "Take the modelled drag (body + rotor, at the estimated air-relative velocity) out of the residual"),
    Param("M4_FD_WIND_EN", INT32, 1, 0, 1, "",
          "Learn the horizontal wind from the in-plane drag (with M4_FD_DRAG_EN): the drag model then acts on the air-relative velocity"),
    Param("M4_FD_WIND_Q", FLOAT, 1.0, 0.0, 20.0, "m/s/sqrt(s)", "Wind random-walk std per sqrt(s) (gusts)"),
    Param("M4_FD_WIND_SIG", FLOAT, 3.0, 0.01, 100.0, "N", "Per-sample std of the in-plane force model the wind is learnt from"),
    Param("M4_FD_SUD_EN", INT32, 1, 0, 1, "",
          "Sudden-loss test on the unfiltered residual (flags a dying rotor within milliseconds)"),
    Param("M4_FD_SUD_G", FLOAT, 150.0, 10.0, 1e5, "",
          "Sudden-loss test: log-likelihood ratio needed to declare a loss"),
    Param("M4_FD_SUD_FLAG", FLOAT, 0.5, 0.05, 1.0, "",
          "Sudden-loss test: a loss at least this large is flagged at once; a smaller one only moves the estimate"),
    Param("M4_FD_SUD_MIN", FLOAT, 0.25, 0.05, 1.0, "", "Sudden-loss test: smallest loss it declares (fraction)"),
    Param("M4_FD_RAW_NSE", FLOAT, 2.0, 0.5, 20.0, "",
          "Sudden-loss test: IMU noise (EKF2_GYR_NOISE, EKF2_ACC_NOISE) inflation for the raw samples"),
]
