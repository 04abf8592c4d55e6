"""Reference trajectories: limits, cornering speed, collocation, braking."""
import math

import numpy as np
import pytest

from flightstack.lib.navigator.refs import BrakeRef
from flightstack.lib.trajectory import Path, TimedPath, TrajectoryLimits, collocate

AGILE = TrajectoryLimits(cruise=14.5, acc_hor=10.0, jerk=40.0, acc_lat=31.9)


def corner(angle_deg, margin=1.0, leg=100.0, z=-10.0):
    th = math.radians(angle_deg)
    pts = [[0, 0, z], [leg, 0, z], [leg + leg * math.cos(th), leg * math.sin(th), z]]
    return Path(pts, margins=[margin]), np.array(pts)


def profile(tp):
    t = np.arange(0.0, tp.duration + 0.5, 0.01)
    p, v, a = tp.sample(t)
    s, sp, at = tp.state(t)
    return t, p, v, a, sp, at


@pytest.mark.parametrize("angle", [30, 60, 90, 120])
def test_agile_corner_within_limits(angle):
    path, pts = corner(angle, margin=1.6)
    tp = TimedPath(path, AGILE)
    t, p, v, a, sp, at = profile(tp)
    assert sp.max() <= 14.5 * 1.001
    assert np.abs(at).max() <= 10.0 * 1.02
    jerk = np.abs(np.diff(at)) / 0.01
    assert jerk.max() <= 40.0 * 1.05
    r = path.corner_radius[1]
    k = np.argmin(np.linalg.norm(p - pts[1], axis=1))
    assert np.linalg.norm(p[k] - pts[1]) == pytest.approx(1.6, abs=0.01)  # the arc passes `margin` away
    v_corner = sp[k]
    assert v_corner <= math.sqrt(31.9 * r) * 1.03  # lateral acceleration limit through the corner
    lat = np.linalg.norm(a - at[:, None] * v / np.maximum(sp, 1e-9)[:, None], axis=1)
    assert lat.max() <= 31.9 * 1.08
    assert np.allclose(p[-1], pts[-1], atol=1e-6) and sp[-1] == pytest.approx(0.0, abs=1e-6)
    assert sp[0] == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("angle", [90, 120, 150])
def test_arc_is_flown_at_its_lateral_limit_speed_without_braking_inside(angle):
    """The jerk smoothing lags the raw profile: unless the arc speed is held a little beyond
    the arc, the smoothed profile brakes inside it and dips below sqrt(a_lat r)."""
    path, pts = corner(angle, margin=1.6)
    tp = TimedPath(path, AGILE)
    t, p, v, a, sp, at = profile(tp)
    arc = next(pc for pc in path.pieces if pc.is_arc)
    s, _, _ = tp.state(t)
    on_arc = (s >= arc.s0) & (s <= arc.s0 + arc.length)
    v_arc = min(14.5, math.sqrt(31.9 * arc.radius))
    assert sp[on_arc].min() >= 0.995 * v_arc and sp[on_arc].max() <= 1.005 * v_arc
    assert np.abs(at[on_arc]).max() <= 0.5  # no braking on top of the lateral acceleration
    assert np.linalg.norm(a[on_arc], axis=1).max() <= 31.9 * 1.02


def test_corner_speed_falls_with_the_turn_angle_and_matches_the_thesis_shape():
    speeds = {}
    for angle in (30, 60, 90, 120):
        path, pts = corner(angle, margin=1.6)
        t, p, v, a, sp, at = profile(TimedPath(path, AGILE))
        speeds[angle] = sp[np.argmin(np.linalg.norm(p - pts[1], axis=1))]
    assert speeds[30] == pytest.approx(14.5, abs=0.1)  # a gentle turn keeps cruise
    assert speeds[30] >= speeds[60] - 1e-3 and speeds[60] > speeds[90] > speeds[120]
    assert speeds[120] < 8.0  # thesis: below 8 m/s in the 120 deg turn


def test_vertical_legs_respect_climb_and_descent_limits():
    lim = TrajectoryLimits(v_up=2.0, v_down=1.0, acc_up=3.0, acc_down=2.0, jerk=10.0)
    for z1, vmax, amax in ((-20.0, 2.0, 3.0), (20.0, 1.0, 2.0)):
        tp = TimedPath(Path([[0, 0, 0], [0, 0, z1]]), lim)
        t, p, v, a, sp, at = profile(tp)
        assert sp.max() == pytest.approx(vmax, rel=0.01)
        assert np.abs(at).max() <= amax * 1.02
        assert p[-1, 2] == pytest.approx(z1)


def test_leg_speeds_apply_per_leg():
    path = Path([[0, 0, 0], [50, 0, 0], [100, 0, 0.0]], margins=[1.0])
    tp = TimedPath(path, TrajectoryLimits(cruise=8.0, acc_hor=3.0), leg_speeds=[3.0, 8.0])
    t, p, v, a, sp, at = profile(tp)
    assert sp[p[:, 0] < 45].max() <= 3.0 * 1.01 and sp.max() == pytest.approx(8.0, rel=0.01)


def test_reversal_stops_at_the_vertex():
    tp = TimedPath(Path([[0, 0, 0], [10, 0, 0], [0, 0, 0]], margins=[1.0]), TrajectoryLimits())
    t, p, v, a, sp, at = profile(tp)
    k = np.argmax(p[:, 0])
    assert p[k, 0] == pytest.approx(10.0, abs=0.01) and sp[k] < 0.2


def test_collocation_starts_at_the_vehicle_and_joins_the_plan():
    t = np.arange(41) * 0.05
    p_ref = np.stack([5.0 * t, np.zeros_like(t), np.full_like(t, -10.0)], axis=1)
    v_ref = np.tile([5.0, 0.0, 0.0], (41, 1))
    a_ref = np.zeros((41, 3))
    p0, v0 = np.array([0.0, 1.0, -9.5]), np.array([4.0, -1.0, 0.5])
    p, v, a = collocate(t, p_ref, v_ref, a_ref, p0, v0)
    assert np.allclose(p[0], p0) and np.allclose(v[0], v0)
    assert np.allclose(p[-1], p_ref[-1]) and np.allclose(v[-1], v_ref[-1])
    # velocity is the derivative of position, acceleration of velocity (finite differences)
    assert np.allclose(np.gradient(p, t, axis=0)[1:-1], v[1:-1], atol=0.05)
    assert np.allclose(np.gradient(v, t, axis=0)[2:-2], a[2:-2], atol=0.2)


def test_brake_stops_within_the_limits():
    lim = TrajectoryLimits(acc_hor=3.0, jerk=4.0)
    b = BrakeRef(np.zeros(3), np.array([5.0, 0.0, 0.0]), 0, lim)
    t = np.arange(0, 5, 0.01)
    p, v, a = b.sample(t)
    assert np.abs(a[:, 0]).max() <= 3.0 + 1e-9
    assert np.abs(np.diff(a[:, 0]) / 0.01).max() <= 4.0 * 1.1
    assert v[-1, 0] == 0.0 and p[-1, 0] == pytest.approx(0.5 * 5.0 * b.T)
