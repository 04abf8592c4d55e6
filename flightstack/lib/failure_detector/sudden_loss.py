"""Sudden rotor loss: a generalised likelihood-ratio test on the unfiltered residual.

The effectiveness estimator low-passes its signals and needs about 0.1 s to be sure of a
change. A rotor that dies at once leaves a step in the raw residual r = y - Phi eta along
exactly that rotor's column Phi_i = B_c[:, i] T_i: several N m of torque and T_i of force,
tens of noise deviations in a single IMU sample. For a change at sample j of the last K, the
log-likelihood ratio of "rotor i lost a further fraction d" against "nothing changed" is

    g_i(j) = a_i(j)^2 / b_i(j),     d_i(j) = a_i(j) / b_i(j),
    a_i(j) = sum_{k >= j} Phi_ik' S_k^-1 r_k,     b_i(j) = sum_{k >= j} Phi_ik' S_k^-1 Phi_ik

(S_k the sample's covariance: IMU noise plus model uncertainty). A loss is declared when the
best g passes `g_min`, its fraction is at least `loss_min`, the same rotor and change point
hold for `confirm` samples, and rotor i explains the residual: what is left after removing it
(NIS minus g) stays noise-sized. Anything else — a ground contact, a gust, an unmodelled
manoeuvre — leaves a residual no single rotor explains, and is not called a loss. The
fraction the estimate jumps by leaves out the sample the loss happened in: the IMU averages
over its interval, so that sample shows only part of the loss (a complete loss read there
moved the estimate to about 0.5 and left the rest to the slow path, 60 ms later).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flightstack.lib.failure_detector import kernels


@dataclass(frozen=True)
class SuddenLossConfig:
    window: int = 5  # samples searched for the change point (20 ms at 250 Hz)
    g_min: float = 150.0  # log-likelihood ratio to declare
    loss_min: float = 0.25  # smallest sudden loss this path declares (fraction of the rotor)
    explain_max_per_dof: float = 6.0  # NIS left after removing the rotor, per sample and dof
    confirm: int = 2  # consecutive samples naming the same rotor
    hold_s: float = 0.25  # after a declaration, that rotor is left to the slow estimator
    warmup_s: float = 0.2  # learning this long first: the rotor-lag model starts from rest


@dataclass(frozen=True)
class SuddenLoss:
    rotor: int  # 0-based
    loss: float  # further fraction lost, relative to the estimate before
    g: float


class SuddenLossDetector:
    def __init__(self, n_rotors: int = 4, config: SuddenLossConfig = SuddenLossConfig()):
        self.n = n_rotors
        self.config = config
        self.reset()

    def reset(self) -> None:
        if getattr(self, "_pristine", False) and self._a.shape[0] == self.config.window:
            return  # nothing happened since the last reset (every tick on the ground)
        w = self.config.window
        # The window's whitened terms per sample, newest last: a (w x n), b (w x n), nis (w).
        self._a = np.zeros((w, self.n))
        self._b = np.zeros((w, self.n))
        self._nis = np.zeros(w)
        self._count = 0
        self._candidate: tuple[int, int] | None = None  # (rotor, samples agreeing)
        self._hold_until_s = np.full(self.n, -np.inf)
        self._t_start_s: float | None = None
        self.g_last = 0.0
        self._pristine = True

    def step(self, t_s: float, r: np.ndarray, Phi: np.ndarray, S: np.ndarray) -> SuddenLoss | None:
        """One raw sample: residual r (6), regressor Phi (6 x n), covariance S (6 x 6)."""
        c = self.config
        self._pristine = False
        if self._t_start_s is None:
            self._t_start_s = t_s
        if t_s - self._t_start_s < c.warmup_s:
            return None
        if self._a.shape[0] != c.window:  # reconfigured
            self.reset()
            self._t_start_s = t_s - c.warmup_s
        # Whitened residual and columns: a = Phi' S^-1 r, b = diag(Phi' S^-1 Phi), nis = r' S^-1 r.
        f = np.ascontiguousarray
        # Whitened into the window's newest row (the others shifted one back) in one call.
        nis1 = kernels.whiten_into_window(f(r, dtype=float), f(Phi, dtype=float), f(S, dtype=float),
                                          self._a, self._b, self._nis)
        if not math.isfinite(nis1):  # S not positive definite: no test on this sample
            self.reset()
            return None
        self._count = min(self._count + 1, c.window)
        # Every change point at once (kernels.glr_best).
        i, loss, g = kernels.glr_best(self._a, self._b, self._nis, self._count, c.loss_min,
                                            c.explain_max_per_dof, t_s < self._hold_until_s)
        best = SuddenLoss(int(i), float(loss), float(g)) if i >= 0 else None
        self.g_last = 0.0 if best is None else best.g
        if best is None or best.g < c.g_min:
            self._candidate = None
            return None
        rotor, count = self._candidate if self._candidate is not None else (best.rotor, 0)
        count = count + 1 if rotor == best.rotor else 1
        self._candidate = (best.rotor, count)
        if count < c.confirm:
            return None
        self._hold_until_s[best.rotor] = t_s + c.hold_s
        self._count = 0  # its residuals were taken against the old estimate
        self._candidate = None
        return best
