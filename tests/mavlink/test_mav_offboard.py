"""Offboard setpoint parsing (pure): the type_mask combinations MAVSDK sends, the frames,
and the bad input that is refused with a reason instead of becoming a setpoint."""
import math

import numpy as np
import pytest

from mavlink.protocols.offboard import OffboardRefusal, position_target

NAN = float("nan")
IG_POS, IG_VEL, IG_ACC, IG_YAW, IG_RATE = 0x7, 0x38, 0x1C0, 1024, 2048
POS = IG_VEL | IG_ACC | IG_RATE  # MAVSDK set_position_ned
VEL = IG_POS | IG_ACC | IG_RATE  # set_velocity_ned
VEL_BODY = IG_POS | IG_ACC | IG_YAW  # set_velocity_body


def test_position_ned_as_mavsdk_sends_it():
    sp = position_target(7, POS, 1, (1.0, 2.0, -3.0), (0.0, 0.0, 0.0), 0.5, 0.0)
    assert sp.timestamp_us == 7
    assert np.allclose(sp.p_N, [1, 2, -3]) and np.all(np.isnan(sp.v_N))
    assert sp.yaw_rad == 0.5 and math.isnan(sp.yaw_rate_rad_s)


def test_velocity_ned_ignores_position():
    sp = position_target(0, VEL, 1, (9.0, 9.0, 9.0), (1.0, -0.5, 0.2), 0.0, 0.0)
    assert np.all(np.isnan(sp.p_N)) and np.allclose(sp.v_N, [1.0, -0.5, 0.2])


def test_velocity_body_is_rotated_by_heading_and_keeps_the_yaw_rate():
    sp = position_target(0, VEL_BODY, 8, (0, 0, 0), (1.0, 0.0, 0.0), NAN, 0.3,
                         p_N=np.array([5.0, 5.0, -5.0]), heading=math.pi / 2)
    assert np.allclose(sp.v_N, [0.0, 1.0, 0.0], atol=1e-12)  # forward = east when facing east
    assert math.isnan(sp.yaw_rad) and sp.yaw_rate_rad_s == 0.3


def test_body_offset_position_is_relative_to_the_vehicle():
    sp = position_target(0, POS, 9, (2.0, 0.0, 0.0), (0, 0, 0), 0.0, 0.0,
                         p_N=np.array([1.0, 1.0, -5.0]), heading=math.pi)
    assert np.allclose(sp.p_N, [-1.0, 1.0, -5.0])
    assert sp.yaw_rad == pytest.approx(math.pi)


@pytest.mark.parametrize("mask,frame,pos,vel,yaw,rate,why", [
    (POS, 1, (NAN, 0.0, -5.0), (0, 0, 0), 0.0, 0.0, "x is nan"),
    (VEL, 1, (0, 0, 0), (1.0, math.inf, 0.0), 0.0, 0.0, "vy is inf"),
    (POS, 1, (0.0, 0.0, -5.0), (0, 0, 0), NAN, 0.0, "yaw not finite"),
    (POS, 6, (0.0, 0.0, -5.0), (0, 0, 0), 0.0, 0.0, "frame 6 unsupported"),
    (IG_POS | IG_VEL | IG_YAW | IG_RATE, 1, (0, 0, 0), (0, 0, 0), 0.0, 0.0, "accel/force unsupported"),
    (IG_POS | IG_VEL | IG_ACC | IG_YAW | IG_RATE, 1, (0, 0, 0), (0, 0, 0), 0.0, 0.0, "no field used"),
    (0xFFFF, 1, (0, 0, 0), (0, 0, 0), 0.0, 0.0, "accel/force unsupported"),
])
def test_bad_setpoints_are_refused_with_a_reason(mask, frame, pos, vel, yaw, rate, why):
    r = position_target(0, mask, frame, pos, vel, yaw, rate, p_N=np.zeros(3), heading=0.0)
    assert isinstance(r, OffboardRefusal) and why in r.text
    assert r.text.startswith("Offboard ignored: ") and len(r.text) <= 50


def test_relative_frame_without_an_estimate_is_refused():
    r = position_target(0, POS, 7, (1.0, 0.0, 0.0), (0, 0, 0), 0.0, 0.0)
    assert isinstance(r, OffboardRefusal) and "no position estimate" in r.text


def test_a_nan_in_an_ignored_field_is_fine():
    sp = position_target(0, POS, 1, (1.0, 2.0, -3.0), (NAN, NAN, NAN), 0.0, NAN)
    assert np.allclose(sp.p_N, [1, 2, -3])
