"""The failure detector core: rotor effectiveness FDI, PX4's attitude check, stop mask.

Per tick: every new IMU sample advances the rotor-lag model with the motor commands that
were in effect (a command acts from its timestamp on, as the lockstep plant applies it) and
feeds one estimator update; the isolator turns estimates into flags and operator messages.
Learning runs only while armed, in the air and carrying at least `min_thrust_to_weight` of
the weight: on the ground the contact forces are not in the model.
"""
from __future__ import annotations

import math

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from flightstack.lib.allocation.posture import PostureTerms
from flightstack.lib.failure_detector.attitude_check import AttitudeCheckConfig, AttitudeFailureCheck
from flightstack.lib.failure_detector.effectiveness_estimator import EffectivenessEstimator, EstimatorConfig
from flightstack.lib.failure_detector.isolation import IsolationConfig, IsolationEvent, RotorFailureIsolator
from flightstack.lib.failure_detector.sudden_loss import SuddenLoss, SuddenLossConfig, SuddenLossDetector
from flightstack.lib.failure_detector.wind import WindConfig, WindEstimator
from flightstack.lib.finite import all_finite
from flightstack.lib.rotation import quat_to_dcm
from flightstack.model.m4 import N_ROTORS, M4Model
from flightstack.model.drag import rotor_drag_coeff
from flightstack.topics import FailureDetectorStatus, SensorImu, StatusText, VehicleState, Wind


@dataclass(frozen=True)
class FailureDetectorConfig:
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    isolation: IsolationConfig = field(default_factory=IsolationConfig)
    attitude: AttitudeCheckConfig = field(default_factory=AttitudeCheckConfig)
    sudden: SuddenLossConfig = field(default_factory=SuddenLossConfig)
    wind: WindConfig = field(default_factory=WindConfig)
    sudden_enabled: bool = True
    sudden_var: float = 0.01  # variance given to a rotor's estimate after a sudden loss
    # A sudden loss at least this large (eta) is flagged at once; a smaller one moves the
    # estimate at once but is flagged by the slow path's own test, which first undoes a step
    # the fast path gave to the wrong rotor (gusts can make a neighbour's column fit better).
    sudden_flag_min: float = 0.5
    act_enabled: bool = True  # FD_ACT_EN
    min_thrust_to_weight: float = 0.3
    min_judged_thrust_N: float = 2.0  # a rotor asked for less is not judged by the slow path


@dataclass(frozen=True)
class FailureDetectorInputs:
    imu: list[SensorImu]
    state: VehicleState | None
    motor_commands: list[tuple[int, np.ndarray]]  # (timestamp_us, T [4]) since the last tick
    armed: bool
    landed: bool = False
    thrust_scale: float = 1.0  # each rotor's maximum / rated at the measured battery voltage


def body_velocity(q_NB, v_N) -> list[float]:
    """R_NB' v_N in plain floats (the entries of rotation.quat_to_dcm, summed in the order
    numpy's 3 x 3 product sums them): the velocity in body axes."""
    w, x, y, z = np.asarray(q_NB, dtype=float).tolist()
    v0, v1, v2 = np.asarray(v_N, dtype=float).tolist()
    r00, r01, r02 = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
    r10, r11, r12 = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
    r20, r21, r22 = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
    return [r00 * v0 + r10 * v1 + r20 * v2, r01 * v0 + r11 * v1 + r21 * v2, r02 * v0 + r12 * v1 + r22 * v2]


