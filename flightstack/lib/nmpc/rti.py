"""Real-time iteration (RTI) SQP: one Gauss-Newton QP per tick around the shifted previous
solution (Diehl's RTI). The QP is solved by the compiled Riccati/active-set solver
(native.py, rti_pdas.c); without a C compiler by OSQP on a fixed sparsity pattern with the
derivatives in CasADi's virtual machine (osqp_qp.py). backend="hpipm" solves the same QP with
HPIPM's interior-point method (hpipm_qp.py): measured 20-30x slower here (`m4 bench nmpc`),
so it is there for comparison, not the default."""
from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

from flightstack.lib.nmpc import codegen, kernels
from flightstack.lib.nmpc.ocp import Ocp

log = logging.getLogger(__name__)

OK, MAX_ITER, FAILED = 0, 1, 2
BACKENDS = ("auto", "native", "osqp", "hpipm")


@dataclass
class SolveResult:
    X: np.ndarray  # [N+1, nx]
    U: np.ndarray  # [N, nu]
    status: int  # 0 converged, 1 iteration cap (usable), 2 failed
    iterations: int
    cost: float
    solve_time_s: float
    info: dict = field(default_factory=dict)


class RtiSolver:
    name = "rti"

    def __init__(self, ocp: Ocp, backend: str = "auto", cc: str | None = None):
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        self.ocp = ocp
        cfg, rom = ocp.cfg, ocp.rom
        self.key = f"{rom.fingerprint()}:{cfg.rk4_substeps}"
        self._impl = None
        if backend in ("auto", "native") and codegen.find_compiler() is not None or backend == "native":
            from flightstack.lib.nmpc.native import NativeRti, lin_function
            try:
                lin = lin_function(rom.rk4(cfg.rk4_substeps), ocp.nx, ocp.nu, ocp.np)
                self._impl = NativeRti(self.key, lin, ocp.nx, ocp.nu, ocp.np, ocp.N, ocp.idxbx, ocp.C, cc=cc)
                self.backend = "native"
            except RuntimeError as e:
                if backend == "native":
                    raise
                log.warning("native RTI unavailable (%s): using OSQP", e)
        if backend == "hpipm":
            from flightstack.lib.nmpc.hpipm_qp import HpipmRti
            self._impl = HpipmRti(ocp, self.key, cc=cc)
            self.backend = self._impl.backend
        if self._impl is None:
            from flightstack.lib.nmpc.osqp_qp import OsqpRti
            self._impl = OsqpRti(ocp, self.key, cc=cc)
            self.backend = self._impl.backend
        be = self._impl
        be.dt[:] = ocp.dts
        be.lc[:, :ocp.nc] = ocp.lc
        be.uc[:, :ocp.nc] = ocp.uc
        be.Zc[:ocp.nc] = ocp.Zc
        be.Rw[:] = ocp.Rw
        be.opt[0] = cfg.max_qp_iter
        be.opt[4], be.opt[5] = cfg.prox_x, cfg.prox_u
        self._warm = False
        self.guarded_count = 0
        self._shift_cache: dict[float, tuple[np.ndarray, ...]] = {}
        # the iterate before this tick's QP, for a guarded re-solve (allocated once)
        self._saved = tuple(np.empty_like(a) for a in (be.X, be.U, be.act_u, be.act_c))

    def reset(self) -> None:
        self._warm = False

    def set_tilt_max(self, rad: float) -> None:
        """The roll/pitch soft bound (the OCP's first two soft constraints) on every node."""
        self._impl.lc[:, :2] = -rad
        self._impl.uc[:, :2] = rad

    @property
    def qp(self):
        """The QP backend with its bound buffers (NativeRti or OsqpRti)."""
        return self._impl

    @property
    def X(self) -> np.ndarray:
        return self._impl.X

    @property
    def U(self) -> np.ndarray:
        return self._impl.U

    def _shift(self, tau: float, yaw0: float) -> None:
        """Move the previous solution tau seconds along its own time axis."""
        be, t = self._impl, self.ocp.t_nodes
        if tau > 0.0:
            key = round(tau, 6)
            if key not in self._shift_cache:
                ts = np.minimum(t + tau, t[-1])
                j = np.clip(np.searchsorted(t, ts, side="right"), 1, len(t) - 1)
                w = (ts - t[j - 1]) / (t[j] - t[j - 1])
                ju = np.minimum(j[:-1] - 1, len(t) - 2)
                jc = np.clip(j[1:] - 2, 0, len(t) - 2)
                self._shift_cache[key] = tuple(np.ascontiguousarray(a, dtype=dt) for a, dt in (
                    (j - 1, np.int64), (j, np.int64), (w, float), (ju, np.int64), (jc, np.int64)))
            # X[jm] + w (X[j] - X[jm]) row by row; U, act_u rows ju; act_c rows jc
            kernels.shift_iterate(be.X, be.U, be.act_u, be.act_c, *self._shift_cache[key])
        yi = self.ocp.yaw_index
        turns = round((yaw0 - float(be.X[0, yi])) / (2 * math.pi))
        if turns:
            be.X[:, yi] += 2 * np.pi * turns

    def _solve_guarded(self, be) -> int:
        """One QP; if the step is wild (attitude moving more than max_step_rad anywhere on the
        horizon: the linearisation cannot be trusted that far), redo it from the same point
        with 10x the proximal weights (a Levenberg-Marquardt trust region), up to 3 times."""
        cfg = self.ocp.cfg
        eul = self.ocp.L.eul
        saved = self._saved
        saved[0][...], saved[1][...], saved[2][...], saved[3][...] = be.X, be.U, be.act_u, be.act_c

        def wild(status: int) -> bool:
            return not (status in (0, 1) and
                        kernels.max_abs_change(be.X, saved[0], eul.start, eul.stop) <= cfg.max_step_rad)

        status = be.solve()
        if not wild(status):
            return status  # the usual tick: one QP
        px, pu = be.opt[4], be.opt[5]
        try:
            for n in range(3):
                self.guarded_count += 1
                be.X[...], be.U[...], be.act_u[...], be.act_c[...] = saved
                be.opt[4] *= 10.0
                be.opt[5] *= 10.0
                status = be.solve()
                if n == 2 or not wild(status):
                    break
        finally:
            be.opt[4], be.opt[5] = px, pu
        return status

    def solve(self, x0: np.ndarray, Xref: np.ndarray, Uref: np.ndarray, Qw: np.ndarray,
              lbu: np.ndarray, ubu: np.ndarray, P: np.ndarray, elapsed_s: float) -> SolveResult:
        be = self._impl
        t0 = time.perf_counter()
        if not self._warm:
            be.X[:] = x0
            be.U[:] = np.clip(Uref, lbu, ubu)
            be.act_u[:] = 0.0
            be.act_c[:] = 0.0
        else:
            self._shift(elapsed_s, float(x0[self.ocp.yaw_index]))
        be.x0[...] = x0
        be.Xref[...] = Xref
        be.Uref[...] = Uref
        be.Qw[...] = Qw
        be.lbu[...] = lbu
        be.ubu[...] = ubu
        be.P[...] = P
        status = self._solve_guarded(be)
        info = be.info_dict()
        ok = status in (0, 1)
        if ok:
            self._warm = True
        else:
            self._warm = False  # never linearise around a broken iterate
        dt = time.perf_counter() - t0
        return SolveResult(be.X.copy(), be.U.copy(), OK if status == 0 else (MAX_ITER if ok else FAILED),
                           int(info["iterations"]), float(info["cost"]), dt, info)
