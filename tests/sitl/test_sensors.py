"""Sensor models: rates, noise statistics, bias walk, latency, failures, determinism."""
import numpy as np
import pytest

from flightstack.lib.geo import LocalProjection
from flightstack.lib.rotation import euler_to_quat, quat_to_dcm
from flightstack.topics import GroundTruth, JointEncoders, SensorBaro, SensorGps, SensorImu, SensorMag
from sitl.sensors import SensorConfig, SensorSuite

PROJ = LocalProjection()


def truth(now_us=0, p_N=(0, 0, -10), v_N=(0, 0, 0), q=(1, 0, 0, 0), a_N=(0, 0, 0), phi=0.3):
    return GroundTruth(now_us, np.array(p_N, float), np.array(v_N, float), np.array(q, float), np.zeros(3),
                       np.array(a_N, float), np.full(4, phi), np.full(4, 0.1), np.zeros(4), np.zeros(4),
                       np.zeros(4), np.ones(4))


def run(suite, seconds, make=truth, dt_us=1000):
    out = []
    for now in range(0, int(seconds * 1e6), dt_us):
        out += suite.sample(now, make(now))
    return out


def of(msgs, topic):
    return [m for m in msgs if isinstance(m, topic)]


def test_rates_over_one_second():
    msgs = run(SensorSuite(SensorConfig(), np.random.default_rng(1), PROJ), 1.0)
    assert len(of(msgs, SensorImu)) == 250
    assert len(of(msgs, JointEncoders)) == 250
    assert len(of(msgs, SensorBaro)) == 50
    assert len(of(msgs, SensorMag)) == 50
    assert len(of(msgs, SensorGps)) == 9  # sampled at 0, 0.1 .. 0.8 s: delivered 100 ms later


def test_noise_statistics_match_configuration():
    cfg = SensorConfig()
    suite = SensorSuite(cfg, np.random.default_rng(2), PROJ)
    q = euler_to_quat(0.2, -0.1, 1.0)
    msgs = run(suite, 20.0, lambda now: truth(now, q=q))
    n_imu = len(of(msgs, SensorImu))
    tol = 4 / np.sqrt(2 * n_imu)  # 4 sigma of a std estimate
    gyro = np.array([m.gyro_B for m in of(msgs, SensorImu)])
    accel = np.array([m.accel_B for m in of(msgs, SensorImu)])
    np.testing.assert_allclose(gyro.std(axis=0), cfg.gyro_noise_rad_s, rtol=tol)
    np.testing.assert_allclose(accel.std(axis=0), cfg.accel_noise_m_s2, rtol=tol)
    # Specific force at rest = -g along body "up", rotated into the body.
    R = quat_to_dcm(q)
    np.testing.assert_allclose(accel.mean(axis=0), R.T @ [0, 0, -cfg.g], atol=0.1)
    mag = np.array([m.mag_B for m in of(msgs, SensorMag)])
    np.testing.assert_allclose(mag.std(axis=0), cfg.mag_noise_gauss, rtol=4 / np.sqrt(2 * len(mag)))
    np.testing.assert_allclose(mag.mean(axis=0), R.T @ np.array(cfg.mag_field_N), atol=4e-4)
    enc = np.array([m.phi for m in of(msgs, JointEncoders)])
    np.testing.assert_allclose(enc.std(axis=0), cfg.encoder_noise_rad, rtol=tol)
    # Baro drifts slowly: check the white part on first differences (std * sqrt 2).
    alt = np.array([m.alt_m for m in of(msgs, SensorBaro)])
    assert np.diff(alt).std() / np.sqrt(2) == pytest.approx(cfg.baro_noise_m, rel=4 / np.sqrt(2 * len(alt)))
    assert abs(alt.mean() - (PROJ.ref_alt_m + 10)) < 0.5
    gps = of(msgs, SensorGps)
    ned = np.array([PROJ.to_ned(m.lat_deg, m.lon_deg, m.alt_m) for m in gps])
    tol_g = 4 / np.sqrt(2 * len(gps))
    np.testing.assert_allclose(ned[:, :2].std(axis=0), cfg.gps_pos_noise_h_m, rtol=tol_g)
    assert ned[:, 2].std() == pytest.approx(cfg.gps_pos_noise_v_m, rel=tol_g)
    vel = np.array([m.v_N for m in gps])
    np.testing.assert_allclose(vel.std(axis=0), cfg.gps_vel_noise_m_s, rtol=tol_g)