class FailureDetector:
    def __init__(self, model: M4Model, rate_hz: float = 250.0, config: FailureDetectorConfig = FailureDetectorConfig(),
                 posture: PostureTerms | None = None):
        self.model = model
        self.rate_hz = rate_hz
        self.config = config
        self.posture = posture
        self.estimator = EffectivenessEstimator(model, rate_hz, config.estimator, posture)
        self.isolator = RotorFailureIsolator(N_ROTORS, config.isolation)
        self.attitude = AttitudeFailureCheck(config.attitude)
        self.sudden = SuddenLossDetector(N_ROTORS, config.sudden)
        self.wind = WindEstimator(rotor_drag_coeff(model), config.wind)
        self.last_sudden: SuddenLoss | None = None
        self._cmds: deque[tuple[int, np.ndarray]] = deque(maxlen=64)
        self._t_prop_us: int | None = None
        self._t_imu_us: int | None = None
        self._was_armed = False
        self.learning = False

    def configure(self, config: FailureDetectorConfig) -> None:
        if config.estimator != self.config.estimator:
            eta, P = self.estimator.eta, self.estimator.P
            self.estimator = EffectivenessEstimator(self.model, self.rate_hz, config.estimator, self.posture)
            self.estimator.eta, self.estimator.P = eta, P
        self.isolator.config = config.isolation
        self.sudden.config = config.sudden
        self.attitude.config = config.attitude
        self.wind.config = config.wind
        self.config = config

    def _command_at(self, t_us: int) -> np.ndarray:
        """The command in effect just before t_us (newest with timestamp < t_us)."""
        T = None
        for ts, cmd in self._cmds:
            if ts < t_us:
                T = cmd
            else:
                break
        return np.zeros(N_ROTORS) if T is None else T

    def _propagate_to(self, t_us: int, scale: float = 1.0) -> None:
        if self._t_prop_us is None:
            self._t_prop_us = t_us
            return
        t = self._t_prop_us
        # Split at command changes inside (t, t_us).
        for ts, _ in list(self._cmds):
            if t < ts < t_us:
                self.estimator.propagate_motors(self._command_at(ts), (ts - t) * 1e-6, scale)
                t = ts
        if t_us > t:
            self.estimator.propagate_motors(self._command_at(t_us), (t_us - t) * 1e-6, scale)
        self._t_prop_us = t_us
        # Later queries are all after t_us: of the commands before it only the newest matters.
        cmds = self._cmds
        while len(cmds) > 1 and cmds[1][0] < t_us:
            cmds.popleft()

    def _sudden_step(self, t_us: int, eta_before: np.ndarray) -> SuddenLoss | None:
        """The fast path on this sample's raw residual; a loss moves the estimate at once."""
        c = self.config
        raw = self.estimator.raw
        if not c.sudden_enabled or raw is None:
            return None
        y, Phi, R = raw
        loss = self.sudden.step(t_us * 1e-6, y - Phi @ eta_before, Phi, R)
        if loss is not None:
            self.estimator.jump(loss.rotor, eta_before[loss.rotor] - loss.loss, c.sudden_var)
            self.last_sudden = loss
        return loss

    def _wind_step(self, dt: float, st: VehicleState, R_NB: np.ndarray, v_air_B, eta_before: np.ndarray) -> None:
        """The wind from this sample's in-plane force residual (not on a sample that declared
        a sudden loss: its residual is the loss)."""
        est = self.estimator
        y, Phi, R = est.raw
        term = est.posture.at(st.phi, st.psi)
        T = np.array(est.believed_thrust(eta_before))
        self.wind.step(dt, y, Phi, R, eta_before, est.P, R_NB, v_air_B, T, term.rotor_n_B)

    def wind_status(self, now_us: int) -> Wind:
        """The wind as learnt (zero, with infinite variance, while it is not learnt)."""
        t = self._t_imu_us or now_us
        if not (self.config.wind.enabled and self.estimator.config.drag):
            return Wind(now_us, t)
        w, P = self.wind.w_N, self.wind.P
        return Wind(now_us, t, float(w[0]), float(w[1]), float(P[0, 0]), float(P[1, 1]))

    def step(self, now_us: int, inp: FailureDetectorInputs) -> tuple[FailureDetectorStatus, list[StatusText]]:
        c = self.config
        texts: list[StatusText] = []
        if inp.armed != self._was_armed:
            # Effectiveness is only observable in flight: every flight starts from healthy
            # rotors and re-learns (a real loss is flagged again soon after take-off).
            self.estimator.reset()
            self.isolator.reset()
            self.attitude.reset()
            self.sudden.reset()
            self.wind.reset()
            self._t_prop_us = self._t_imu_us = None
        self._was_armed = inp.armed
        for ts, T in inp.motor_commands:
            T = np.asarray(T, dtype=float)
            if not all_finite(T):
                T = np.nan_to_num(T, nan=0.0)
            self._cmds.append((int(ts), T))
        st = inp.state
        scale = float(inp.thrust_scale) if math.isfinite(inp.thrust_scale) and 0.0 < inp.thrust_scale <= 1.0 else 1.0
        sudden: list[SuddenLoss] = []
        v_air_B = R_NB = None  # the estimated velocity in body axes, less the wind as learnt so far
        if self.estimator.config.drag and st is not None and st.velocity_valid and all_finite(st.v_N, st.q_NB):
            v_air_B = body_velocity(st.q_NB, self.wind.air_velocity_N(st.v_N) if c.wind.enabled else st.v_N)
            if c.wind.enabled:
                R_NB = quat_to_dcm(np.asarray(st.q_NB, dtype=float))  # once a tick, for the wind
        for imu in inp.imu:
            ts = int(imu.timestamp_sample_us)
            if self._t_imu_us is not None and ts <= self._t_imu_us:
                continue
            self._propagate_to(ts, scale)
            dt = (ts - self._t_imu_us) * 1e-6 if self._t_imu_us is not None else 0.0
            self._t_imu_us = ts
            usable = st is not None and all_finite(imu.accel_B, imu.gyro_B, st.phi, st.psi, st.phi_rate)
            thrust = sum(self.estimator.T_applied.tolist())
            self.learning = bool(inp.armed and not inp.landed and usable and dt < 0.05
                                 and thrust >= c.min_thrust_to_weight * self.model.weight_N)
            if self.learning:
                eta_before = self.estimator.eta.copy()
                self.estimator.step(dt, imu.accel_B, imu.gyro_B, st.phi, st.psi, st.phi_rate, v_air_B)
                loss = self._sudden_step(ts, eta_before)
                if loss is not None:
                    sudden.append(loss)
                elif R_NB is not None and self.estimator.raw is not None:
                    self._wind_step(dt, st, R_NB, v_air_B, eta_before)
            else:
                self.estimator.pause()
                self.sudden.reset()
        # Four rotors: plain floats for what the isolator reads (np.clip, sqrt of the clipped
        # variances and the thrust test, elementwise as before).
        eta_l = [min(max(e, 0.0), 1.0) for e in self.estimator.eta.tolist()]
        eta = np.array(eta_l)
        for loss in sudden:
            if loss.loss >= c.sudden_flag_min:
                self.isolator.flag(loss.rotor, now_us)
        std = [math.sqrt(max(v, 0.0)) for v in self.estimator.P.diagonal().tolist()]
        observable = [T >= c.min_judged_thrust_N for T in self.estimator.T_applied.tolist()]
        events: list[IsolationEvent] = self.isolator.step(now_us, eta_l, enabled=self.learning and c.act_enabled,
                                                          std=std, observable=observable)
        for e in events:
            texts.append(StatusText(now_us, e.text, e.severity))
        mask = self.isolator.mask if c.act_enabled else 0
        fd_roll = fd_pitch = False
        if st is not None and inp.armed:
            fd_roll, fd_pitch = self.attitude.step(now_us, st.q_NB)
        else:
            self.attitude.reset()
        status = FailureDetectorStatus(now_us, eta, mask, fd_roll, fd_pitch)
        return status, texts
