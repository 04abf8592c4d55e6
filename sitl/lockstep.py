"""Lockstep runner: plant, sensors and flight stack advance on one simulated clock.

Each tick (one plant step; the first tick also senses and computes at the start time): apply the newest ActuatorMotors / JointCommand and any
FailureInjection from the bus -> plant.step() -> publish the due sensor
samples, BatteryStatus (10 Hz), GroundTruth (every tick) and, with truth_state=True, a
VehicleState built from the truth (250 Hz) -> scheduler.run_until(now) -> edge(now) (the
MAVLink endpoint hook, every edge_period_s of sim time).

Pacing lives only here: speed = X > 0 keeps simulated time at X x wall clock by sleeping at
the edge; when the machine cannot keep up, simulated time slows down (no step is skipped,
and the runner does not sprint afterwards to catch up). speed = 0 runs as fast as possible.
"""
from __future__ import annotations

import math
import time
from typing import Callable

import numpy as np

from flightstack.lib.failure_injection import decode as decode_failure
from flightstack.model.m4 import N_ROTORS
from flightstack.topics import (ActuatorMotors, BatteryStatus, FailureInjection, GroundTruth, JointCommand,
                                JointEncoders, SensorBaro, SensorGps, SensorImu, SensorMag, VehicleState)

BATTERY_PERIOD_US = 100_000
TRUTH_STATE_PERIOD_US = 4_000
MAX_LAG_S = 0.1  # behind the pacing target by more than this: slow sim time down instead
IDLE_SLICE_S = 0.002  # while waiting for real time, idle() runs this often (log downloads)


