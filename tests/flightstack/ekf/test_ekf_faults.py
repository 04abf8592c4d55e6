"""GPS outliers, outages, jumps and non-finite samples: gated, counted, survived."""
import dataclasses

import numpy as np
from ekf_harness import fly

from flightstack.lib.ekf import EstimatorConfig
from sitl.reference_motion import HoverMotion
from flightstack.topics import JointEncoders, SensorBaro, SensorGps, SensorImu, SensorMag

OUTLIER_US = 8_000_000


def test_single_20m_gps_outlier_rejected_and_ignored():
    motion = HoverMotion()

    def outlier(now, suite):
        if now == OUTLIER_US:
            suite.inject_gps_outlier(np.array([20.0, 0.0, 0.0]))

    clean = fly(motion, seed=3, duration_s=12.0)
    hit = fly(motion, seed=3, duration_s=12.0, events=outlier)
    assert hit.est.counts["gps_pos"] == clean.est.counts["gps_pos"] + 1
    assert hit.status[-1].rejected_count == clean.status[-1].rejected_count + 1
    assert hit.est.resets["gps_pos"] == 0
    # the sample arrives at 8.1 s; its test ratio is reported then
    i = np.searchsorted(hit.t, 8.1)
    assert max(s.pos_test_ratio for s in hit.status[i - 2:i + 3]) > 100.0
    moved = np.linalg.norm(hit.p_est - clean.p_est, axis=1).max()
    print(f"outlier moved the estimate by {moved * 100:.2f} cm")
    assert moved < 0.2
    assert np.abs(hit.p_err[hit.t > OUTLIER_US * 1e-6]).max() < 0.2


def test_10s_gps_outage_in_hover_dead_reckons_and_flags_position_invalid():
    cfg = EstimatorConfig()

    def outage(now, suite):
        if now == 10_000_000:
            suite.set_failed("gps", True)
        if now == 20_000_000:
            suite.set_failed("gps", False)

    run = fly(HoverMotion(), seed=1, duration_s=25.0, events=outage)
    eph = np.array([s.pos_horiz_std_m for s in run.status])
    valid = np.array([s.position_valid for s in run.status])
    fix = np.array([s.gps_fix for s in run.status])
    h_err = np.hypot(run.p_err[:, 0], run.p_err[:, 1])
    during = (run.t >= 10.0) & (run.t < 20.1)  # last outage sample is delivered at 20.1 s
    print(f"outage: max horizontal error {h_err[during].max():.2f} m, max std {eph[during].max():.2f} m")
    assert h_err[during].max() < 3.0
    assert np.all(fix[(run.t > 11.2) & (run.t < 20.0)] == 0)  # GPS loss reported
    # position_valid drops exactly when the horizontal std passes M4_EKF_EPH_MAX
    assert np.all(valid[run.t < 10.0]) and not np.all(valid[during])
    first_invalid = np.argmax(during & ~valid)
    assert eph[first_invalid] > cfg.eph_max >= eph[first_invalid - 1]
    assert np.all(~valid[first_invalid:np.searchsorted(run.t, 20.09)])
    # the error is covered by the covariance all along (consistent dead reckoning)
    assert np.all(h_err[during] < 3 * eph[during] + 0.03)
    # GPS returns: fused again (no reset needed), valid and accurate within a second
    back = run.t >= 21.1
    assert np.all(valid[back]) and h_err[back].max() < 0.1
    assert run.est.resets["gps_pos"] == 0 and run.est.counts["gps_pos"] <= 1