def test_scale_multiplies_noise_and_zero_is_ideal():
    cfg = SensorConfig(scale=0.0)
    msgs = run(SensorSuite(cfg, np.random.default_rng(3), PROJ), 0.5, lambda now: truth(now, p_N=(1, 2, -3)))
    imu = of(msgs, SensorImu)[-1]
    np.testing.assert_array_equal(imu.gyro_B, 0.0)
    np.testing.assert_allclose(imu.accel_B, [0, 0, -cfg.g], atol=1e-12)
    gps = of(msgs, SensorGps)[-1]
    np.testing.assert_allclose(PROJ.to_ned(gps.lat_deg, gps.lon_deg, gps.alt_m), [1, 2, -3], atol=1e-6)
    half = SensorSuite(SensorConfig(scale=0.5), np.random.default_rng(4), PROJ)
    gyro = np.array([m.gyro_B for m in of(run(half, 10.0), SensorImu)])
    np.testing.assert_allclose(gyro.std(axis=0), 0.5 * SensorConfig().gyro_noise_rad_s, rtol=0.06)


def test_gyro_bias_random_walk_grows_with_sqrt_time():
    cfg = SensorConfig(gyro_noise_rad_s=0.0, gyro_bias_init_rad_s=0.0)
    drift = []
    for seed in range(80):
        suite = SensorSuite(cfg, np.random.default_rng(seed), PROJ)
        run(suite, 1.0, dt_us=4000)
        drift.append(suite.gyro_bias_B)
    assert np.std(drift) == pytest.approx(cfg.gyro_bias_rw_rad_s * np.sqrt(0.996), rel=0.2)


def test_gps_latency_and_sample_time():
    suite = SensorSuite(SensorConfig(scale=0.0), np.random.default_rng(5), PROJ)
    msgs = run(suite, 1.0, lambda now: truth(now, p_N=(now * 1e-6, 0, -5)))
    for m in of(msgs, SensorGps):
        assert m.timestamp_us - m.timestamp_sample_us == 100_000
        north = PROJ.to_ned(m.lat_deg, m.lon_deg, m.alt_m)[0]
        assert north == pytest.approx(m.timestamp_sample_us * 1e-6, abs=1e-6)


def test_failures_stop_samples_and_outlier_hits_one_sample():
    suite = SensorSuite(SensorConfig(scale=0.0), np.random.default_rng(6), PROJ)
    suite.set_failed("gps")
    suite.set_failed("gyro")
    msgs = run(suite, 0.5)
    assert not of(msgs, SensorGps) and not of(msgs, SensorImu) and of(msgs, SensorBaro)
    suite.set_failed("gps", False)
    suite.set_failed("gyro", False)
    suite.inject_gps_outlier(25.0)
    later = []
    for now in range(500_000, 1_500_000, 1000):
        later += suite.sample(now, truth(now))
    gps = [PROJ.to_ned(m.lat_deg, m.lon_deg, m.alt_m)[0] for m in of(later, SensorGps)]
    assert len(of(later, SensorImu)) == 250
    assert sum(abs(n - 25.0) < 1e-6 for n in gps) == 1
    assert sum(abs(n) < 1e-6 for n in gps) == len(gps) - 1
    with pytest.raises(ValueError, match="unknown sensor"):
        suite.set_failed("radar")


def test_same_seed_identical_samples():
    def go(seed):
        msgs = run(SensorSuite(SensorConfig(), np.random.default_rng(seed), PROJ), 0.5)
        return [np.r_[m.gyro_B, m.accel_B] for m in of(msgs, SensorImu)] + \
               [np.r_[m.lat_deg, m.lon_deg, m.alt_m, m.v_N] for m in of(msgs, SensorGps)]
    a, b, c = go(9), go(9), go(10)
    assert all(np.array_equal(x, y) for x, y in zip(a, b)) and len(a) == len(b)
    assert not all(np.array_equal(x, y) for x, y in zip(a, c))


def test_imu_reports_the_mean_over_its_interval_and_clips_at_its_range():
    """A 1 ms spike between IMU samples counts for its velocity change (a point sample would
    miss it or hold it for the whole period); past the range it is clipped and flagged."""
    cfg = SensorConfig(scale=0.0)  # ideal: the arithmetic shows
    suite = SensorSuite(cfg, np.random.default_rng(0), PROJ)

    def spike(a_up, at_us):
        return lambda now: truth(now, a_N=(0.0, 0.0, -a_up if now == at_us else 0.0))
    imu = of(run(suite, 0.012, spike(100.0, 5000)), SensorImu)  # samples at 0, 4, 8 ms
    assert [m.timestamp_sample_us for m in imu] == [0, 4000, 8000]
    assert imu[2].accel_B[2] == pytest.approx(-cfg.g - 100.0 / 4)  # the mean over (4, 8] ms
    assert (imu[2].accel_B[2] + cfg.g) * 0.004 == pytest.approx(-0.1)  # = the spike's dv
    assert imu[1].accel_B[2] == pytest.approx(-cfg.g) and imu[2].accel_clipping == 0
    suite = SensorSuite(cfg, np.random.default_rng(0), PROJ)
    imu = of(run(suite, 0.012, spike(500.0, 5000)), SensorImu)
    assert imu[2].accel_clipping == 4 and imu[1].accel_clipping == 0  # z only
    assert imu[2].accel_B[2] == pytest.approx((-cfg.accel_range_m_s2 - 3 * cfg.g) / 4)
