"""The failure detector on the plant with aerodynamics: the drag its residual models (body and
rotor drag from the estimated velocity, flightstack.model.drag) keeps fast flight from reading
as lost thrust. Real pybullet plant with sitl.aero, real sensors, the real detector."""
import math

import numpy as np
import pytest

from flightstack.model.m4 import NOMINAL
from fd_sitl_rig import Rig
from sitl.aero import Aerodynamics

PITCH_RAD = -0.3  # nose down: accelerates forward to ~12 m/s in 6 s, drag growing all the way


def _dash(t):
    return 0.0, (PITCH_RAD if 0.5 <= t < 6.5 else 0.0), 0.0


def _fly(drag_en: int, fault_at_s: float | None = None):
    rig = Rig(seed=4, p0=(0.0, 0.0, -30.0), attitude_fn=_dash, params={"M4_FD_DRAG_EN": drag_en})
    rig.plant.aero = Aerodynamics(NOMINAL)
    try:
        if fault_at_s is None:
            rig.run(8.0)
        else:
            rig.run(fault_at_s)
            rig.set_effectiveness([1, 1, 0.5, 1])
            rig.run(1.0)
    finally:
        rig.close()
    return rig


@pytest.fixture(scope="module")
def dashes():
    return {en: _fly(en) for en in (1, 0)}


def _wander(rig):
    eff = np.array([s.effectiveness for s in rig.fd_log if s.timestamp_us > 0.3e6])
    return float(np.abs(eff - 1.0).max())


def test_a_dash_at_speed_raises_no_alarm_with_the_drag_model(dashes):
    rig = dashes[1]
    speed = max(math.hypot(g.v_N[0], g.v_N[1]) for g in rig.truth_log)
    assert speed > 10.0  # it really flew fast, in air
    assert not rig.any_flag() and not rig.texts
    assert _wander(rig) < 0.08


def test_without_the_drag_model_the_same_dash_reads_as_lost_thrust(dashes):
    # The term is what keeps the estimate home: without it the same flight strays much further.
    assert _wander(dashes[0]) > 2.0 * _wander(dashes[1]), (_wander(dashes[0]), _wander(dashes[1]))


def test_a_real_loss_at_speed_is_still_found():
    rig = _fly(1, fault_at_s=5.0)  # ~10 m/s, rotor 3 loses half
    t = rig.first_flag_time(2, after_s=5.0)
    assert t is not None and t - 5.0 <= 0.5
    assert abs(rig.fd_at(5.9).effectiveness[2] - 0.5) <= 0.1
    assert not rig.any_flag(before_s=5.0)
