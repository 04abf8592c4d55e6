"""The sudden-loss test on synthetic residuals: a step along one rotor's column is found within
two samples and named; noise and residuals no single rotor explains are not."""
import numpy as np
import pytest

from flightstack.lib.failure_detector.sudden_loss import SuddenLossConfig, SuddenLossDetector
from flightstack.model.m4 import NOMINAL, effectiveness_matrix

DT = 0.004
B = effectiveness_matrix(NOMINAL, np.zeros(4), np.zeros(4))
PHI = B * np.full(4, NOMINAL.hover_thrust_N)[None, :]
S = np.diag([0.07, 0.23, 0.29, 0.18, 0.18, 0.18]) ** 2 * 4  # raw-sample noise, inflated x2


def _run(residual_at, n=200, seed=0, config=SuddenLossConfig()):
    """residual_at(k, eta) -> the residual against the current estimate eta (a declared loss
    moves eta, as the failure detector does)."""
    rng = np.random.default_rng(seed)
    det = SuddenLossDetector(4, config)
    eta = np.ones(4)
    hits = []
    for k in range(n):
        r = residual_at(k, eta) + rng.standard_normal(6) @ np.linalg.cholesky(S).T
        d = det.step(k * DT, r, PHI, S)
        if d is not None:
            hits.append((k, d))
            eta[d.rotor] -= d.loss
    return hits


def _loss(rotor, lost, onset):
    def residual(k, eta):
        truth = np.ones(4)
        if k >= onset:
            truth[rotor] = 1.0 - lost
        return PHI @ (truth - eta)
    return residual


def test_noise_alone_never_declares_a_loss():
    assert _run(lambda k, eta: np.zeros(6), n=5000) == []


@pytest.mark.parametrize("rotor, lost", [(0, 1.0), (1, 0.5), (2, 0.3), (3, 1.0)])
def test_a_step_along_one_column_is_found_at_once(rotor, lost):
    onset = 100
    hits = _run(_loss(rotor, lost, onset))
    assert len(hits) == 1
    k, d = hits[0]
    assert d.rotor == rotor and onset <= k <= onset + 2
    assert d.loss == pytest.approx(lost, abs=0.15)  # a partial loss may be declared short: the
    # window can straddle the onset; the slow estimator finishes the job


def test_a_residual_no_rotor_explains_is_not_a_loss():
    # A 12 N sideways push (a ground contact, a gust): large, but along no rotor's column.
    push = np.array([0.0, 0.0, 0.0, 0.0, 12.0, 0.0])
    assert _run(lambda k, eta: push if k >= 100 else np.zeros(6)) == []


def test_warm_up_and_hold():
    c = SuddenLossConfig()
    hits = _run(_loss(1, 1.0, 2), config=c)
    assert hits and hits[0][0] * DT >= c.warmup_s  # nothing declared while warming up
    # The same rotor is not declared again within hold_s (the slow estimator has it).
    assert len(hits) == 1


@pytest.mark.parametrize("part", [0.2, 0.5, 0.8])
def test_the_sample_the_loss_happened_in_does_not_shorten_the_jump(part):
    """The IMU averages over its interval: a loss in the middle of one shows only in part in
    that sample. The jump is what the samples after it show (before: a complete loss read at
    the onset sample moved the estimate to about 0.5)."""
    onset, rotor = 100, 2

    def residual(k, eta):
        truth = np.ones(4)
        if k == onset:
            truth[rotor] = 1.0 - part  # the interval the rotor died in
        elif k > onset:
            truth[rotor] = 0.0
        return PHI @ (truth - eta)

    hits = _run(residual)
    assert len(hits) == 1
    k, d = hits[0]
    assert d.rotor == rotor and onset <= k <= onset + 2
    assert d.loss == pytest.approx(1.0, abs=0.05)
