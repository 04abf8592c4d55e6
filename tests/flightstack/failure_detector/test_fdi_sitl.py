"""Rotor-failure detection in closed loop: real pybullet plant, real noisy sensors, the real
lockstep runner, our mixer and failure detector, a hover controller standing in for the NMPC.

Thesis fault profile (Stage 2 case 1): rotor 4 loses 33 % at 1 s, 66 % at 3 s, everything
at 5 s."""
import math
import re

from dataclasses import replace

import numpy as np
import pytest

from flightstack.model.m4 import NOMINAL
from fd_sitl_rig import Rig


def _loss(text):
    m = re.match(r"Motor (\d) failure detected \((\d+) % loss\)", text)
    return (int(m.group(1)), int(m.group(2))) if m else None


def _tilt_deg(q):
    return math.degrees(math.acos(max(-1.0, min(1.0, 1 - 2 * (q[1] ** 2 + q[2] ** 2)))))


@pytest.fixture(scope="module")
def thesis_profile():
    rig = Rig(seed=1)
    try:
        rig.run(1.0)
        rig.set_effectiveness([1, 1, 1, 0.67])
        rig.run(2.0)
        rig.set_effectiveness([1, 1, 1, 0.34])
        rig.run(2.0)
        rig.set_effectiveness([1, 1, 1, 0.0])
        rig.run(1.0)
        yield rig
    finally:
        rig.close()


def test_profile_no_alarm_before_the_fault(thesis_profile):
    rig = thesis_profile
    assert not rig.any_flag(before_s=1.0)
    eff = np.array([s.effectiveness for s in rig.fd_log if 0.3e6 < s.timestamp_us < 1e6])
    assert eff.min() > 0.9


def test_profile_right_rotor_flagged_within_half_a_second(thesis_profile):
    rig = thesis_profile
    t_flag = rig.first_flag_time(3, after_s=1.0)
    assert t_flag is not None and t_flag - 1.0 <= 0.5
    # Only rotor 4, all the way through.
    assert all(s.motor_failure_mask in (0, 0b1000) for s in rig.fd_log)
    assert rig.fd_at(5.99).motor_failure_mask == 0b1000


@pytest.mark.parametrize("t_step, truth", [(1.0, 0.67), (3.0, 0.34), (5.0, 0.0)])
def test_profile_estimate_within_0_1_one_second_after_each_step(thesis_profile, t_step, truth):
    s = thesis_profile.fd_at(t_step + 0.99)
    assert abs(s.effectiveness[3] - truth) < 0.1, s.effectiveness
    np.testing.assert_allclose(s.effectiveness[:3], 1.0, atol=0.1)


def test_profile_complete_loss_is_seen_within_50_ms(thesis_profile):
    rig = thesis_profile
    below = [s.timestamp_us * 1e-6 for s in rig.fd_log if s.timestamp_us >= 5.0e6 and s.effectiveness[3] < 0.15]
    assert below and below[0] - 5.0 <= 0.05


def test_profile_operator_messages_name_the_loss(thesis_profile):
    rig = thesis_profile
    msgs = [(t.timestamp_us * 1e-6, _loss(t.text)) for t in rig.texts if _loss(t.text)]
    assert [m[1][0] for m in msgs] == [4, 4, 4]
    for (t, (_, loss)), (t_step, expected) in zip(msgs, [(1.0, 33), (3.0, 66), (5.0, 100)]):
        assert 0 < t - t_step <= 0.5
        assert abs(loss - expected) <= 10
    assert msgs[2][0] - 5.0 <= 0.2  # complete loss announced within 0.2 s
    assert all(t.severity == 2 for t in rig.texts)


def test_profile_allocation_with_the_estimate_keeps_the_attitude(thesis_profile):
    """CA_FAILURE_MODE 2 (default): bounds scaled by the estimate keep roll/pitch within a
    few degrees through the partial losses (yaw is free: three-and-a-bit rotors, no posture
    change from this stand-in controller)."""
    rig = thesis_profile
    tilt = [_tilt_deg(g.q_NB) for g in rig.truth_log if 1.0e6 <= g.timestamp_us < 5.0e6]
    assert max(tilt) < 8.0
    alt = [g.p_N[2] for g in rig.truth_log if g.timestamp_us < 5.0e6]
    assert max(abs(z + 5.0) for z in alt) < 0.3
    assert rig.mixer.core.fallback_count == 0