def test_persistent_gps_jump_resets_to_gps_after_timeout():
    cfg = EstimatorConfig()
    shift_deg = 20.0 / 111_195.0  # 20 m north in latitude

    def jump(samples):
        return [dataclasses.replace(s, lat_deg=s.lat_deg + shift_deg)
                if type(s) is SensorGps and s.timestamp_sample_us >= 8_000_000 else s for s in samples]

    run = fly(HoverMotion(), seed=2, duration_s=14.0, corrupt=jump)
    assert run.est.resets["gps_pos"] == 1
    # refused for M4_EKF_GPS_RST, then the position jumps to the (shifted) GPS
    before = (run.t > 8.2) & (run.t < 8.0 + cfg.gps_reset_s)
    assert np.abs(run.p_err[before, 0]).max() < 0.2
    after = run.t > 8.0 + cfg.gps_reset_s + 0.5
    np.testing.assert_allclose(run.p_err[after, 0], 20.0, atol=0.3)


def _poison(sample, rng):
    """A copy of sample with one NaN or inf field."""
    bad = float(rng.choice([np.nan, np.inf, -np.inf]))
    if isinstance(sample, SensorImu):
        a = sample.accel_B.copy() if rng.random() < 0.5 else sample.accel_B
        g = sample.gyro_B if a is not sample.accel_B else sample.gyro_B.copy()
        (a if a is not sample.accel_B else g)[rng.integers(3)] = bad
        return dataclasses.replace(sample, accel_B=a, gyro_B=g)
    if isinstance(sample, SensorGps):
        name = str(rng.choice(["lat_deg", "lon_deg", "alt_m", "v_N"]))
        if name == "v_N":
            v = sample.v_N.copy()
            v[1] = bad
            return dataclasses.replace(sample, v_N=v)
        return dataclasses.replace(sample, **{name: bad})
    if isinstance(sample, SensorBaro):
        return dataclasses.replace(sample, alt_m=bad)
    if isinstance(sample, SensorMag):
        m = sample.mag_B.copy()
        m[2] = bad
        return dataclasses.replace(sample, mag_B=m)
    if isinstance(sample, JointEncoders):
        p = sample.phi.copy()
        p[0] = bad
        return dataclasses.replace(sample, phi=p)
    return sample


def test_nan_and_inf_samples_rejected_counted_never_propagated():
    rng = np.random.default_rng(11)
    poisoned = {"n": 0}

    def corrupt(samples):
        out = []
        for s in samples:
            if s.timestamp_sample_us > 1_500_000 and rng.random() < 0.05:
                s = _poison(s, rng)
                poisoned["n"] += 1
            out.append(s)
        return out

    run = fly(HoverMotion(), seed=4, duration_s=15.0, corrupt=corrupt)
    assert poisoned["n"] > 150
    assert run.est.counts["nonfinite"] == poisoned["n"]
    assert run.status[-1].rejected_count >= poisoned["n"]
    assert np.all(np.isfinite(run.p_est)) and np.all(np.isfinite(run.att_err_deg))
    assert run.rms("p_err", 4.0) < 0.1 and run.rms("att_err_deg", 4.0) < 0.4
    # the joints published are always finite (a poisoned encoder sample is dropped)
    state, _ = run.est.outputs(int(run.t[-1] * 1e6))
    assert np.all(np.isfinite(state.phi))


def test_gps_without_3d_fix_is_not_used():
    def fix2(samples):
        return [dataclasses.replace(s, fix_type=2) if type(s) is SensorGps else s for s in samples]

    run = fly(HoverMotion(), seed=5, duration_s=6.0, corrupt=fix2)
    s = run.status[-1]
    assert s.gps_fix == 2 and not s.position_valid and not s.converged
    assert run.est.counts["gps_quality"] >= 55 and not run.est.gps_aiding


def test_gps_arriving_after_alignment_starts_position_aiding():
    def late(now, suite):
        suite.set_failed("gps", now < 4_000_000)

    run = fly(HoverMotion(), seed=9, duration_s=9.0, events=late)
    valid = np.array([s.position_valid for s in run.status])
    assert run.t[0] < 1.1 and not valid[run.t < 4.0].any()
    assert valid[run.t > 4.2].all()  # first sample (taken at 4.0 s) delivered at 4.1 s
    assert np.hypot(run.p_err[run.t > 4.2, 0], run.p_err[run.t > 4.2, 1]).max() < 0.15
    assert run.status[-1].converged
