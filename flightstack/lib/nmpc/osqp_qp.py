"""The RTI QP solved by OSQP on a fixed sparsity pattern: the fallback when there is no C
compiler (derivatives then run in CasADi's virtual machine), and a reference for the
native solver. Same buffers and meaning as native.NativeRti.

Variables z = [x_0..x_N, u_0..u_{N-1}]; rows: x_0 = x0, dynamics, input bounds. The soft
state constraints enter the cost as the same Gauss-Newton model of the smoothed penalty the
native solver uses. The dynamics blocks are dense in the pattern (explicit zeros), so each
tick only overwrites numbers."""
from __future__ import annotations

import time

import casadi as ca
import numpy as np
import osqp
import scipy.sparse as sp

from flightstack.lib.nmpc import codegen
from flightstack.lib.nmpc.native import INFO, lin_function
from flightstack.lib.nmpc.ocp import Ocp

_SOLVED = (int(osqp.SolverStatus.OSQP_SOLVED), int(osqp.SolverStatus.OSQP_SOLVED_INACCURATE))
_MAX_ITER = int(osqp.SolverStatus.OSQP_MAX_ITER_REACHED)


def _softplus(a: np.ndarray, eps: float):
    """eps * log(1 + exp(a / eps)) and its derivative, overflow-safe (as rti_pdas.c)."""
    z = np.clip(a / eps, -60.0, 60.0)
    e = np.exp(-np.abs(z))
    s = eps * (np.maximum(z, 0.0) + np.log1p(e))
    ds = np.where(z >= 0, 1.0 / (1.0 + e), e / (1.0 + e))
    return s, ds


