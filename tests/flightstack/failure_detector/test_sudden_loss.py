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


def test_whitening_into_the_window_is_whiten_and_a_shift():
    from flightstack.lib.failure_detector import kernels
    rng = np.random.default_rng(8)
    A, Bw, nis = rng.normal(size=(5, 4)), rng.normal(size=(5, 4)), rng.normal(size=5)
    r, Phi = rng.normal(size=6), rng.normal(size=(6, 4))
    L = rng.normal(size=(6, 6))
    S = L @ L.T + np.eye(6)
    a, b = np.empty(4), np.empty(4)
    want = kernels.whiten(r, Phi, S, a, b)
    A2, B2, n2 = A.copy(), Bw.copy(), nis.copy()
    assert kernels.whiten_into_window(r, Phi, S, A2, B2, n2) == want
    np.testing.assert_array_equal(A2, np.vstack([A[1:], a]))
    np.testing.assert_array_equal(B2, np.vstack([Bw[1:], b]))
    np.testing.assert_array_equal(n2, np.append(nis[1:], want))
    # Not positive definite: NaN, the window untouched.
    assert np.isnan(kernels.whiten_into_window(r, Phi, -S, A2, B2, n2))
    np.testing.assert_array_equal(A2, np.vstack([A[1:], a]))
