"""Planning and control: the reference, the NMPC plan, actuator commands, the failure
detector's verdict and the flight envelope."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from flightstack.topics._fields import _EMPTY, _z


@dataclass(frozen=True)
class ReferenceTrajectory:
    """Navigator -> NMPC: a time-parametrised reference sampled at t_us[k] (k = 0..K-1).

    The NMPC interpolates it onto its own horizon; yaw_rad may be NaN (yaw free)."""

    timestamp_us: int
    t_us: np.ndarray  # absolute sample times
    p_N: np.ndarray  # [K, 3]
    v_N: np.ndarray  # [K, 3]
    yaw_rad: np.ndarray  # [K]
    a_N: np.ndarray = field(default_factory=lambda: _EMPTY)  # optional feed-forward [K, 3]


@dataclass(frozen=True)
class NmpcPlan:
    """NMPC output: first inputs to apply and the predicted trajectory the rate loop tracks."""

    timestamp_us: int
    timestamp_sample_us: int  # time of the state the plan started from
    T: np.ndarray  # thrust each rotor must deliver now [4], N (the mixer makes it commands)
    phi_acc: np.ndarray  # sagittal joint accelerations now [4], rad/s^2
    psi_acc: np.ndarray  # frontal joint accelerations now [4], rad/s^2
    dt_s: float = 0.05  # horizon step
    t_us: np.ndarray = field(default_factory=lambda: _EMPTY)  # predicted sample times [N+1]
    w_B: np.ndarray = field(default_factory=lambda: _EMPTY)  # predicted body rates [N+1, 3]
    euler: np.ndarray = field(default_factory=lambda: _EMPTY)  # predicted roll, pitch, yaw [N+1, 3]
    p_N: np.ndarray = field(default_factory=lambda: _EMPTY)  # predicted position, NED, m [N+1, 3]
    T_plan: np.ndarray = field(default_factory=lambda: _EMPTY)  # planned delivered thrusts [N, 4]
    phi_plan: np.ndarray = field(default_factory=lambda: _EMPTY)  # predicted sagittal angles [N+1, 4]
    psi_plan: np.ndarray = field(default_factory=lambda: _EMPTY)  # predicted frontal angles [N+1, 4]
    status: int = 0  # 0 ok, 1 max iterations, 2 failed (held previous plan), 3 bad input
    solve_time_us: int = 0
    cost: float = 0.0
    iterations: int = 0
    failed_count: int = 0


@dataclass(frozen=True)
class JointCommand:
    """Joint acceleration commands the plant's joint motors follow."""

    timestamp_us: int
    phi_acc: np.ndarray  # [4] rad/s^2
    psi_acc: np.ndarray  # [4] rad/s^2


@dataclass(frozen=True)
class ActuatorMotors:
    """Per-rotor thrust commands. control is normalised [0, 1]; NaN = stopped (PX4)."""

    timestamp_us: int
    T: np.ndarray  # commanded thrust [4], N
    control: np.ndarray  # [4]
    pwm_us: np.ndarray = _z(4)  # 1000..2000, 900 when disarmed/stopped


@dataclass(frozen=True)
class ControlAllocatorStatus:
    timestamp_us: int
    unallocated_torque_B: np.ndarray = _z(3)  # N m
    unallocated_force_B: np.ndarray = _z(3)  # N
    saturated: np.ndarray = field(default_factory=lambda: np.zeros(4, dtype=bool))
    fallback_count: int = 0  # OSQP failures answered by the clipped pseudo-inverse
    ok: bool = True
    handled_motor_failure_mask: int = 0  # rotors removed from allocation (PX4 name), bit i = rotor i+1
    rejected_count: int = 0  # ticks whose non-finite demand or joint measurement was refused (output held)
    thrust_delivered_N: np.ndarray = _z(4)  # what the allocation expects each rotor to deliver, N


@dataclass(frozen=True)
class FailureDetectorStatus:
    timestamp_us: int
    effectiveness: np.ndarray = field(default_factory=lambda: np.ones(4))  # estimated 0..1
    motor_failure_mask: int = 0  # bit i = rotor i+1 flagged
    fd_roll: bool = False
    fd_pitch: bool = False



@dataclass(frozen=True)
class FlightEnvelope:
    """What the vehicle can still do with its rotors as estimated (published on change).

    thrust_ratio: upward force the rotors can hold with every torque balanced / weight (0: no
    static hover exists), at the battery's present voltage. The limits cap what the navigator
    asks once `degraded`."""

    timestamp_us: int
    thrust_ratio: float = 0.0
    climb_max_m_s: float = 0.0
    speed_max_m_s: float = 0.0
    acc_hor_max_m_s2: float = 0.0
    tilt_max_rad: float = 0.0
    effectiveness: np.ndarray = field(default_factory=lambda: np.ones(4))  # the estimate it is for
    thrust_max_N: float = 0.0  # a whole rotor's reachable thrust at the measured battery voltage

    @property
    def degraded(self) -> bool:
        return bool(np.any(np.asarray(self.effectiveness) < 1.0))

    @property
    def margin(self) -> float:
        return self.thrust_ratio - 1.0