@pytest.mark.parametrize("fd_model", [NOMINAL, "mismatched"], ids=["matched", "mismatched"])
def test_complete_loss_from_healthy_is_flagged_within_50_ms(fd_model):
    rig = Rig(seed=4, fd_model=MISMATCHED if fd_model == "mismatched" else fd_model)
    try:
        rig.run(1.0)
        rig.set_effectiveness([1, 0.0, 1, 1])  # rotor 2 (rear left) stops producing thrust
        rig.run(0.6)
    finally:
        rig.close()
    assert not rig.any_flag(before_s=1.0)
    t_flag = rig.first_flag_time(1, after_s=1.0)
    assert t_flag is not None and t_flag - 1.0 <= 0.05
    assert all(s.motor_failure_mask in (0, 0b0010) for s in rig.fd_log)
    msgs = [_loss(t.text) for t in rig.texts]
    assert msgs and msgs[0][0] == 2 and msgs[0][1] >= 90


def _aggressive_attitude(t):
    roll = math.radians(35) * math.sin(2 * math.pi * 0.8 * t)
    pitch = math.radians(25) * math.sin(2 * math.pi * 0.5 * t + 1)
    yaw = math.radians(120) * (1 if (t // 2) % 2 else 0)  # 120 deg heading steps
    return roll, pitch, yaw


_W1 = 2 * math.pi * np.array([0.7, 0.9, 1.1, 0.6])
_W2 = 2 * math.pi * np.array([1.1, 0.8, 0.5, 1.3])


def _leg_motion(t):
    # phi_i = a_i (1 - cos w_i t): every leg swinging at its own pace (asymmetric posture).
    a, b = np.array([0.25, 0.15, 0.1, 0.3]), np.array([0.15, 0.25, 0.2, 0.1])
    return a * _W1 ** 2 * np.cos(_W1 * t), b * _W2 ** 2 * np.cos(_W2 * t)


# The detector's own model off from the plant's: 5 % heavier body, reaction moment +10 %,
# rotor time constant 30 ms instead of 20 ms.
MISMATCHED = replace(NOMINAL, body_mass_kg=NOMINAL.body_mass_kg * 1.05, k_moment=NOMINAL.k_moment * 1.1,
                     motor_time_constant_s=0.03)


@pytest.mark.parametrize("fd_model", [NOMINAL, MISMATCHED], ids=["matched", "mismatched"])
def test_no_false_alarm_through_aggressive_manoeuvres(fd_model):
    """Roll +-35 deg, pitch +-25 deg, 120 deg heading steps, rates to ~6 rad/s, all four legs
    moving asymmetrically (joint accelerations to ~12 rad/s^2), with sensor noise."""
    rig = Rig(seed=2, p0=(0.0, 0.0, -20.0), attitude_fn=_aggressive_attitude, joint_fn=_leg_motion,
              fd_model=fd_model)
    try:
        rig.run(8.0)
    finally:
        rig.close()
    assert not rig.any_flag()
    assert not rig.texts
    eff = np.array([s.effectiveness for s in rig.fd_log if s.timestamp_us > 0.3e6])
    assert eff.min() > 0.85
    # It really was aggressive.
    w = np.array([g.w_B for g in rig.truth_log])
    assert np.abs(w).max() > 4.0
    assert max(_tilt_deg(g.q_NB) for g in rig.truth_log) > 30
    assert np.ptp(np.array([g.phi for g in rig.truth_log]), axis=0).min() > 0.15


def test_estimate_in_allocation_beats_ignoring_it(thesis_profile):
    """Issue 5: measure allocation with and without the effectiveness estimate narrowing the
    bounds. Same seed and partial-loss profile with CA_FAILURE_MODE 0 (ignore): worse."""
    rig = Rig(seed=1, params={"CA_FAILURE_MODE": 0})
    try:
        rig.run(1.0)
        rig.set_effectiveness([1, 1, 1, 0.67])
        rig.run(2.0)
        rig.set_effectiveness([1, 1, 1, 0.34])
        rig.run(2.0)
    finally:
        rig.close()

    def worst_tilt(r):
        return max(_tilt_deg(g.q_NB) for g in r.truth_log if 1.0e6 <= g.timestamp_us < 5.0e6)

    with_estimate, ignoring = worst_tilt(thesis_profile), worst_tilt(rig)
    assert ignoring > 2 * with_estimate, (with_estimate, ignoring)
    # Ignoring it, the detector still sees the fault (it does not depend on the allocation).
    assert rig.first_flag_time(3, after_s=1.0) - 1.0 <= 0.5


def _sudden_loss(rotor: int, lost: float, seed: int) -> Rig:
    rig = Rig(seed=seed)
    try:
        rig.run(1.0)
        eff = np.ones(4)
        eff[rotor] = 1.0 - lost
        rig.set_effectiveness(eff)
        rig.run(1.05)
    finally:
        rig.close()
    return rig


@pytest.mark.parametrize("rotor", [0, 1, 2, 3])
def test_sudden_complete_loss_of_any_rotor_is_flagged_within_50_ms(rotor):
    """Detected from the IMU alone (the fast residual test), never told."""
    rig = _sudden_loss(rotor, 1.0, seed=20 + rotor)
    t_flag = rig.first_flag_time(rotor, after_s=1.0)
    assert not rig.any_flag(before_s=1.0)
    assert t_flag is not None and t_flag - 1.0 <= 0.05
    assert all(s.motor_failure_mask in (0, 1 << rotor) for s in rig.fd_log)
    assert rig.fd_at(t_flag).effectiveness[rotor] < 0.15  # the estimate moved with the flag
    assert abs(rig.fd_at(2.0).effectiveness[rotor]) < 0.05


@pytest.mark.parametrize("rotor, lost", [(0, 0.33), (2, 0.33), (1, 0.66), (3, 0.66)])
def test_sudden_partial_loss_is_flagged_within_0_3_s_and_estimated_within_0_05(rotor, lost):
    rig = _sudden_loss(rotor, lost, seed=30 + rotor)
    t_flag = rig.first_flag_time(rotor, after_s=1.0)
    assert not rig.any_flag(before_s=1.0)
    assert t_flag is not None and t_flag - 1.0 <= 0.3
    assert all(s.motor_failure_mask in (0, 1 << rotor) for s in rig.fd_log)
    assert abs(rig.fd_at(2.0).effectiveness[rotor] - (1.0 - lost)) < 0.05
    # The fast path moves the estimate within milliseconds either way; only a loss of at least
    # M4_FD_SUD_FLAG (0.5) is flagged at once, a smaller one after the slow path's 0.1 s test.
    assert rig.fd_at(1.05).effectiveness[rotor] < 1.0 - 0.8 * lost
    if lost < 0.5:
        assert t_flag - 1.0 >= 0.1
    else:
        assert t_flag - 1.0 <= 0.05


def test_injection_goes_through_the_commander_and_is_gated_by_sys_failure_en():
    """The rig has no back door into the plant: with SYS_FAILURE_EN = 0 the commander refuses
    the INJECT_FAILURE and the rotor keeps all of its thrust."""
    from flightstack import mav_enums as mav
    from flightstack.modules.commander.config import commander_config

    rig = Rig(seed=0, params={"SYS_FAILURE_EN": 0})
    try:
        assert rig.inject_slow(4, 1.0) == mav.RESULT_DENIED
        rig.run(0.05)
        assert rig.runner.effectiveness.tolist() == [1.0, 1.0, 1.0, 1.0]
        rig.params.set("SYS_FAILURE_EN", 1)
        rig.commander.set_params(commander_config(rig.params))
        assert rig.inject_slow(4, 0.25) == mav.RESULT_ACCEPTED
        rig.run(0.05)
        assert rig.runner.effectiveness.tolist() == [1.0, 1.0, 1.0, 0.75]
    finally:
        rig.close()
