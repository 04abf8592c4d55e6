"""The RTI QP solved by HPIPM (acados' structure-exploiting interior-point QP solver, through
CasADi's `hpipm` conic plugin): the same buffers, linearisation and QP as native.NativeRti,
for side-by-side timing (`m4 bench nmpc`) and as a selectable backend.

HPIPM takes an OCP-structured QP with variables [x_0 u_0 x_1 u_1 ... x_N] and, per stage,
the dynamics x_{k+1} = A_k x_k + B_k u_k + b_k followed by general constraints on (x_k, u_k).
The soft-constraint slack s_{k+1} of node k+1 rides in stage k's input vector (u_k' = [u_k;
s_{k+1}], no effect on the dynamics), and its constraint c(x_{k+1}) -/+ s_{k+1} is written on
stage k by substituting x_{k+1} = A_k x_k + B_k u_k + b_k: the same QP (variables, cost,
feasible set) as the PDAS solver's quadratic-penalty form, in HPIPM's shape."""
from __future__ import annotations

import time

import casadi as ca
import numpy as np

from flightstack.lib.nmpc.native import INFO
from flightstack.lib.nmpc.ocp import Ocp
from flightstack.lib.nmpc.qp_workspace import QpWorkspace

_INF = 1e8  # HPIPM's "no bound" (CasADi's default replacement for inf)


