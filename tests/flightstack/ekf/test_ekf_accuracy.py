"""EKF accuracy against analytic ground truth through the SITL sensor models (default noise)."""
import dataclasses
import math

import numpy as np
import pytest
from ekf_harness import fly

from sitl.reference_motion import CoordinatedTurnMotion, HoverMotion, YawSpinMotion
from flightstack.lib.rotation import quat_to_euler
from flightstack.topics import SensorGps

CONVERGED_S = 4.0  # metrics from here on: alignment at 1 s, then 3 s to settle


def first_converged_s(run) -> float:
    return next(t for t, s in zip(run.t, run.status) if s.converged)


def test_hover_accuracy():
    run = fly(HoverMotion())
    assert first_converged_s(run) <= 3.0
    pos, vel, att = run.rms("p_err", CONVERGED_S), run.rms("v_err", CONVERGED_S), run.rms("att_err_deg", CONVERGED_S)
    print(f"hover: pos RMS {pos:.3f} m, vel RMS {vel:.3f} m/s, att RMS {att:.3f} deg")
    assert pos <= 0.10
    assert vel <= 0.05
    assert att <= 0.3
    # the estimate is consistent: errors sit inside the reported 3-sigma
    eph = np.array([s.pos_horiz_std_m for s in run.status])[run.after(CONVERGED_S)]
    assert np.all(np.hypot(run.p_err[run.after(CONVERGED_S), 0], run.p_err[run.after(CONVERGED_S), 1]) < 3 * eph + 0.02)
    # gyro bias learnt to well below the sensor's initial bias spread (2 mrad/s)
    assert np.linalg.norm(run.status[-1].gyro_bias_B - run.suite.gyro_bias_B) < 3e-4


def test_agile_turn_120deg_at_14_5_m_s():
    motion = CoordinatedTurnMotion(speed=14.5, turn_deg=120.0, turn_s=2.5)
    run = fly(motion)
    speed = np.array([np.linalg.norm(tr.v_N) for tr in run.truth])
    course = [math.degrees(math.atan2(tr.v_N[1], tr.v_N[0])) for tr in run.truth]
    bank = max(abs(math.degrees(quat_to_euler(tr.q_NB)[0])) for tr in run.truth)
    assert speed.max() >= 14.0 and course[-1] == pytest.approx(120.0, abs=0.5) and bank > 45.0
    after = run.after(CONVERGED_S)
    att_max, pos = run.att_err_deg[after].max(), run.rms("p_err", CONVERGED_S)
    print(f"turn: att max {att_max:.3f} deg, pos RMS {pos:.3f} m, vel RMS {run.rms('v_err', CONVERGED_S):.3f}")
    assert att_max <= 2.0
    assert pos <= 0.25
    # during the turn itself (highest latency error: 1.45 m of travel per GPS delay)
    turning = (run.t >= 9.0) & (run.t <= 11.5)
    assert np.sqrt(np.mean(np.sum(run.p_err[turning] ** 2, axis=1))) <= 0.25


def test_yaw_spin_above_180deg_s():
    run = fly(YawSpinMotion(rate_dps=240.0))
    r = np.array([abs(tr.w_B[2]) for tr in run.truth])
    assert math.degrees(r.max()) > 230.0 and np.sum(r > math.radians(180)) * 0.004 > 8.0  # > 8 s above 180 deg/s
    after = run.after(CONVERGED_S)
    att_max, pos = run.att_err_deg[after].max(), run.rms("p_err", CONVERGED_S)
    print(f"spin: att max {att_max:.3f} deg, pos RMS {pos:.3f} m")
    assert att_max <= 2.0
    assert pos <= 0.25
    assert run.status[-1].converged and run.status[-1].attitude_valid


def test_gps_latency_compensation_is_what_keeps_the_turn_accurate():
    """The same turn with the GPS sample times replaced by their (100 ms later) arrival
    times: fused as if current, the estimate lags 1.45 m at 14.5 m/s and gets gated."""
    def no_latency(samples):
        return [dataclasses.replace(s, timestamp_sample_us=s.timestamp_us) if type(s) is SensorGps else s
                for s in samples]

    run = fly(CoordinatedTurnMotion(), corrupt=no_latency)
    assert run.rms("p_err", CONVERGED_S) > 0.5  # vs <= 0.25 (measured ~0.02) with the buffer
    assert run.est.counts["gps_pos"] + run.est.counts["gps_vel"] > 20
