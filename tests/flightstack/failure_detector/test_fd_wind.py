"""The wind the failure detector learns from the drag in its in-plane force residual: real
pybullet plant with sitl.aero's wind and turbulence, real sensors, the real detector. The
wind is the plant's secret; the detector sees only the IMU, the state and its own commands."""
import math

import numpy as np
import pytest

from flightstack.model.m4 import NOMINAL
from flightstack.topics import Wind
from fd_sitl_rig import Rig
from sitl.aero import Aerodynamics


def _hover(wind_N, gust=0.0, yaw=0.0, fault=None, seconds=6.0, wind_en=1):
    """Hover at 30 m for `seconds`; returns (rig, [(t_s, wind estimate, plant's wind)])."""
    rig = Rig(seed=4, p0=(0.0, 0.0, -30.0), yaw_ref=yaw, params={"M4_FD_DRAG_EN": 1, "M4_FD_WIND_EN": wind_en})
    rig.plant.aero = Aerodynamics(NOMINAL, wind_N=wind_N, gust_std_m_s=gust, rng=np.random.default_rng(3))
    sub = rig.bus.subscribe(Wind, maxlen=1000)
    trace = []
    try:
        for k in range(int(seconds * 10)):
            if fault is not None and k == int(fault[0] * 10):
                rig.set_effectiveness(fault[1])
            rig.run(0.1)
            w = list(sub.drain())[-1]
            true = np.asarray(rig.plant.aero.wind_N[:2]) + np.asarray(rig.plant.aero.gust_N[:2])
            trace.append((k * 0.1 + 0.1, w, true))
    finally:
        rig.close()
    return rig, trace


def _err(trace, after_s):
    return max(math.hypot(w.windspeed_north - t[0], w.windspeed_east - t[1]) for s, w, t in trace if s >= after_s)


@pytest.mark.parametrize("wind_N, yaw", [((6.0, 0.0, 0.0), 0.0), ((0.0, 4.0, 0.0), 0.7)])
def test_a_steady_wind_is_learnt_within_a_metre_per_second(wind_N, yaw):
    # The accelerometer's bias (0.03 m/s^2, 0.2 N of in-plane force here) reads as 0.6 m/s of
    # crosswind: across a hover's airflow only the rotors' drag (0.3 N per m/s) sees the wind.
    # Without sensor errors the estimate is exact to 0.05 m/s.
    rig, trace = _hover(wind_N, yaw=yaw)
    assert _err(trace, after_s=2.0) < 0.9
    w = trace[-1][1]
    assert math.hypot(w.windspeed_north - wind_N[0], w.windspeed_east - wind_N[1]) < 0.8
    assert math.sqrt(w.variance_north) < 1.0  # and it says it knows
    assert not rig.any_flag() and not rig.texts


def test_gusts_are_followed():
    # Dryden turbulence of 1.5 m/s on a 6 m/s mean: the estimate follows the plant's wind
    # (mean and gust) far better than the mean alone would.
    _, trace = _hover((6.0, 0.0, 0.0), gust=1.5, seconds=8.0)
    late = [(w, t) for s, w, t in trace if s >= 2.0]
    err = np.array([[w.windspeed_north - t[0], w.windspeed_east - t[1]] for w, t in late])
    gust = np.array([[t[0] - 6.0, t[1]] for _, t in late])
    assert np.sqrt((err ** 2).sum(1).mean()) < 0.5 * np.sqrt((gust ** 2).sum(1).mean())


def test_a_real_loss_in_wind_is_found_and_leaves_the_wind_in_place():
    rig, trace = _hover((6.0, 0.0, 0.0), fault=(4.0, [1, 1, 0.5, 1]), seconds=6.0)
    t = rig.first_flag_time(2, after_s=4.0)
    assert t is not None and t - 4.0 <= 0.3
    assert abs(rig.fd_at(5.5).effectiveness[2] - 0.5) <= 0.1
    assert not rig.any_flag(before_s=4.0)
    assert _err(trace, after_s=2.0) < 0.9  # the loss is not mistaken for wind


def test_disabled_it_reports_no_knowledge():
    _, trace = _hover((6.0, 0.0, 0.0), seconds=1.0, wind_en=0)
    w = trace[-1][1]
    assert (w.windspeed_north, w.windspeed_east) == (0.0, 0.0) and math.isinf(w.variance_north)


def test_a_broken_sample_leaves_the_wind_as_it_was():
    from flightstack.lib.failure_detector.wind import WindEstimator
    from flightstack.model.drag import rotor_drag_coeff
    est = WindEstimator(rotor_drag_coeff(NOMINAL))
    y = np.zeros(6)
    y[3] = math.nan
    before = (est.w_N.copy(), est.P.copy())
    est.step(0.004, y, np.zeros((6, 4)), np.eye(6), np.ones(4), np.eye(4) * 0.01, np.eye(3),
             [1.0, 0.0, 0.0], np.full(4, 14.0), np.tile([0.0, 0.0, -1.0], (4, 1)))
    assert np.array_equal(est.w_N, before[0]) and np.array_equal(est.P, before[1])
    y[3] = 0.5  # a finite one moves it
    est.step(0.004, y, np.zeros((6, 4)), np.eye(6), np.ones(4), np.eye(4) * 0.01, np.eye(3),
             [1.0, 0.0, 0.0], np.full(4, 14.0), np.tile([0.0, 0.0, -1.0], (4, 1)))
    assert np.all(np.isfinite(est.w_N)) and not np.array_equal(est.w_N, before[0])
