"""The thesis' solver, kept runnable for side-by-side timing: the same OCP (model, cost,
constraints, slack) as a multiple-shooting NLP solved to convergence by CasADi + IPOPT with
the exact Hessian, warm-started from the shifted previous solution. The thesis ran it with
N = 5, dt = 0.1 s at 10 Hz (config.thesis_baseline)."""
from __future__ import annotations

import time

import casadi as ca
import numpy as np

from flightstack.lib.nmpc.ocp import Ocp
from flightstack.lib.nmpc.rti import FAILED, MAX_ITER, OK, SolveResult

# The fastest set-up measured for the thesis formulation: the SX graph (expand; the MX graph is
# 2.6x slower) and the adaptive barrier update (15.5 instead of 17 iterations, -9 %). Where the
# time goes (N = 5, per solve; `m4 bench nmpc` reports it each run): the exact Hessian of the
# Lagrangian about 60 % (1.24 M SX instructions per evaluation, 249 k per RK4 interval against
# 4.1 k for the RK4 step itself: the ROM's posture-dependent centre of mass and inertia are
# costly to differentiate twice), the constraint Jacobian about 15 %, IPOPT + MUMPS (the only
# linear solver in this build) the rest. One RK4 step per interval is already the minimum.
# Compiled code does not help: the NLP's functions are 38 MB of straight-line C; gcc -O0
# builds them in 85 s of CPU and the Hessian then runs only 15 % faster than in CasADi's SX
# machine (code that size is bound by instruction fetch, not by the machine's dispatch);
# -O1 had not finished after 6 min of CPU and 5 GB of memory (the jit option: 20 min). Warm-starting
# the barrier (warm_start_init_point) saved nothing. A faster "same-size" re-implementation
# needs a lighter model, which is not this formulation.
IPOPT_OPTS = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.max_iter": 200,
              "expand": True, "ipopt.mu_strategy": "adaptive"}