class HpipmRti(QpWorkspace):
    def __init__(self, ocp: Ocp, key: str, cc: str | None = None, hpipm: dict | None = None):
        if not ca.has_conic("hpipm"):
            raise RuntimeError("this CasADi build has no hpipm plugin")
        super().__init__(ocp, key, cc, "hpipm")
        self._build(hpipm or {})
        self._lam_x = self._lam_a = None

    # ---- structure ------------------------------------------------------------------------
    def _build(self, hpipm_opts: dict) -> None:
        nx, nu, N, nc = self.nx, self.nu, self.N, self.nc
        nv = nu + nc  # stage input with the next node's slacks
        st = nx + nv
        self.n = N * st + nx
        self._ix = np.array([k * st + np.arange(nx) for k in range(N + 1)])  # [N+1, nx]
        self._iu = np.array([k * st + nx + np.arange(nu) for k in range(N)])  # [N, nu]
        self._is = np.array([k * st + nx + nu + np.arange(nc) for k in range(N)])  # [N, nc]
        rows_per = nx + 2 * nc
        self.m = N * rows_per
        # A: per stage k the gap rows [A_k B_k 0 -I] and the soft rows [S A_k, S B_k, -/+I]
        # (S the constraint selection), all dense in (x_k, u_k): the pattern never changes.
        r, c = [], []
        for k in range(N):
            r0 = k * rows_per
            xu = np.concatenate([self._ix[k], self._iu[k]])
            for i in range(nx + 2 * nc):
                r.extend([r0 + i] * xu.size)
                c.extend(xu)
            r.extend(r0 + np.arange(nx))
            c.extend(self._ix[k + 1])
            r.extend(r0 + nx + np.arange(2 * nc))
            c.extend(np.concatenate([self._is[k], self._is[k]]))
        r, c = np.array(r), np.array(c)
        self._Asp = ca.Sparsity.triplet(self.m, self.n, r.tolist(), c.tolist())
        # map (row, col) -> position in CasADi's column-major nonzeros
        colind, row = np.array(self._Asp.colind()), np.array(self._Asp.row())
        pos = {}
        for j in range(self.n):
            for p in range(colind[j], colind[j + 1]):
                pos[(row[p], j)] = p
        self._Anz = np.zeros(self._Asp.nnz())
        self._pos_xu = np.array([[[pos[(k * rows_per + i, j)] for j in np.concatenate([self._ix[k], self._iu[k]])]
                                  for i in range(nx + 2 * nc)] for k in range(N)])  # [N, rows, nx+nu]
        for k in range(N):
            for i in range(nx):
                self._Anz[pos[(k * rows_per + i, self._ix[k + 1][i])]] = -1.0
            for j in range(nc):
                self._Anz[pos[(k * rows_per + nx + j, self._is[k][j])]] = -1.0  # S x - s <= uc
                self._Anz[pos[(k * rows_per + nx + nc + j, self._is[k][j])]] = 1.0  # S x + s >= lc
        self._Hsp = ca.Sparsity.diag(self.n)
        opts = {"N": N, "nx": [nx] * (N + 1), "nu": [nv] * N + [0], "ng": [2 * nc] * N + [0],
                "inf": _INF, "error_on_fail": False, "print_problem": False,
                "hpipm": {"iter_max": 50, "mode": "speed_abs", **hpipm_opts}}
        self._solver = ca.conic("rti_hpipm", "hpipm", {"h": self._Hsp, "a": self._Asp}, opts)
        self._rows_per = rows_per

    def solve(self) -> int:
        nx, N, nc = self.nx, self.N, self.nc
        t0 = time.thread_time()
        xn, A, B = self._linearise()
        A, B = A.transpose(1, 0, 2), B.transpose(1, 0, 2)  # [N, nx, nx], [N, nx, nu]
        defect = float(np.max(np.abs(xn - self.X[1:])))
        b = xn - np.einsum("kij,kj->ki", A, self.X[:N]) - np.einsum("kij,kj->ki", B, self.U)
        AB = np.concatenate([A, B], axis=2)  # [N, nx, nx+nu]
        SAB = np.einsum("ci,kij->kcj", self._sel, AB)  # soft rows on x_{k+1}, substituted
        Sb = b @ self._sel.T  # [N, nc]
        self._Anz[self._pos_xu] = np.concatenate([AB, SAB, SAB], axis=1)
        sx, su = self.opt[4], self.opt[5]
        h = np.zeros(self.n)
        g = np.zeros(self.n)
        h[self._ix] = self.Qw + sx
        g[self._ix] = -(self.Qw * self.Xref + sx * self.X)
        h[self._iu] = self.Rw + su
        g[self._iu] = -(self.Rw * self.Uref + su * self.U)
        h[self._is] = self.Zc[:nc]
        lbx, ubx = np.full(self.n, -np.inf), np.full(self.n, np.inf)
        lbx[self._ix[0]] = ubx[self._ix[0]] = self.x0
        lbx[self._iu], ubx[self._iu] = self.lbu, self.ubu
        lbx[self._is] = 0.0
        lba, uba = np.zeros((N, self._rows_per)), np.zeros((N, self._rows_per))
        lba[:, :nx] = uba[:, :nx] = -b
        lba[:, nx:nx + nc], uba[:, nx:nx + nc] = -np.inf, self.uc[:, :nc] - Sb
        lba[:, nx + nc:], uba[:, nx + nc:] = self.lc[:, :nc] - Sb, np.inf
        w0 = np.zeros(self.n)
        w0[self._ix], w0[self._iu] = self.X, self.U
        t_qp = time.thread_time()
        sol = self._solver(h=ca.DM(self._Hsp, h), g=g, a=ca.DM(self._Asp, self._Anz), lba=lba.ravel(),
                           uba=uba.ravel(), lbx=lbx, ubx=ubx, x0=w0)
        t_qp = time.thread_time() - t_qp
        stats = self._solver.stats()
        w = np.asarray(sol["x"]).ravel()
        ok = bool(stats.get("success", False))
        status = 0 if ok else 1
        if not np.all(np.isfinite(w)):
            status = 3
        else:
            self.X[:] = w[self._ix]
            self.U[:] = np.clip(w[self._iu], self.lbu, self.ubu)  # IPM: inside up to its tolerance
        t2 = time.thread_time()
        Xd, Ud = self.X - self.Xref, self.U - self.Uref
        c = self.X[1:] @ self._sel.T
        viol = np.maximum(np.maximum(c - self.uc[:, :nc], self.lc[:, :nc] - c), 0.0)
        cost = 0.5 * float(np.sum(self.Qw * Xd * Xd) + np.sum(self.Rw * Ud * Ud)
                           + np.sum(self.Zc[:nc] * viol * viol))
        # lin_s: linearisation and QP assembly; qp_s: the HPIPM call alone
        self.info[:] = [status, stats.get("iter_count", 0), cost, t2 - t0 - t_qp, t_qp,
                        defect, float(viol.max(initial=0.0)), 0, 0, 0]
        return status

    def info_dict(self) -> dict:
        return dict(zip(INFO, self.info.tolist()))
