"""Lockstep runner with the real plant, sensors, battery, bus and scheduler."""
import numpy as np

from flightstack.bus import Bus
from flightstack.lib.geo import LocalProjection
from flightstack.model.m4 import NOMINAL
from flightstack.scheduler import Scheduler
from flightstack.topics import (ActuatorMotors, BatteryStatus, FailureInjection, GroundTruth,
                                JointCommand, SensorGps, SensorImu, VehicleState)
from sitl.battery import Battery
from sitl.lockstep import LockstepRunner
from sitl.plant import Plant
from sitl.sensors import SensorConfig, SensorSuite

H = NOMINAL.hover_thrust_N


class HoverThrust:
    """A stand-in flight stack: hover thrust at 250 Hz, counting its runs."""
    name, rate_hz = "hover", 250.0

    def __init__(self, bus, T=H):
        self.bus, self.T, self.runs = bus, T, 0

    def update(self, now_us):
        self.runs += 1
        self.bus.publish(ActuatorMotors(now_us, np.full(4, self.T), np.full(4, self.T / 30)))


def make(seed=1, truth_state=False, edge=None, speed=0.0, T=H):
    bus = Bus()
    plant = Plant()
    plant.reset(p_N=(0, 0, -20), on_ground=False, T_N=[H] * 4)
    sched = Scheduler()
    module = sched.add(HoverThrust(bus, T))
    sensors = SensorSuite(SensorConfig(), np.random.default_rng(seed), LocalProjection())
    runner = LockstepRunner(plant, sensors, Battery(), bus, sched, speed=speed, edge=edge,
                            truth_state=truth_state)
    return runner, bus, plant, module


def test_one_second_rates_and_hover():
    edges = []
    runner, bus, plant, module = make(truth_state=True, edge=edges.append)
    subs = {t: bus.subscribe(t, maxlen=5000) for t in (GroundTruth, SensorImu, SensorGps, BatteryStatus, VehicleState)}
    try:
        runner.run(1.0)  # senses at t = 0 and after each of 1000 steps: 0 .. 1 s inclusive
        counts = {t.__name__: sum(m.timestamp_us < 1_000_000 for m in s.drain()) for t, s in subs.items()}
        assert counts == {"GroundTruth": 1000, "SensorImu": 250, "SensorGps": 9, "BatteryStatus": 10,
                          "VehicleState": 250}
        assert module.runs == 251  # 250 Hz over [0, 1 s]
        assert len(edges) == 101 and edges[:3] == [0, 10000, 20000]
        t = bus.latest(GroundTruth)
        assert t.timestamp_us == 1_000_000 and abs(t.p_N[2] + 20) < 0.01
        assert 30 < bus.latest(BatteryStatus).current_a < 40
    finally:
        plant.close()


def test_motor_failure_injection_and_restore():
    runner, bus, plant, _ = make()
    try:
        bus.publish(FailureInjection(0, unit=101, failure_type=1, instance=2))
        runner.run(0.01)
        np.testing.assert_array_equal(bus.latest(GroundTruth).effectiveness, [1, 0, 1, 1])
        assert bus.latest(GroundTruth).T[1] == 0.0
        bus.publish(FailureInjection(0, unit=101, failure_type=5, instance=0, fraction=0.33))
        runner.run(0.01)
        np.testing.assert_allclose(bus.latest(GroundTruth).effectiveness, 0.67)
        bus.publish(FailureInjection(0, unit=101, failure_type=0, instance=0))
        runner.run(0.01)
        np.testing.assert_array_equal(bus.latest(GroundTruth).effectiveness, 1.0)
        gps = bus.subscribe(SensorGps)
        bus.publish(FailureInjection(0, unit=4, failure_type=1, instance=0))
        runner.run(0.5)
        assert len(gps) <= 1  # at most one sample already in flight (100 ms latency)
    finally:
        plant.close()


def test_stopped_motors_and_joint_commands_reach_the_plant():
    runner, bus, plant, _ = make(T=np.nan)
    try:
        bus.publish(JointCommand(0, np.full(4, 10.0), np.zeros(4)))
        runner.run(0.2)
        t = bus.latest(GroundTruth)
        assert np.all(t.T < H * np.exp(-0.2 / NOMINAL.motor_time_constant_s) * 1.01)
        np.testing.assert_allclose(t.phi, 0.5 * 10 * 0.2 ** 2, rtol=0.02)
        assert t.v_N[2] > 1.0  # falling
    finally:
        plant.close()


def test_stop_condition_and_same_seed_identical():
    def go(seed):
        runner, bus, plant, _ = make(seed)
        imu = bus.subscribe(SensorImu, maxlen=1000)
        try:
            end = runner.run(2.0, stop=lambda now: now >= 300_000)
            return end, np.array([m.accel_B for m in imu.drain()]), bus.latest(GroundTruth).p_N
        finally:
            plant.close()
    (e1, a1, p1), (e2, a2, p2) = go(3), go(3)
    assert e1 == e2 == 300_000
    assert np.array_equal(a1, a2) and np.array_equal(p1, p2)


def test_paced_run_does_not_exceed_speed():
    runner, _, plant, _ = make(speed=20.0)
    try:
        runner.run(0.3)
        assert runner.achieved_rtf < 20.0 * 1.1  # sleeping can only slow it down
    finally:
        plant.close()


def test_idle_hook_runs_only_while_pacing_waits():
    import time as _time
    from flightstack.bus import Bus
    from sitl.lockstep import LockstepRunner

    class Clock:  # a plant and scheduler that cost nothing, so pacing has to wait
        time_us = 0

        def step(self):
            self.time_us += 1000

        def truth(self):
            return None

    class Sched:
        profile = False

        def run_until(self, now):
            pass

    class NoSensors:
        def sample(self, now, truth):
            return ()

    calls = []
    r = LockstepRunner(Clock(), NoSensors(), None, Bus(), Sched(), speed=1.0)
    r.idle = lambda: calls.append(_time.perf_counter())
    r.truth_state = False
    r.bus.publish = lambda m: None
    r.run(0.2)
    assert len(calls) >= 2  # ~every 2 ms of the ~200 ms waited (fewer on a loaded machine)
    calls.clear()
    r.speed = 0.0
    r.run(0.1)
    assert calls == []  # as fast as possible: no waiting, no idle
