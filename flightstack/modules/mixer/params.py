"""Mixer (rate loop + control allocation + motor outputs) parameters.

PX4 names where PX4 has the concept. Units differ from PX4 where the M4 needs physical ones:
the rate gains are per unit inertia (the loop multiplies by the posture's inertia), so
MC_ROLLRATE_P is (rad/s^2) per (rad/s), MC_ROLLRATE_I (rad/s^2) per rad, MC_ROLLRATE_D
(rad/s^2) per (rad/s^2); integrator limits are torques in N m.
"""
from flightstack.params import FLOAT, INT32, Param

_RATE = []
for _axis, _p, _i, _d, _lim, _short in (("ROLL", 18.0, 20.0, 0.02, 2.0, "RR"),
                                        ("PITCH", 18.0, 20.0, 0.02, 2.0, "PR"),
                                        ("YAW", 8.0, 6.0, 0.0, 1.0, "YR")):
    _name = _axis.lower()
    _RATE += [
        Param(f"MC_{_axis}RATE_P", FLOAT, _p, 0.0, 200.0, "1/s", f"{_name} rate P gain (per unit inertia)"),
        Param(f"MC_{_axis}RATE_I", FLOAT, _i, 0.0, 1000.0, "1/s^2", f"{_name} rate I gain (per unit inertia)"),
        Param(f"MC_{_axis}RATE_D", FLOAT, _d, 0.0, 2.0, "", f"{_name} rate D gain on the measured rate (per unit inertia)"),
        Param(f"MC_{_axis}RATE_FF", FLOAT, 0.0, 0.0, 50.0, "1/s", f"{_name} rate feed-forward gain on the reference"),
        Param(f"MC_{_short}_INT_LIM", FLOAT, _lim, 0.0, 20.0, "N m", f"{_name} rate integrator limit"),
    ]

PARAMS = _RATE + [
    Param("MC_DTERM_CUTOFF", FLOAT, 30.0, 1.0, 125.0, "Hz", "Low-pass cutoff of the rate-loop derivative"),
    Param("M4_RATE_AW_THR", FLOAT, 0.01, 0.0, 10.0, "N m",
          "Unallocated torque above which the rate integrator stops winding that way"),
    # Allocator
    Param("CA_FAILURE_MODE", INT32, 2, 0, 2, "",
          "Rotor failure handling: 0 ignore, 1 remove flagged rotors (PX4), 2 scale bounds by estimated effectiveness"),
    Param("M4_CA_W_RP", FLOAT, 1e7, 1e-6, 1e9, "1/(N m)^2", "Allocation weight: roll and pitch torque"),
    Param("M4_CA_W_THR", FLOAT, 1e3, 1e-6, 1e9, "1/N^2", "Allocation weight: collective force"),
    Param("M4_CA_W_YAW", FLOAT, 1e2, 1e-6, 1e9, "1/(N m)^2", "Allocation weight: yaw torque"),
    Param("M4_CA_W_LAT", FLOAT, 1e-3, 1e-6, 1e9, "1/N^2", "Allocation weight: lateral force"),
    Param("M4_CA_W_REG", FLOAT, 1e-6, 1e-12, 1e3, "1/N^2", "Allocation regulariser toward the NMPC's thrusts"),
    Param("M4_CA_EPS", FLOAT, 1e-7, 1e-12, 1e-2, "", "OSQP absolute/relative tolerance"),
    Param("M4_CA_MAX_ITER", INT32, 400, 10, 100000, "", "OSQP iteration limit"),
    Param("M4_CA_TLIM", FLOAT, 0.0, 0.0, 1.0, "s",
          "OSQP wall-clock limit per solve (0 = none; off keeps lockstep runs deterministic)"),
    Param("M4_CA_ETA_MIN", FLOAT, 0.15, 0.0, 1.0, "",
          "Estimated effectiveness below which a rotor is removed from allocation"),
    Param("M4_CA_PROBE_T", FLOAT, 3.0, 0.0, 50.0, "N",
          "Thrust commanded to a rotor removed from allocation (not stopped) so its recovery stays observable"),
    Param("PWM_MAIN_MIN", INT32, 1000, 800, 1400, "us", "PWM at zero thrust (armed)"),
    Param("PWM_MAIN_MAX", INT32, 2000, 1600, 2200, "us", "PWM at full thrust"),
    Param("PWM_MAIN_DISARM", INT32, 900, 0, 2200, "us", "PWM of a disarmed or stopped motor"),
]
