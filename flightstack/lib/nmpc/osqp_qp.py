"""The RTI QP solved by OSQP on a fixed sparsity pattern: the fallback when there is no C
compiler (derivatives then run in CasADi's virtual machine), and a reference for the
native solver. Same buffers and meaning as native.NativeRti.

Variables z = [x_0..x_N, u_0..u_{N-1}, s_1..s_N] (s: one slack per soft constraint and
stage, penalised 0.5 Z s^2); rows: x_0 = x0, dynamics, input bounds, c(x_k) -/+ s_k against
the soft bounds, s >= 0. The dynamics blocks are dense in the pattern (explicit zeros), so
each tick only overwrites numbers."""
from __future__ import annotations

import time

import numpy as np
import osqp
import scipy.sparse as sp

from flightstack.lib.nmpc.native import INFO
from flightstack.lib.nmpc.ocp import Ocp
from flightstack.lib.nmpc.qp_workspace import QpWorkspace

_SOLVED = (int(osqp.SolverStatus.OSQP_SOLVED), int(osqp.SolverStatus.OSQP_SOLVED_INACCURATE))
_MAX_ITER = int(osqp.SolverStatus.OSQP_MAX_ITER_REACHED)
_INF = 1e20


class OsqpRti(QpWorkspace):
    def __init__(self, ocp: Ocp, key: str, cc: str | None = None, settings: dict | None = None):
        super().__init__(ocp, key, cc, "osqp")
        self._settings = dict(verbose=False, eps_abs=1e-3, eps_rel=1e-3, max_iter=4000, polishing=False,
                              warm_starting=True, adaptive_rho=True, check_termination=10)
        self._settings.update(settings or {})
        self._build_pattern()
        self._solver = None
        self._y = None

    # ---- pattern -------------------------------------------------------------------------
    def _build_pattern(self) -> None:
        nx, nu, N, nc = self.nx, self.nu, self.N, self.nc
        self.nz_x, self.nz_u = nx * (N + 1), nu * N
        n = self.nz_x + self.nz_u + nc * N
        self.n = n
        ux = lambda k: self.nz_x + k * nu  # noqa: E731  column of u_k
        sx = lambda k: self.nz_x + self.nz_u + (k - 1) * nc  # noqa: E731  column of s_k (k >= 1)
        rows, cols, tags = [], [], []
        r = 0
        for i in range(nx):  # x_0 = x0
            rows.append(r + i), cols.append(i), tags.append(-1)
        r += nx
        self._row_dyn = r
        # dynamics: x_{k+1} - A x_k - B u_k = b ; tags >= 0 index into the flat [A_k, B_k] values
        self._nAB = nx * (nx + nu)
        for k in range(N):
            for i in range(nx):
                rows.append(r + i), cols.append((k + 1) * nx + i), tags.append(-1)
            for j in range(nx):  # column-major A_k (CasADi output order)
                for i in range(nx):
                    rows.append(r + i), cols.append(k * nx + j), tags.append(k * self._nAB + j * nx + i)
            for j in range(nu):
                for i in range(nx):
                    rows.append(r + i), cols.append(ux(k) + j), tags.append(k * self._nAB + nx * nx + j * nx + i)
            r += nx
        self._row_u = r
        for k in range(N):
            for j in range(nu):
                rows.append(r + j), cols.append(ux(k) + j), tags.append(-1)
            r += nu
        self._row_soft = r
        sel = self._sel
        fixed_vals = {}
        for sign in (-1.0, +1.0):  # c - s <= uc ; c + s >= lc
            for k in range(1, N + 1):
                for j in range(nc):
                    for i in np.nonzero(sel[j])[0]:
                        rows.append(r + j), cols.append(k * nx + i), tags.append(-2 - len(fixed_vals))
                        fixed_vals[len(fixed_vals)] = sel[j, i]
                    rows.append(r + j), cols.append(sx(k) + j), tags.append(-2 - len(fixed_vals))
                    fixed_vals[len(fixed_vals)] = sign
                r += nc
        self._row_s = r
        for k in range(1, N + 1):
            for j in range(nc):
                rows.append(r + j), cols.append(sx(k) + j), tags.append(-1)
            r += nc
        self.m = r
        rows, cols, tags = np.array(rows), np.array(cols), np.array(tags)
        order = np.lexsort((rows, cols))
        rows, cols, tags = rows[order], cols[order], tags[order]
        indptr = np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=n))])
        self._A_indices, self._A_indptr = rows.astype(np.int64), indptr
        data = np.zeros(len(rows))
        data[tags == -1] = 1.0
        for t, v in fixed_vals.items():
            data[tags == -2 - t] = v
        self._A_data = data
        dyn = tags >= 0
        self._dyn_pos = np.nonzero(dyn)[0]
        self._dyn_src = tags[dyn]

    # ---- one tick ------------------------------------------------------------------------
    def solve(self) -> int:
        nx, nu, N, nc = self.nx, self.nu, self.N, self.nc
        t0 = time.perf_counter()
        xn, A, B = self._linearise()
        # b_k = f(X_k, U_k) - A X_k - B U_k
        b = xn - np.einsum("ikj,kj->ki", A, self.X[:N]) - np.einsum("ikj,kj->ki", B, self.U)
        AB = np.concatenate([A.transpose(1, 2, 0).reshape(N, nx * nx), B.transpose(1, 2, 0).reshape(N, nx * nu)],
                            axis=1).ravel()  # per k: column-major A then B
        self._A_data[self._dyn_pos] = -AB[self._dyn_src]
        t1 = time.perf_counter()
        # tracking + the same proximal (Levenberg-Marquardt) step terms as the native solver
        sx, su = self.opt[4], self.opt[5]
        q = np.concatenate([-(self.Qw * self.Xref + sx * self.X).ravel(),
                            -(self.Rw * self.Uref + su * self.U).ravel(), np.zeros(N * nc)])
        Pd = np.concatenate([(self.Qw + sx).ravel(), (self.Rw + su).ravel(), np.tile(self.Zc[:nc], N)])
        Pd = np.maximum(Pd, 1e-9)
        l = np.concatenate([self.x0, b.ravel(), self.lbu.ravel(),
                            np.full(N * nc, -_INF), self.lc[:, :nc].ravel(), np.zeros(N * nc)])
        u = np.concatenate([self.x0, b.ravel(), self.ubu.ravel(),
                            self.uc[:, :nc].ravel(), np.full(N * nc, _INF), np.full(N * nc, _INF)])
        if self._solver is None:
            self._solver = osqp.OSQP()
            Pm = sp.diags(Pd, format="csc")
            Am = sp.csc_matrix((self._A_data, self._A_indices, self._A_indptr), shape=(self.m, self.n))
            self._solver.setup(Pm, q, Am, l, u, **self._settings)
        else:
            self._solver.update(q=q, l=l, u=u, Px=Pd, Ax=self._A_data)
        S = np.maximum(self._soft_violation(), 0.0)
        zw = np.concatenate([self.X.ravel(), self.U.ravel(), S.ravel()])
        self._solver.warm_start(x=zw, y=self._y)
        res = self._solver.solve(raise_error=False)
        st = res.info.status_val
        ok = st in _SOLVED or st == _MAX_ITER
        status = 0 if st in _SOLVED else (1 if ok else 2)
        z = res.x
        if ok and z is not None and np.all(np.isfinite(z)):
            self.X[:] = z[: self.nz_x].reshape(N + 1, nx)
            self.U[:] = z[self.nz_x: self.nz_x + self.nz_u].reshape(N, nu)
            self._y = res.y
        else:
            status = 3 if ok else 2
            self._y = None
        t2 = time.perf_counter()
        Xd = self.X - self.Xref
        Ud = self.U - self.Uref
        viol = self._soft_violation()
        cost = 0.5 * float(np.sum(self.Qw * Xd * Xd) + np.sum(self.Rw * Ud * Ud)
                           + np.sum(self.Zc[:nc] * viol * viol))
        self.info[:] = [status, res.info.iter, cost, t1 - t0, t2 - t1,
                        float(np.max(np.abs(xn - self.X[1:]))), float(viol.max(initial=0.0)), 0, 0, 0]
        return status

    def _soft_violation(self) -> np.ndarray:
        c = self.X[1:] @ self._sel.T  # [N, nc]
        nc = self.nc
        return np.maximum(np.maximum(c - self.uc[:, :nc], self.lc[:, :nc] - c), 0.0)

    def info_dict(self) -> dict:
        return dict(zip(INFO, self.info.tolist()))
