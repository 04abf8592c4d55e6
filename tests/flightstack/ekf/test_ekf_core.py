"""Filter core: filterpy equivalence, ground alignment, convergence, long randomised abuse."""
import math

import numpy as np
import pytest
from ekf_harness import PROJ, fly
from filterpy.kalman import KalmanFilter

from flightstack.lib.ekf import Estimator, EstimatorConfig, InertialEkf
from flightstack.lib.ekf.filter import N_STATES
from sitl.reference_motion import AnalyticMotion, HoverMotion
from flightstack.lib.rotation import euler_to_quat, quat_multiply, quat_to_dcm
from flightstack.topics import JointEncoders, SensorBaro, SensorGps, SensorImu, SensorMag


def random_spd(rng, n=N_STATES):
    A = rng.standard_normal((n, n))
    return A @ A.T / n + 0.1 * np.eye(n)


def test_scalar_update_equals_filterpy_update():
    rng = np.random.default_rng(0)
    ekf = InertialEkf()
    ekf.initialise(0, np.zeros(3), np.zeros(3), [1, 0, 0, 0], np.zeros(3), np.zeros(3), 0.0, np.ones(N_STATES))
    P0 = random_spd(rng)
    H = rng.standard_normal(N_STATES)
    ekf.kf.P = P0.copy()
    y = 1e-4  # small: the attitude reset Jacobian (|dtheta| > 1 mrad only) stays out of it
    ok, _ = ekf.fuse_scalar(0, y, H, 0.5, gate=1e6)
    kf = KalmanFilter(dim_x=N_STATES, dim_z=1)
    kf.x, kf.P = np.zeros((N_STATES, 1)), P0.copy()
    kf.update(np.array([[y]]), R=np.array([[0.5]]), H=H[None, :])
    assert ok
    np.testing.assert_allclose(ekf.P, kf.P, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(ekf.p, kf.x[0:3, 0], rtol=1e-10)
    # an innovation beyond the gate changes nothing
    P1 = ekf.P.copy()
    ok, ratio = ekf.fuse_scalar(0, 1e3, H, 0.5, gate=3.0)
    assert not ok and ratio > 1.0 and np.array_equal(ekf.P, P1)


class StillMotion(AnalyticMotion):
    duration_s = 3.0

    def __init__(self, roll, pitch, yaw, shake_until_s=0.0):
        self.q = euler_to_quat(math.radians(roll), math.radians(pitch), math.radians(yaw))
        self.shake_until_s = shake_until_s

    def pos(self, t):
        return np.array([1.0, -2.0, 0.0])

    def att(self, t):
        if t < self.shake_until_s:  # handled, rocked about: not still
            return euler_to_quat(0.3 * math.sin(3 * t), 0.2 * math.sin(2.5 * t), 0.5 * math.sin(2 * t))
        return self.q


@pytest.mark.parametrize("roll,pitch,yaw", [(0, 0, 0), (12, -7, 135), (-25, 20, -100)])
def test_ground_alignment_tilt_from_accel_heading_from_mag(roll, pitch, yaw):
    run = fly(StillMotion(roll, pitch, yaw), seed=5)
    assert run.t[0] == pytest.approx(1.0, abs=0.01)  # 1 s of still samples
    print(f"alignment error {run.att_err_deg[0]:.3f} deg, after 2 s {run.att_err_deg[-1]:.3f} deg")
    assert run.att_err_deg.max() < 0.6
    # At rest the accelerometer bias is indistinguishable from tilt (b/g), and the heading
    # from the field inherits tilt about north through the dip (tan I ~ 2): the error is
    # that, and the filter's covariance says so.
    tr = run.truth[-1]
    dq = quat_multiply(tr.q_NB, np.array(run.est.ekf.q) * [1, -1, -1, -1])
    err = 2 * dq[1:] * np.sign(dq[0])  # NED-frame attitude error, rad
    b_N = quat_to_dcm(tr.q_NB) @ run.suite.accel_bias_B
    np.testing.assert_allclose(err[:2], [b_N[1] / 9.81, -b_N[0] / 9.81], atol=math.radians(0.1))
    sd = np.sqrt(np.diag(run.est.ekf.P)[6:9])
    assert np.all(np.abs(err) < 3 * sd)
    assert np.linalg.norm(run.p_err[-1]) < 0.15
    s = run.status[-1]
    assert s.attitude_valid and s.position_valid and s.height_valid and s.velocity_valid
    # gyro bias from the still second: within 0.3 mrad/s of the sensor's
    assert np.abs(s.gyro_bias_B - run.suite.gyro_bias_B).max() < 3e-4


def test_no_alignment_while_moving():
    run = fly(StillMotion(5, 5, 30, shake_until_s=4.0), seed=6, duration_s=7.0)
    assert run.t[0] == pytest.approx(5.0, abs=0.01)  # one still second after the rocking stops
    assert run.att_err_deg.max() < 0.6


def test_convergence_needs_every_estimate_and_latches():
    run = fly(HoverMotion(), seed=7, duration_s=10.0)
    conv = np.array([s.converged for s in run.status])
    first = np.argmax(conv)
    assert 1.9 <= run.t[first] <= 3.0  # at least CONVERGE_HOLD_US after alignment
    assert np.all(conv[first:])
    # without GPS: attitude and height, but never a position, so never converged
    no_gps = fly(HoverMotion(), seed=7, duration_s=6.0, events=lambda now, su: su.set_failed("gps", True))
    s = no_gps.status[-1]
    assert s.attitude_valid and s.height_valid and not s.position_valid and not s.converged
    assert s.gps_fix == 0
    assert no_gps.att_err_deg[-1] < 1.0


def test_long_randomised_run_stays_finite_and_positive_definite():
    """Garbage of every kind for 60 s of IMU time: wild motion, huge and non-finite values,
    jittered, duplicated and out-of-order timestamps, gaps, GPS teleports and bad fixes."""
    rng = np.random.default_rng(2024)
    est = Estimator(EstimatorConfig(), PROJ)
    t = 0
    n_checked = 0

    def imu(t, a, g):
        return SensorImu(t, t, np.asarray(a, float), np.asarray(g, float))

    for k in range(15_000):
        step = 4000 if k < 300 else int(rng.choice([4000, 4000, 4000, 3900, 4100, 0, -4000, 250_000],
                                                   p=[.7, .08, .08, .04, .04, .02, .02, .02]))
        t = max(0, t + step)
        samples = []
        if k < 300:  # still: align normally
            samples.append(imu(t, [0, 0, -9.81] + 0.03 * rng.standard_normal(3), 0.003 * rng.standard_normal(3)))
            if k % 5 == 0:
                samples.append(SensorMag(t, t, np.array([0.21, 0.015, 0.43])))
        else:
            a = rng.standard_normal(3) * rng.choice([1.0, 20.0, 200.0]) + [0, 0, -9.81]
            g = rng.standard_normal(3) * rng.choice([0.1, 5.0, 30.0])
            if rng.random() < 0.03:
                (a if rng.random() < 0.5 else g)[rng.integers(3)] = rng.choice([np.nan, np.inf, -np.inf, 1e300])
            samples.append(imu(t, a, g))
            if k % 5 == 0:
                m = rng.standard_normal(3) * rng.choice([0.0, 0.3, 10.0])
                if rng.random() < 0.05:
                    m[0] = np.nan
                samples.append(SensorMag(t, t - int(rng.integers(0, 600_000)), m))
                samples.append(SensorBaro(t, t, float(488 + rng.standard_normal() * rng.choice([0.1, 50.0, 1e5]))
                                          if rng.random() > 0.05 else math.nan))
            if k % 25 == 0:
                off = rng.standard_normal(3) * rng.choice([0.1, 10.0, 1e4])
                lat, lon, alt = PROJ.to_geo(*off)
                v = rng.standard_normal(3) * rng.choice([0.1, 30.0])
                if rng.random() < 0.05:
                    v[2] = np.inf
                samples.append(SensorGps(t, t - 100_000, lat, lon, alt, v, int(rng.choice([0, 2, 3, 3, 3])),
                                         float(rng.uniform(0.01, 5.0)), float(rng.uniform(0.01, 8.0)),
                                         int(rng.integers(3, 20))))
            samples.append(JointEncoders(t, t, rng.standard_normal(4), np.full(4, np.nan) if rng.random() < 0.05
                                         else rng.standard_normal(4), np.zeros(4), np.zeros(4)))
        state, status = est.step(t, samples)
        if k % 50 == 0 and est.aligned:
            P = est.ekf.P
            assert np.all(np.isfinite(P))
            assert np.abs(P - P.T).max() <= 1e-9 * np.abs(P).max()
            assert np.linalg.eigvalsh(0.5 * (P + P.T)).min() > 0.0
            np.linalg.cholesky(P)
            assert est.ekf.nominal_finite()
            for arr in (state.p_N, state.v_N, state.q_NB, state.w_B, state.a_N, state.phi, state.psi):
                assert np.all(np.isfinite(arr))
            assert abs(np.linalg.norm(state.q_NB) - 1.0) < 1e-9
            assert all(math.isfinite(x) for x in (status.pos_horiz_std_m, status.vel_std_m_s, status.pos_test_ratio,
                                                  status.mag_test_ratio, status.hgt_test_ratio))
            n_checked += 1
    assert n_checked > 250
    assert est.counts["nonfinite"] > 300 and est.counts["stale"] > 100
    assert est.ekf.repairs == 0  # bounds and Joseph form kept P healthy without repairs
