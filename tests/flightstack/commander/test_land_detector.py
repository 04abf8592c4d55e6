"""Land detector hysteresis: ground contact -> maybe landed -> landed, in air at once."""
import math

import numpy as np
import pytest

from flightstack.lib.commander.land_detector import (Hysteresis, LandDetector, LandDetectorInput,
                                                     LandDetectorParams)

W = 58.86


def run(ld, t0_s, seconds, **kw):
    out = None
    t = t0_s
    for _ in range(int(round(seconds / 0.02))):
        t += 0.02
        args = dict(armed=True, v_N=np.zeros(3), w_B=np.zeros(3), thrust_total_N=0.1 * W, weight_N=W)
        args.update(kw)
        out = ld.step(int(round(t * 1e6)), LandDetectorInput(**args))
    return out, t


def test_hysteresis_times_each_direction():
    h = Hysteresis(False, time_from_false_us=300, time_from_true_us=0)
    assert not h.update(0, True)
    assert not h.update(299, True)
    assert h.update(300, True)
    assert not h.update(301, False)


def test_disarmed_is_landed():
    ld = LandDetector()
    out = ld.step(0, LandDetectorInput(False, np.array([5.0, 0, 0]), np.zeros(3), W, W))
    assert out.landed and out.maybe_landed and out.ground_contact


def test_in_air_at_once_then_stages_a_third_of_trig_time_each():
    ld = LandDetector(LandDetectorParams(trig_time_s=0.9))
    out, t = run(ld, 0.0, 0.1, thrust_total_N=W)  # hover thrust: in air immediately
    assert not out.landed and not out.maybe_landed
    out, t = run(ld, t, 0.9, thrust_total_N=W, v_N=np.array([0.0, 0.0, 0.7]))  # descending
    assert not out.ground_contact
    stages = {}
    for _ in range(100):  # touchdown: still, low thrust
        out, t = run(ld, t, 0.02)
        for name in ("ground_contact", "maybe_landed", "landed"):
            if getattr(out, name) and name not in stages:
                stages[name] = t - 1.0 - 0.02
    assert stages["ground_contact"] == pytest.approx(0.3, abs=0.03)
    assert stages["maybe_landed"] == pytest.approx(0.6, abs=0.03)
    assert stages["landed"] == pytest.approx(0.9, abs=0.03)
    out, t = run(ld, t, 0.02, thrust_total_N=0.8 * W)  # spool up: in air again at once
    assert not out.landed


@pytest.mark.parametrize("kw", [dict(v_N=np.array([0.0, 0.0, 0.6])), dict(v_N=np.array([1.6, 0.0, 0.0])),
                                dict(w_B=np.array([0.0, 0.0, math.radians(25)])),
                                dict(thrust_total_N=0.5 * W)])
def test_motion_rotation_or_thrust_prevent_landing(kw):
    ld = LandDetector()
    run(ld, 0.0, 0.1, thrust_total_N=W)
    out, _ = run(ld, 0.1, 3.0, **kw)
    assert not out.landed


def test_a_stopped_commanded_descent_is_ground_contact_despite_thrust():
    ld = LandDetector()
    run(ld, 0.0, 0.1, thrust_total_N=W)
    out, _ = run(ld, 0.1, 1.0, thrust_total_N=0.5 * W, descent_commanded=True)
    assert out.ground_contact and not out.maybe_landed  # maybe landed still needs low thrust


def test_rocking_on_the_ground_at_idle_thrust_stays_landed():
    # After touching down with a rotor dead the robot rocks on its wheels: rates and small
    # velocities must not read as a take-off (the navigator would hold position and lift off).
    ld = LandDetector()
    run(ld, 0.0, 0.1, thrust_total_N=W)
    out, t = run(ld, 0.1, 3.0)
    assert out.landed
    out, t = run(ld, t, 1.0, w_B=np.array([0.6, 0.0, 0.0]), v_N=np.array([0.0, 0.0, 0.6]))
    assert out.landed
    out, t = run(ld, t, 0.02, thrust_total_N=0.8 * W)  # only rising thrust leaves landed
    assert not out.landed