class LockstepRunner:
    name = "sitl"
    rate_note = "every plant step (1 kHz); sensors at their own rates"
    reads = (ActuatorMotors, JointCommand, FailureInjection)
    # VehicleState only with truth_state=True (the estimator is left out then).
    writes = (SensorImu, SensorGps, SensorBaro, SensorMag, JointEncoders, BatteryStatus, GroundTruth, VehicleState)

    def __init__(self, plant, sensors, battery, bus, scheduler, speed: float = 0.0,
                 edge: Callable[[int], None] | None = None, edge_period_s: float = 0.01,
                 truth_state: bool = False):
        self.plant, self.sensors, self.battery = plant, sensors, battery
        self.bus, self.scheduler = bus, scheduler
        self.speed = float(speed)
        self.edge = edge
        self.edge_period_us = max(1, int(round(edge_period_s * 1e6)))
        # Called between edges while pacing sleeps; must not touch simulation state (the
        # endpoint serves log downloads there, so they are not bound to the 100 Hz edge).
        self.idle: Callable[[], None] | None = None
        self.truth_state = truth_state
        self._faults = bus.subscribe(FailureInjection)
        self._last_motors = None
        self._last_joints = None
        self.effectiveness = np.ones(N_ROTORS)
        t0 = plant.time_us
        self._next_batt = self._next_truth_state = self._next_edge = t0
        self._last_batt_us = plant.time_us
        self._pace_wall = None  # wall time at which sim time _pace_sim_us was due
        self._pace_sim_us = 0
        self._wall_s = 0.0
        self._sim_us = 0
        self.ticks = 0
        # CPU seconds of this thread per stage, when the scheduler profiles (bench stack).
        self.cpu_s = {"plant": 0.0, "sensors": 0.0, "edge": 0.0}

    # ---- inputs -------------------------------------------------------------------------
    def _apply_inputs(self) -> None:
        bus, plant = self.bus, self.plant
        m = bus.latest(ActuatorMotors)
        if m is not self._last_motors:
            self._last_motors = m
            plant.set_motor_thrusts(m.T)  # NaN (stopped) -> 0 in the plant
        j = bus.latest(JointCommand)
        if j is not self._last_joints:
            self._last_joints = j
            plant.set_joint_accelerations(j.phi_acc, j.psi_acc)
        if len(self._faults):
            for f in self._faults.drain():
                self.apply_failure(f)

    def apply_failure(self, f: FailureInjection) -> None:
        """An accepted MAV_CMD_INJECT_FAILURE, decoded as the commander decoded it."""
        d = decode_failure(f.unit, f.failure_type, f.instance, f.fraction, len(self.effectiveness))
        if isinstance(d, int):  # refused: the commander never publishes one of these
            return
        if d.sensor is not None:
            self.sensors.set_failed(d.sensor, d.stop)
            return
        for i in d.motors:
            self.effectiveness[i] = d.effectiveness
        self.plant.set_effectiveness(self.effectiveness)

    # ---- one tick -----------------------------------------------------------------------
    def step_once(self) -> int:
        """One plant step and everything due at the new time; returns the sim time (us).
        The very first call also senses and runs the stack at the start time."""
        if self.ticks == 0:
            self._sense_and_compute(self.plant.time_us)
        if self.scheduler.profile:
            t0 = time.thread_time()
            self._apply_inputs()
            self.plant.step()
            self.cpu_s["plant"] += time.thread_time() - t0
        else:
            self._apply_inputs()
            self.plant.step()
        now = self.plant.time_us
        self._sense_and_compute(now)
        self.ticks += 1
        return now

    def _sense_and_compute(self, now: int) -> None:
        bus = self.bus
        prof = self.scheduler.profile
        if prof:
            t0 = time.thread_time()
        truth = self.plant.truth()
        publish = bus.publish
        for msg in self.sensors.sample(now, truth):
            publish(msg)
        if now >= self._next_batt and self.battery is not None:
            publish(self.battery.step(now, (now - self._last_batt_us) * 1e-6, truth.T))
            self._last_batt_us = now
            self._next_batt = now + BATTERY_PERIOD_US
        publish(truth)
        if self.truth_state and now >= self._next_truth_state:
            publish(VehicleState(now, now, truth.p_N, truth.v_N, truth.q_NB, truth.w_B, truth.a_N,
                                 truth.phi, truth.psi, truth.phi_rate, truth.psi_rate))
            self._next_truth_state = now + TRUTH_STATE_PERIOD_US
        if prof:
            self.cpu_s["sensors"] += time.thread_time() - t0
        self.scheduler.run_until(now)
        if now >= self._next_edge:
            self._next_edge = now + self.edge_period_us
            if self.edge is not None:
                if prof:
                    t0 = time.thread_time()
                    self.edge(now)
                    self.cpu_s["edge"] += time.thread_time() - t0
                else:
                    self.edge(now)
            if self.speed > 0.0:
                self._pace(now)

    def _pace(self, now_us: int) -> None:
        wall = time.perf_counter()
        if self._pace_wall is None:
            self._pace_wall, self._pace_sim_us = wall, now_us
            return
        due = self._pace_wall + (now_us - self._pace_sim_us) * 1e-6 / self.speed
        ahead = due - wall
        if ahead > 0.0:
            self._sleep_until(due)
        elif ahead < -MAX_LAG_S:
            # Cannot keep up: re-anchor so sim time runs slower, never skipping steps.
            self._pace_wall, self._pace_sim_us = wall, now_us

    def _sleep_until(self, due: float) -> None:
        idle = self.idle
        while True:
            left = due - time.perf_counter()
            if left <= 0.0:
                return
            if idle is None:
                time.sleep(left)
                return
            time.sleep(min(left, IDLE_SLICE_S))
            idle()

    # ---- running ------------------------------------------------------------------------
    def run(self, duration_s: float, stop: Callable[[int], bool] = lambda now_us: False) -> int:
        """Advance duration_s of sim time (or until stop(now_us)); returns the sim time."""
        end = self.plant.time_us + int(round(duration_s * 1e6))
        self._pace_wall = None
        wall0, sim0 = time.perf_counter(), self.plant.time_us
        now = sim0
        try:
            while now < end:
                now = self.step_once()
                if stop(now):
                    break
        finally:
            self._wall_s += time.perf_counter() - wall0
            self._sim_us += self.plant.time_us - sim0
        return now

    @property
    def achieved_rtf(self) -> float:
        """Simulated seconds per wall second over all run() calls so far."""
        return self._sim_us * 1e-6 / self._wall_s if self._wall_s > 0 else math.nan
