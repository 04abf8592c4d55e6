"""Test harness: an analytic ground-truth motion through the SITL sensor models into the EKF."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from flightstack.lib.ekf import Estimator, EstimatorConfig
from sitl.reference_motion import attitude_error_deg
from flightstack.lib.geo import LocalProjection
from sitl.sensors import SensorConfig, SensorSuite

PROJ = LocalProjection()
TICK_US = 4000  # every sensor period and the GPS latency are multiples of 4 ms


@dataclass
class Run:
    t: np.ndarray  # s, only where the estimator published a state
    p_err: np.ndarray  # [n, 3] estimate - truth
    v_err: np.ndarray
    att_err_deg: np.ndarray
    p_est: np.ndarray
    status: list
    truth: list
    est: Estimator
    suite: SensorSuite
    extra: dict = field(default_factory=dict)

    def after(self, t0: float) -> np.ndarray:
        return self.t >= t0

    def rms(self, what: str, t0: float) -> float:
        e = getattr(self, what)[self.after(t0)]
        return float(np.sqrt(np.mean(e ** 2) if e.ndim == 1 else np.mean(np.sum(e ** 2, axis=1))))


def fly(motion, seed: int = 0, config: EstimatorConfig = EstimatorConfig(), events=None,
        corrupt=None, duration_s: float | None = None, sensor_config: SensorConfig = SensorConfig(),
        tick_us: int = TICK_US, inputs=None) -> Run:
    """events(now_us, suite): fault injection hook; corrupt(samples) -> samples: bad-input hook;
    inputs(now_us, last_state) -> more messages for the estimator (as other modules publish
    them); tick_us: how often truth is sampled (1000 = the plant's rate, so the IMU integrates)."""
    suite = SensorSuite(sensor_config, np.random.default_rng(seed), PROJ)
    est = Estimator(config, PROJ)
    t, pe, ve, ae, pest, status, truth = [], [], [], [], [], [], []
    end_us = int((duration_s or motion.duration_s) * 1e6)
    state = None
    for now in range(0, end_us, tick_us):
        if events:
            events(now, suite)
        tr = motion.truth(now)
        samples = suite.sample(now, tr)
        if corrupt:
            samples = corrupt(samples)
        if inputs:
            samples = samples + list(inputs(now, state))
        state, st = est.step(now, samples)
        if state is None:
            continue
        t.append(now * 1e-6)
        pe.append(state.p_N - tr.p_N)
        ve.append(state.v_N - tr.v_N)
        ae.append(attitude_error_deg(state.q_NB, tr.q_NB))
        pest.append(state.p_N)
        status.append(st)
        truth.append(tr)
    return Run(np.array(t), np.array(pe), np.array(ve), np.array(ae), np.array(pest), status, truth, est, suite)