class OsqpRti:
    def __init__(self, ocp: Ocp, key: str, cc: str | None = None, settings: dict | None = None):
        nx, nu, N, nc = ocp.nx, ocp.nu, ocp.N, ocp.nc
        self.nx, self.nu, self.np, self.N, self.nc = nx, nu, ocp.np, N, nc
        lin = lin_function(ocp.rom.rk4(ocp.cfg.rk4_substeps), nx, nu, ocp.np).map(N)
        ins = lin.mx_in()
        lin = ca.Function("rom_lin_map", ins, lin.call(ins))
        self._lin, compiled = codegen.compiled_function(lin, key, cc=cc)
        self.backend = "osqp" if compiled else "osqp-vm"
        ncm = max(nc, 1)
        z = np.zeros
        self.x0, self.X, self.U = z(nx), z((N + 1, nx)), z((N, nu))
        self.P, self.dt = z((N, ocp.np)), z(N)
        self.Xref, self.Uref = z((N + 1, nx)), z((N, nu))
        self.Qw, self.Rw = z((N + 1, nx)), z((N, nu))
        self.lbu, self.ubu = z((N, nu)), z((N, nu))
        self.lc, self.uc, self.Zc = z((N, ncm)), z((N, ncm)), z(ncm)
        self.act_u, self.act_c = z((N, nu)), z((N, ncm))  # unused (OSQP keeps its own duals)
        self.opt = np.zeros(8)  # native solver options; OSQP reads the proximal weights 4, 5
        self.info = z(len(INFO))
        sel = np.zeros((nc, nx))
        for j, i in enumerate(ocp.idxbx):
            sel[j, i] = 1.0
        if ocp.C is not None:
            sel[len(ocp.idxbx):] = ocp.C
        self._sel = sel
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
        n = self.nz_x + self.nz_u
        self.n = n
        rows, cols, tags = [], [], []
        r = 0
        for i in range(nx):  # x_0 = x0
            rows.append(r + i), cols.append(i), tags.append(-1)
        r += nx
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
                    rows.append(r + i), cols.append(self.nz_x + k * nu + j),
                    tags.append(k * self._nAB + nx * nx + j * nx + i)
            r += nx
        for k in range(N):
            for j in range(nu):
                rows.append(r + j), cols.append(self.nz_x + k * nu + j), tags.append(-1)
            r += nu
        self.m = r
        rows, cols, tags = np.array(rows), np.array(cols), np.array(tags)
        order = np.lexsort((rows, cols))
        rows, cols, tags = rows[order], cols[order], tags[order]
        self._A_indices = rows.astype(np.int64)
        self._A_indptr = np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=n))])
        self._A_data = np.where(tags == -1, 1.0, 0.0)
        dyn = tags >= 0
        self._dyn_pos = np.nonzero(dyn)[0]
        self._dyn_src = tags[dyn]
        # Hessian (upper triangle): the diagonal plus, per stage, the couplings of general
        # soft-constraint rows (sagittal pairs)
        sel = self._sel
        pr, pc = list(range(n)), list(range(n))
        pairs = set()
        for j in range(nc):
            nzj = np.nonzero(sel[j])[0]
            pairs |= {(int(a), int(b)) for a in nzj for b in nzj if a < b}
        self._pairs = sorted(pairs)
        for k in range(1, N + 1):
            for a, b in self._pairs:
                pr.append(k * nx + a), pc.append(k * nx + b)
        pr, pc = np.array(pr), np.array(pc)
        order = np.lexsort((pr, pc))
        self._P_perm = np.argsort(order)  # position in CSC data of each entry above
        self._P_indices = pr[order].astype(np.int64)
        self._P_indptr = np.concatenate([[0], np.cumsum(np.bincount(pc[order], minlength=n))])

    # ---- one tick ------------------------------------------------------------------------
    def _linearise(self):
        N = self.N
        xn, A, B = self._lin(self.X[:N].T, self.U.T, self.P.T, self.dt[None, :])
        xn = np.asarray(xn).T  # [N, nx]
        A = np.asarray(A).reshape(self.nx, N, self.nx)  # rows i, (k, j)
        B = np.asarray(B).reshape(self.nx, N, self.nu)
        return xn, A, B

    def _soft_terms(self):
        """Gauss-Newton model of the smoothed soft-constraint penalty at the linearisation
        point (as rti_pdas.c): curvature hc [N, nc] and linear coefficient gc [N, nc]."""
        nc, eps = self.nc, max(self.opt[3], 1e-9)
        v = self.X[1:] @ self._sel.T
        su, du = _softplus(v - self.uc[:, :nc], eps)
        sl, dl = _softplus(self.lc[:, :nc] - v, eps)
        Z = self.Zc[:nc]
        return Z * (du * du + dl * dl), Z * (du * (su - du * v) - dl * (sl + dl * v))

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
        # tracking + soft penalties + the same proximal step terms as the native solver
        sx, su = self.opt[4], self.opt[5]
        hc, gc = self._soft_terms()
        Hx = self.Qw + sx
        qx = -(self.Qw * self.Xref + sx * self.X)
        Hx[1:] += hc @ (self._sel ** 2)  # box rows: diagonal; general rows: diagonal part
        qx[1:] += gc @ self._sel
        diag = np.concatenate([Hx.ravel(), (self.Rw + su).ravel()])
        offd = np.zeros((N, len(self._pairs)))
        for m, (ia, ib) in enumerate(self._pairs):
            offd[:, m] = hc @ (self._sel[:, ia] * self._sel[:, ib])
        Pvals = np.concatenate([np.maximum(diag, 1e-9), offd.ravel()])
        Px = np.empty_like(Pvals)
        Px[self._P_perm] = Pvals
        q = np.concatenate([qx.ravel(), -(self.Rw * self.Uref + su * self.U).ravel()])
        l = np.concatenate([self.x0, b.ravel(), self.lbu.ravel()])
        u = np.concatenate([self.x0, b.ravel(), self.ubu.ravel()])
        if self._solver is None:
            self._solver = osqp.OSQP()
            Pm = sp.csc_matrix((Px, self._P_indices, self._P_indptr), shape=(self.n, self.n))
            Am = sp.csc_matrix((self._A_data, self._A_indices, self._A_indptr), shape=(self.m, self.n))
            self._solver.setup(Pm, q, Am, l, u, **self._settings)
        else:
            self._solver.update(q=q, l=l, u=u, Px=Px, Ax=self._A_data)
        self._solver.warm_start(x=np.concatenate([self.X.ravel(), self.U.ravel()]), y=self._y)
        res = self._solver.solve(raise_error=False)
        st = res.info.status_val
        ok = st in _SOLVED or st == _MAX_ITER
        status = 0 if st in _SOLVED else (1 if ok else 2)
        z = res.x
        if ok and z is not None and np.all(np.isfinite(z)):
            self.X[:] = z[: self.nz_x].reshape(N + 1, nx)
            self.U[:] = z[self.nz_x:].reshape(N, nu)
            self._y = res.y
        else:
            status = 3 if ok else 2
            self._y = None
        t2 = time.perf_counter()
        Xd = self.X - self.Xref
        Ud = self.U - self.Uref
        v = self.X[1:] @ self._sel.T
        eps = max(self.opt[3], 1e-9)
        s_u, _ = _softplus(v - self.uc[:, :nc], eps)
        s_l, _ = _softplus(self.lc[:, :nc] - v, eps)
        viol = np.maximum(np.maximum(v - self.uc[:, :nc], self.lc[:, :nc] - v), 0.0)
        cost = 0.5 * float(np.sum(self.Qw * Xd * Xd) + np.sum(self.Rw * Ud * Ud)
                           + np.sum(self.Zc[:nc] * (s_u * s_u + s_l * s_l)))
        self.info[:] = [status, res.info.iter, cost, t1 - t0, t2 - t1,
                        float(np.max(np.abs(xn - self.X[1:]))), float(viol.max(initial=0.0)), 0, 0, 0]
        return status

    def info_dict(self) -> dict:
        return dict(zip(INFO, self.info.tolist()))