class IpoptSolver:
    name = "ipopt"
    backend = "ipopt"

    def __init__(self, ocp: Ocp, opts: dict | None = None):
        self.ocp = ocp
        nx, nu, nc, N = ocp.nx, ocp.nu, ocp.nc, ocp.N
        self._build(opts or IPOPT_OPTS)
        self._w0: np.ndarray | None = None
        self._lam_g: np.ndarray | None = None
        self._sizes = (nx, nu, nc, N)

    def _build(self, opts: dict) -> None:
        ocp = self.ocp
        nx, nu, nc, N, npar = ocp.nx, ocp.nu, ocp.nc, ocp.N, ocp.np
        rk4 = ocp.rom.rk4(ocp.cfg.rk4_substeps)
        X = ca.MX.sym("X", nx, N + 1)
        U = ca.MX.sym("U", nu, N)
        S = ca.MX.sym("S", nc, N)
        x0 = ca.MX.sym("x0", nx)
        Xr = ca.MX.sym("Xr", nx, N + 1)
        Ur = ca.MX.sym("Ur", nu, N)
        Qw = ca.MX.sym("Qw", nx, N + 1)
        Pp = ca.MX.sym("P", npar)
        dts = ca.DM(ocp.dts).T
        Rw = ca.DM(ocp.Rw.T)
        Zc = ca.DM(ocp.Zc)
        Csel = ca.DM(ocp.selection)
        F = rk4.map(N)
        Xn = F(X[:, :N], U, ca.repmat(Pp, 1, N), dts)
        J = 0.5 * ca.sum1(ca.sum2(Qw * (X - Xr) ** 2)) + 0.5 * ca.sum1(ca.sum2(Rw * (U - Ur) ** 2)) \
            + 0.5 * ca.sum1(ca.sum2(ca.repmat(Zc, 1, N) * S ** 2))
        cx = Csel @ X[:, 1:]
        g = ca.vertcat(ca.vec(X[:, 0] - x0), ca.vec(X[:, 1:] - Xn), ca.vec(cx - S), ca.vec(cx + S))
        w = ca.vertcat(ca.vec(X), ca.vec(U), ca.vec(S))
        p = ca.vertcat(x0, ca.vec(Xr), ca.vec(Ur), ca.vec(Qw), Pp)
        self._solver = ca.nlpsol("nmpc_ipopt", "ipopt", {"x": w, "f": J, "g": g, "p": p}, opts)
        self._ng_dyn = nx * (N + 1)
        lc = np.tile(ocp.lc, N)  # column-major vec of [nc, N]
        uc = np.tile(ocp.uc, N)
        self._lbg = np.concatenate([np.zeros(self._ng_dyn), np.full(nc * N, -np.inf), lc])
        self._ubg = np.concatenate([np.zeros(self._ng_dyn), uc, np.full(nc * N, np.inf)])

    def set_tilt_max(self, rad: float) -> None:
        """The roll/pitch soft bound (the OCP's first two soft constraints) on every node."""
        nc, N, ng = self.ocp.nc, self.ocp.N, self._ng_dyn
        for j in (0, 1):
            self._ubg[ng + j:ng + nc * N:nc] = rad
            self._lbg[ng + nc * N + j::nc] = -rad

    def reset(self) -> None:
        self._w0 = None
        self._lam_g = None

    def warm_start(self, X: np.ndarray, U: np.ndarray) -> None:
        """Start the next solve from this trajectory (slacks from its violations)."""
        ocp = self.ocp
        c = X[1:] @ ocp.selection.T
        S = np.maximum(np.maximum(c - ocp.uc, ocp.lc - c), 0.0)
        self._w0 = np.concatenate([X.ravel(), U.ravel(), S.ravel()])
        self._lam_g = None

    def _unpack(self, w: np.ndarray):
        nx, nu, nc, N = self._sizes
        a = nx * (N + 1)
        b = a + nu * N
        X = w[:a].reshape(N + 1, nx)
        U = w[a:b].reshape(N, nu)
        S = w[b:].reshape(N, nc)
        return X, U, S

    def _shift(self, tau: float) -> None:
        t = self.ocp.t_nodes
        X, U, S = self._unpack(self._w0)
        ts = np.minimum(t + tau, t[-1])
        j = np.clip(np.searchsorted(t, ts, side="right"), 1, len(t) - 1)
        a = (ts - t[j - 1]) / (t[j] - t[j - 1])
        X = X[j - 1] + a[:, None] * (X[j] - X[j - 1])
        ju = np.minimum(j[:-1] - 1, len(t) - 2)
        self._w0 = np.concatenate([X.ravel(), U[ju].ravel(), S[ju].ravel()])

    def solve(self, x0, Xref, Uref, Qw, lbu, ubu, P, elapsed_s: float) -> SolveResult:
        nx, nu, nc, N = self._sizes
        t0 = time.perf_counter()
        if self._w0 is None:
            X = np.tile(x0, (N + 1, 1))
            U = np.tile(np.clip(Uref[0], lbu, ubu), (N, 1))
            self._w0 = np.concatenate([X.ravel(), U.ravel(), np.zeros(N * nc)])
        elif elapsed_s > 0:
            self._shift(elapsed_s)
        yi = self.ocp.yaw_index
        X0, _, _ = self._unpack(self._w0)
        turns = np.round((x0[yi] - X0[0, yi]) / (2 * np.pi))
        if turns:
            X0 = X0.copy()
            X0[:, yi] += 2 * np.pi * turns
            self._w0[: nx * (N + 1)] = X0.ravel()
        lbw = np.concatenate([np.full(nx * (N + 1), -np.inf), np.tile(lbu, N), np.zeros(nc * N)])
        ubw = np.concatenate([np.full(nx * (N + 1), np.inf), np.tile(ubu, N), np.full(nc * N, np.inf)])
        p = np.concatenate([x0, Xref.ravel(), Uref.ravel(), Qw.ravel(), P])
        args = dict(x0=self._w0, p=p, lbx=lbw, ubx=ubw, lbg=self._lbg, ubg=self._ubg)
        if self._lam_g is not None:
            args["lam_g0"] = self._lam_g
        c0 = time.thread_time()
        sol = self._solver(**args)
        cpu_s = time.thread_time() - c0
        stats = self._solver.stats()
        w = np.asarray(sol["x"]).ravel()
        ok = stats.get("success", False)
        status = OK if ok else (MAX_ITER if stats.get("return_status") == "Maximum_Iterations_Exceeded"
                                else FAILED)
        if np.all(np.isfinite(w)) and status != FAILED:
            self._w0 = w
            self._lam_g = np.asarray(sol["lam_g"]).ravel()
        else:
            self.reset()
            status = FAILED
        X, U, _ = self._unpack(w)
        # where IPOPT's time went (CPU seconds): the Hessian, the constraint Jacobian, the rest
        # (IPOPT itself and MUMPS)
        phases = {k[11:]: float(v) for k, v in stats.items() if k.startswith("t_proc_nlp_") and v}
        phases["total"] = cpu_s
        return SolveResult(X.copy(), U.copy(), status, int(stats.get("iter_count", 0)),
                           float(sol["f"]), time.perf_counter() - t0,
                           {"return_status": stats.get("return_status", ""), "t_proc_s": phases})
