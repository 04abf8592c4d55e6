"""Records the time series a scenario's metrics and plots need, from the bus (a tap).

Sampled at a fixed simulated rate so memory stays small on long runs; NMPC solve times are
kept for every solve.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from flightstack.lib.rotation import quat_to_euler
from flightstack.topics import (ActuatorMotors, FailureDetectorStatus, GroundTruth, MissionResult,
                                NmpcPlan, ReferenceTrajectory, VehicleState, VehicleStatus)


@dataclass
class Series:
    t_s: list = field(default_factory=list)
    rows: list = field(default_factory=list)

    def add(self, t_s: float, row) -> None:
        self.t_s.append(t_s)
        self.rows.append(row)

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        if not self.rows:
            return np.zeros(0), np.zeros((0, 0))
        return np.asarray(self.t_s), np.asarray(self.rows, dtype=float)


class FlightRecorder:
    def __init__(self, rate_hz: float = 50.0):
        self.period_us = int(1e6 / rate_hz)
        self._next_truth = 0
        self._next_est = 0
        self._next_ref = 0
        self.truth = Series()  # p(3) v(3) euler(3) w(3) phi(4) psi(4) T(4) eff(4) contact
        self.est = Series()  # p(3) v(3) euler(3)
        self.ref = Series()  # p(3) v(3) yaw
        self.motors = Series()
        self.fdi = Series()  # effectiveness(4), mask: on every change
        self.solve_us: list[int] = []
        self.nmpc_status: list[int] = []
        self.nav_state = Series()
        self.reached: list[tuple[float, int]] = []
        self.mission_complete_t: float | None = None
        self._last_reached = -1
        self.last_truth: GroundTruth | None = None
        self._last_eff: bytes | None = None
        self._fdi_last: list[float] | None = None  # the values of the last row kept in fdi
        self.eff_changes: list[tuple[float, np.ndarray]] = []  # the plant's effectiveness, on change

    def __call__(self, msg) -> None:
        t = type(msg)
        if t is GroundTruth:
            eff = msg.effectiveness.tobytes()  # every tick: bytes compare instead of an array op
            if eff != self._last_eff:
                self._last_eff = eff
                self.eff_changes.append((msg.timestamp_us * 1e-6, msg.effectiveness.copy()))
            self.last_truth = msg
            if msg.timestamp_us >= self._next_truth:
                self._next_truth = msg.timestamp_us + self.period_us
                e = quat_to_euler(msg.q_NB)
                self.truth.add(msg.timestamp_us * 1e-6, np.concatenate(
                    [msg.p_N, msg.v_N, e, msg.w_B, msg.phi, msg.psi, msg.T, msg.effectiveness,
                     [float(msg.in_contact)]]))
        elif t is VehicleState:
            if msg.timestamp_us >= self._next_est:
                self._next_est = msg.timestamp_us + self.period_us
                self.est.add(msg.timestamp_us * 1e-6,
                             np.concatenate([msg.p_N, msg.v_N, quat_to_euler(msg.q_NB)]))
        elif t is ReferenceTrajectory:
            if msg.timestamp_us >= self._next_ref and len(msg.t_us):
                self._next_ref = msg.timestamp_us + self.period_us
                k = int(np.searchsorted(msg.t_us, msg.timestamp_us).clip(0, len(msg.t_us) - 1))
                self.ref.add(msg.timestamp_us * 1e-6,
                             np.concatenate([msg.p_N[k], msg.v_N[k], [msg.yaw_rad[k]]]))
        elif t is NmpcPlan:
            self.solve_us.append(msg.solve_time_us)
            self.nmpc_status.append(msg.status)
        elif t is ActuatorMotors:
            if not self.motors.t_s or msg.timestamp_us * 1e-6 - self.motors.t_s[-1] >= self.period_us * 1e-6:
                self.motors.add(msg.timestamp_us * 1e-6, np.nan_to_num(msg.T))
        elif t is FailureDetectorStatus:
            # Every change is kept: detection times are measured to the tick. The test in
            # plain floats (every tick at 250 Hz; numpy's per-call cost was most of it).
            vals = np.asarray(msg.effectiveness, dtype=float).tolist() + [float(msg.motor_failure_mask)]
            last = self._fdi_last
            if last is None or len(last) != len(vals) or any(abs(a - b) > 1e-3 for a, b in zip(vals, last)):
                self._fdi_last = vals
                self.fdi.add(msg.timestamp_us * 1e-6, np.concatenate([msg.effectiveness, [msg.motor_failure_mask]]))
        elif t is VehicleStatus:
            if not self.nav_state.rows or self.nav_state.rows[-1] != (int(msg.nav_state), int(msg.arming_state)):
                self.nav_state.add(msg.timestamp_us * 1e-6, (int(msg.nav_state), int(msg.arming_state)))
        elif t is MissionResult:
            if msg.seq_reached != self._last_reached and msg.seq_reached >= 0:
                self._last_reached = msg.seq_reached
                self.reached.append((msg.timestamp_us * 1e-6, msg.seq_reached))
            if msg.mission_state == 5 and self.mission_complete_t is None:
                self.mission_complete_t = msg.timestamp_us * 1e-6
