"""Failure-detector pieces with scripted inputs: isolation timing and messages, PX4's
attitude check, injected motor stops through the module."""
import math

import numpy as np

from flightstack.bus import Bus
from flightstack.lib.failure_detector import (AttitudeCheckConfig, AttitudeFailureCheck, IsolationConfig,
                                              RotorFailureIsolator)
from flightstack.lib.rotation import euler_to_quat
from flightstack.model.m4 import NOMINAL
from flightstack.modules.failure_detector.module import FailureDetectorModule
from flightstack.params import ParamStore
from flightstack.topics import (ArmingState, FailureDetectorStatus, FailureInjection, NavState, StatusText,
                                VehicleState, VehicleStatus)

DT_US = 4000


def _feed(iso, t0_us, seconds, eta4):
    events = []
    for k in range(int(round(seconds * 1e6 / DT_US))):
        t = t0_us + k * DT_US
        events += [(t, e) for e in iso.step(t, np.array([1.0, 1.0, 1.0, eta4]))]
    return t0_us + int(round(seconds * 1e6)), events


def test_isolation_flags_after_the_trigger_time_and_names_the_loss():
    iso = RotorFailureIsolator(4, IsolationConfig(threshold=0.8, trigger_s=0.1))
    t, ev = _feed(iso, 0, 1.0, 1.0)
    assert iso.mask == 0 and not ev
    t, ev = _feed(iso, t, 0.06, 0.5)  # a dip shorter than the trigger time
    t, ev2 = _feed(iso, t, 0.5, 1.0)
    assert iso.mask == 0 and not ev and not ev2
    t_step = t
    t, ev = _feed(iso, t, 1.0, 0.67)
    assert iso.mask == 0b1000
    assert (iso.flag_time_us[3] - t_step) * 1e-6 <= 0.1 + 1e-9
    assert [e.text for _, e in ev] == ["Motor 4 failure detected (33 % loss)"]
    assert ev[0][1].severity == 2 and ev[0][1].rotor == 3
    t, ev = _feed(iso, t, 1.0, 0.34)  # progressive: announced again with the new loss
    assert [e.text for _, e in ev] == ["Motor 4 failure detected (66 % loss)"]
    t, ev = _feed(iso, t, 1.0, 0.0)
    assert [e.text for _, e in ev] == ["Motor 4 failure detected (100 % loss)"]
    t, ev = _feed(iso, t, 0.5, 1.0)
    assert iso.mask == 0b1000  # not cleared yet (clear time 1 s)
    t, ev = _feed(iso, t, 0.6, 1.0)
    assert iso.mask == 0 and [e.text for _, e in ev] == ["Motor 4 effectiveness restored"]


def test_isolation_does_not_judge_while_disabled():
    iso = RotorFailureIsolator()
    for k in range(100):
        iso.step(k * DT_US, np.array([0.1, 1, 1, 1]), enabled=False)
    assert iso.mask == 0


def test_attitude_failure_needs_the_trigger_time():
    chk = AttitudeFailureCheck(AttitudeCheckConfig(60.0, 60.0, 0.3, 0.3))
    q_ok = euler_to_quat(math.radians(50), math.radians(-40), 1.0)
    q_roll = euler_to_quat(math.radians(70), 0.0, 0.0)
    q_pitch = euler_to_quat(0.0, math.radians(-65), 0.0)
    t = 0
    for _ in range(100):
        assert chk.step(t, q_ok) == (False, False)
        t += DT_US
    t0 = t
    while t - t0 < 290_000:
        assert chk.step(t, q_roll) == (False, False)
        t += DT_US
    for _ in range(5):
        r, p = chk.step(t, q_roll)
        t += DT_US
    assert r and not p
    assert chk.step(t, q_ok) == (False, False)  # clears at once
    t0 = t
    while t - t0 <= 310_000:
        r, p = chk.step(t, q_pitch)
        t += DT_US
    assert p and not r


def test_an_injected_failure_never_reaches_the_detector():
    """No oracle: INJECT_FAILURE changes the plant only; the detector must find the loss."""
    bus = Bus()
    params = ParamStore.default()
    fd = FailureDetectorModule(bus, params, NOMINAL)
    bus.publish(VehicleStatus(0, NavState.AUTO_LOITER, ArmingState.ARMED))
    bus.publish(VehicleState(0, 0, np.zeros(3), np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(3)))
    texts = bus.subscribe(StatusText)
    for k, f in enumerate([FailureInjection(4000, 101, 1, 2), FailureInjection(8000, 101, 5, 3, 0.5),
                           FailureInjection(12000, 101, 1, 0)]):
        bus.publish(f)
        fd.update(4000 * (k + 1))
        s = bus.latest(FailureDetectorStatus)
        assert s.motor_failure_mask == 0
        np.testing.assert_array_equal(s.effectiveness, np.ones(4))
    assert not list(texts.drain())


def test_attitude_limits_come_from_parameters():
    bus = Bus()
    params = ParamStore.default()
    params.set_many({"FD_FAIL_R": 90.0, "FD_FAIL_R_TTRI": 0.1})
    fd = FailureDetectorModule(bus, params, NOMINAL)
    bus.publish(VehicleStatus(0, NavState.AUTO_LOITER, ArmingState.ARMED))
    q = euler_to_quat(math.radians(75), 0, 0)
    for k in range(60):
        bus.publish(VehicleState(k * DT_US, k * DT_US, np.zeros(3), np.zeros(3), q, np.zeros(3)))
        fd.update(k * DT_US)
    assert not bus.latest(FailureDetectorStatus).fd_roll  # 75 deg is inside 90
    params.set("FD_FAIL_R", 70.0)
    for k in range(60, 120):
        bus.publish(VehicleState(k * DT_US, k * DT_US, np.zeros(3), np.zeros(3), q, np.zeros(3)))
        fd.update(k * DT_US)
    assert bus.latest(FailureDetectorStatus).fd_roll


def test_an_uncertain_low_estimate_is_not_flagged():
    """A rotor asked for next to no thrust tells nothing about itself: its estimate may wander
    below the threshold, but with a wide std it is not a failure until it is sure."""
    iso = RotorFailureIsolator(4, IsolationConfig())
    eta = np.array([1.0, 0.72, 1.0, 1.0])
    t = 0
    for _ in range(100):  # 0.4 s below threshold, std 0.1: 0.72 + 2 x 0.1 is not below 0.8
        assert iso.step(t, eta, std=np.array([0.01, 0.1, 0.01, 0.01])) == []
        t += 4000
    assert not iso.flagged.any()
    for _ in range(30):  # the same estimate, now sure of it
        iso.step(t, eta, std=np.full(4, 0.01))
        t += 4000
    assert iso.flagged[1] and not iso.flagged[[0, 2, 3]].any()


def test_a_rotor_asked_for_no_thrust_is_not_judged():
    iso = RotorFailureIsolator(4, IsolationConfig())
    eta, std = np.array([1.0, 1.0, 1.0, 0.3]), np.full(4, 0.01)
    t = 0
    for _ in range(100):
        iso.step(t, eta, std=std, observable=np.array([True, True, True, False]))
        t += 4000
    assert not iso.flagged.any()
    for _ in range(30):  # thrust asked again: now the low estimate counts
        iso.step(t, eta, std=std, observable=np.ones(4, dtype=bool))
        t += 4000
    assert iso.flagged[3]
