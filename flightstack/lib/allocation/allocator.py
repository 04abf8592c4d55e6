"""Posture-aware control allocation: one small OSQP problem per tick.

Decision variable: the *delivered* rotor thrusts t (N), bounded by 0 <= t_i <= t_max_i
(t_max_i = eta_i * T_max with eta the rotor's estimated effectiveness). The demanded wrench
w = [tau (3, N m); F (3, N)] is met in priority order by weights on the residual rows

    roll, pitch  >  collective force (along the demanded force)  >  yaw  >  lateral force

plus a small regulariser lambda |t - t_pref|^2 (t_pref = the NMPC's planned thrusts) that
only decides where the wrench leaves freedom (4 rotors meet 4 axes exactly, so it matters for
degenerate postures and removed rotors). Condensed form, 4 variables, box constraints:

    min 1/2 t' P t + q' t,   P = 2 (G'G + lambda I),  q = -2 (G'h + lambda t_pref),
    G = W^1/2 S B,  h = W^1/2 S w,   0 <= t <= t_max

When the unconstrained weighted least-squares answer lies inside the box (clear of every
bound) it is the optimum and no QP is solved. Otherwise: sparsity is fixed (P dense upper
triangle, A = I); each tick updates Px, q, u and solves warm-started. OSQP's answer seeds an exact active-set refinement in numpy (OSQP's own polish
prints to stdout from C), which is lexicographic: the weighted residual first, the
regulariser only on what is left free. If OSQP fails or hits its time limit, the clipped
weighted pseudo-inverse answers and `fallback_count` goes up.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

from flightstack.lib.allocation import kernels
from flightstack.lib.finite import all_finite

ROW_NAMES = ("roll", "pitch", "yaw", "collective", "lateral_1", "lateral_2")
_DOWN_FORCE = np.array([0.0, 0.0, -1.0])  # the force axis when no force is demanded


@dataclass(frozen=True)
class AllocatorConfig:
    # Residual weights: per (N m)^2 for torques, per N^2 for forces.
    w_roll_pitch: float = 1e7
    w_collective: float = 1e3
    w_yaw: float = 1e2
    w_lateral: float = 1e-3
    w_regulariser: float = 1e-6  # per N^2 of distance from t_pref
    eps: float = 1e-7  # OSQP absolute and relative tolerance
    max_iter: int = 400
    # OSQP wall-clock limit per solve (0 = none). Off by default: a wall-clock limit would make
    # lockstep SITL runs depend on machine load; max_iter bounds the work deterministically.
    time_limit_s: float = 0.0


@dataclass(frozen=True)
class Allocation:
    t: np.ndarray  # delivered thrusts [n], N
    achieved: np.ndarray  # B t [6]
    unallocated: np.ndarray  # demand - achieved [6]
    saturated: np.ndarray  # [n] bool: at a bound that is not a removed rotor's 0
    ok: bool  # False: bad input, t is the last good answer
    used_fallback: bool
    exact: bool  # the refinement proved the answer optimal (KKT) to round-off
    iterations: int
    status: str


class ControlAllocator:
    def __init__(self, n_rotors: int = 4, config: AllocatorConfig = AllocatorConfig()):
        self.n = n_rotors
        self.config = config
        n = n_rotors
        self._iu_r = np.concatenate([np.arange(j + 1) for j in range(n)])  # CSC upper-tri order
        self._iu_c = np.concatenate([np.full(j + 1, j) for j in range(n)])
        self._solver: osqp.OSQP | None = None
        self._ext = None
        self._last_t = np.zeros(n)
        self._warm_y = np.zeros(n)
        self.fallback_count = 0
        self.bad_input_count = 0
        self.inexact_count = 0
        self.solves = 0
        self._eye = np.eye(n)
        self._conditioned: tuple | None = None  # (GtG, well conditioned?) of the last ask
        self._set_weights(config)

    def _set_weights(self, c: AllocatorConfig) -> None:
        w = np.array([c.w_roll_pitch, c.w_roll_pitch, c.w_yaw, c.w_collective, c.w_lateral, c.w_lateral])
        if not np.all(np.isfinite(w)) or np.any(w <= 0) or not c.w_regulariser > 0:
            raise ValueError(f"allocator weights must be positive and finite: {c}")
        self._sqrt_w = np.sqrt(w)
        self._lam = float(c.w_regulariser)

    def configure(self, config: AllocatorConfig) -> None:
        """New weights / tolerances (from parameters); keeps the warm start."""
        self._set_weights(config)
        if self._solver is not None and (config.eps, config.max_iter, config.time_limit_s) != (
                self.config.eps, self.config.max_iter, self.config.time_limit_s):
            self._solver.update_settings(eps_abs=config.eps, eps_rel=config.eps, max_iter=config.max_iter,
                                         time_limit=self._osqp_time_limit(config))
        self.config = config

    @staticmethod
    def _osqp_time_limit(c: AllocatorConfig) -> float:
        return c.time_limit_s if c.time_limit_s > 0 else 1e10  # OSQP's own "no limit"

    # ---- problem data -------------------------------------------------------------------
    @staticmethod
    def row_transform(force_axis: np.ndarray) -> np.ndarray:
        """S (6x6): torques unchanged, force split into the collective axis and two lateral
        directions (orthonormal, so lateral weights do not depend on the basis choice)."""
        ax, ay, az = np.asarray(force_axis, dtype=float) / math.sqrt(float(np.dot(force_axis, force_axis)))
        S = np.empty((6, 6))
        kernels.row_transform(float(ax), float(ay), float(az), S)
        return S

    def _weighted(self, B: np.ndarray, wrench: np.ndarray, axis: np.ndarray | None):
        """(G, h, G'G, G'h, the unconstrained answer or None) — kernels.weighted_least_squares."""
        if axis is None:
            F = wrench[3:6]
            f0, f1, f2 = F.tolist()
            axis = F if f0 * f0 + f1 * f1 + f2 * f2 > 1e-12 else _DOWN_FORCE
        n = self.n
        G, h, GtG, Gth, t_unc = np.empty((6, n)), np.empty(6), np.empty((n, n)), np.empty(n), np.empty(n)
        ok = kernels.weighted_least_squares(np.ascontiguousarray(B), np.ascontiguousarray(wrench), self._sqrt_w,
                                            np.ascontiguousarray(axis, dtype=float), G, h, GtG, Gth, t_unc)
        return G, h, GtG, Gth, (t_unc if ok else None)

    def _setup(self, P_data: np.ndarray, q: np.ndarray, u: np.ndarray) -> None:
        n, c = self.n, self.config
        P = sp.csc_matrix((P_data, self._iu_r, np.concatenate([[0], np.cumsum(np.arange(1, n + 1))])),
                          shape=(n, n))
        s = osqp.OSQP()
        s.setup(P, q, sp.identity(n, format="csc"), np.zeros(n), u, verbose=False,
                eps_abs=c.eps, eps_rel=c.eps, max_iter=c.max_iter, polishing=False,
                warm_starting=True, time_limit=self._osqp_time_limit(c), check_termination=5,
                adaptive_rho=True, scaling=10)
        self._solver = s
        # osqp >= 1.0 keeps the compiled solver in `_solver`; calling it directly skips ~40 us
        # of Python bookkeeping per tick (derivative caches, an info namespace).
        ext = getattr(s, "_solver", None)
        self._ext = ext if ext is not None and hasattr(ext, "update_data_vec") else None

    def _solve(self, Px: np.ndarray, q: np.ndarray, u: np.ndarray, x_warm: np.ndarray):
        """Update data, warm start, solve; returns (status_val, status, iterations, x, y)."""
        if self._solver is None:
            self._setup(Px, q, u)
        ext = self._ext
        if ext is not None:
            ext.update_data_vec(q=q, l=None, u=u)
            ext.update_data_mat(P_x=Px, P_i=None, A_x=None, A_i=None)
            ext.warm_start(x_warm, self._warm_y)
            ext.solve()
            info = ext.info
            return info.status_val, info.status, info.iter, np.array(ext.solution.x), np.array(ext.solution.y)
        s = self._solver
        s.update(Px=Px, q=q, u=u)
        s.warm_start(x=x_warm, y=self._warm_y)
        res = s.solve(raise_error=False)
        return res.info.status_val, res.info.status, res.info.iter, res.x, res.y

    def _bad_input(self, B, wrench, t_max, t_pref, force_axis) -> bool:
        n = self.n
        if B.shape != (6, n) or wrench.shape != (6,) or t_max.shape != (n,) or t_pref.shape != (n,):
            return True
        if not all_finite(B, wrench, t_max, t_pref):
            return True
        if force_axis is not None:
            fa = np.asarray(force_axis, dtype=float)
            if fa.shape != (3,) or not float(fa @ fa) > 0 or not all_finite(fa):
                return True
        return min(t_max.tolist()) < 0

    # ---- one tick -----------------------------------------------------------------------
    def allocate(self, B: np.ndarray, wrench: np.ndarray, t_max: np.ndarray,
                 t_pref: np.ndarray | None = None, force_axis: np.ndarray | None = None) -> Allocation:
        """Thrusts for `wrench` (moments about the same point B uses). t_pref defaults to the
        previous answer. A non-finite or malformed input returns the last good thrusts, ok=False."""
        n = self.n
        B = np.asarray(B, dtype=float)
        wrench = np.asarray(wrench, dtype=float)
        t_max = np.asarray(t_max, dtype=float)
        t_pref = self._last_t if t_pref is None else np.asarray(t_pref, dtype=float)
        if self._bad_input(B, wrench, t_max, t_pref, force_axis):
            self.bad_input_count += 1
            t = self._last_t.copy()
            ok_B = B.shape == (6, n) and np.isfinite(B).all()
            achieved = B @ t if ok_B else np.full(6, np.nan)
            return Allocation(t, achieved, np.full(6, np.nan), np.zeros(n, bool), False, False, False, 0,
                              "bad input")
        t_pref = np.minimum(np.maximum(t_pref, 0.0), t_max)
        # Warm start: the unconstrained weighted least-squares answer clipped into the box
        # (the optimum itself whenever the demand is feasible), else the previous answer.
        G, h, GtG, Gth, t_unc = self._weighted(B, wrench, force_axis)
        lam = self._lam
        self.solves += 1
        tm = t_max.tolist()  # the checks below in plain floats: four numbers each
        if t_unc is not None and all_finite(t_unc):
            tu = t_unc.tolist()
            tol_b = 1e-6 * max(1.0, max(tm))
            if min(tu) > tol_b and min(m - x for m, x in zip(tm, tu)) > tol_b:
                # The unconstrained optimum is inside the box, clear of every bound: it is the
                # answer, and the box QP has nothing to decide (the usual tick).
                return self._answer(B, wrench, t_max, t_unc, False, True, 0, "unconstrained")
            removed = [m <= 0.0 for m in tm]
            if any(removed) and not all(removed):
                # Removed rotors sit at 0; if the others' optimum is clear of their bounds
                # it is the answer (the refinement's first active set, solved directly).
                t = self._solve_fixed(G, h, GtG, Gth, t_pref, np.array(removed))
                if t is not None:
                    free = [(m, x) for m, x, r in zip(tm, t.tolist(), removed) if not r]
                    if min(m - x for m, x in free) > tol_b and min(x for _, x in free) > tol_b:
                        return self._answer(B, wrench, t_max, t, False, True, 0, "unconstrained, removed rotors at 0")
            x_warm = np.minimum(np.maximum(t_unc, 0.0), t_max)
        else:
            t_unc = None
            x_warm = np.minimum(np.maximum(self._last_t, 0.0), t_max)
        Px = 2.0 * (GtG + lam * self._eye)[self._iu_r, self._iu_c]
        q = -2.0 * (Gth + lam * t_pref)
        status_val, status, iters, x0, y0 = self._solve(Px, q, t_max, x_warm)
        used_fallback = False
        if (status_val == 1 or status_val == 2) and x0 is not None and math.isfinite(float(x0.sum())):
            self._warm_y = y0
        else:
            self.fallback_count += 1
            used_fallback = True
            status = f"fallback ({status})"
            x0 = np.minimum(np.maximum(np.linalg.lstsq(G, h, rcond=1e-10)[0], 0.0), t_max)
            self._warm_y = np.zeros(n)
        t, exact = self._refine(G, h, GtG, Gth, t_max, t_pref, x0, t_unc)
        if not exact:
            self.inexact_count += 1
        return self._answer(B, wrench, t_max, t, used_fallback, exact, iters, status)

    @property
    def sqrt_weights(self) -> np.ndarray:
        """The residual rows' square-root weights (roll, pitch, yaw, collective, lateral x2)."""
        return self._sqrt_w

    @property
    def regulariser(self) -> float:
        return self._lam

    def accept(self, t: np.ndarray) -> None:
        """An unconstrained answer found outside allocate (the mixer's compiled usual tick, the
        same sums): counted as a solve and kept as the previous answer."""
        self.solves += 1
        self._last_t = t

    def _answer(self, B, wrench, t_max, t, used_fallback, exact, iters, status) -> Allocation:
        tl = [min(max(x, 0.0), m) for x, m in zip(t.tolist(), t_max.tolist())]  # bounds hold whatever the solver did
        t = np.array(tl)
        self._last_t = t
        achieved = B @ t
        sat = np.array([m > 0 and (x <= 1e-7 * m or x >= m * (1 - 1e-7)) for x, m in zip(tl, t_max.tolist())],
                       dtype=bool)
        return Allocation(t, achieved, wrench - achieved, sat, True, used_fallback, exact, int(iters), status)

    def _lexicographic(self, GtG, Gth, t_pref):
        """(M, b, lambda): the residual-only normal equations when GtG is well conditioned,
        else the regularised problem OSQP solves."""
        memo = self._conditioned
        if memo is None or memo[0] is not GtG:  # asked twice per QP tick for the same matrix
            memo = self._conditioned = (GtG, bool(kernels.well_conditioned(np.ascontiguousarray(GtG))))
        if not memo[1]:
            lam = self._lam
            return GtG + lam * self._eye, Gth + lam * t_pref, lam
        return GtG, Gth, 0.0

    def _solve_fixed(self, G, h, GtG, Gth, t_pref, fixed_at_zero):
        """The (lexicographic) optimum with the `fixed_at_zero` rotors held at 0, others free."""
        M, b, lam = self._lexicographic(GtG, Gth, t_pref)
        t = np.empty(self.n)
        ok = kernels.solve_fixed(G, h, M, b, lam, np.ascontiguousarray(t_pref, dtype=float),
                                 np.ascontiguousarray(fixed_at_zero, dtype=np.bool_), t)
        return t if ok else None

    def _refine(self, G, h, GtG, Gth, t_max, t_pref, x0, t_unc=None):
        """Exact primal active-set iterations seeded with OSQP's active set
        (kernels.active_set).

        Lexicographic when the normal matrix is well conditioned (weighted residual only,
        lambda = 0), else the regularised problem OSQP solved. Works on the full 4x4 system
        with fixed variables replaced by identity rows (cheap masks, no fancy indexing)."""
        tscale = max(1.0, float(t_max.max()))
        tol_b = 1e-6 * tscale
        if float(x0.min()) > tol_b and float((t_max - x0).min()) > tol_b:
            # Common case: OSQP found no active bound; the unconstrained answer settles it.
            t = t_unc
            if t is not None and float(t.min()) >= 0.0 and float((t_max - t).min()) >= 0.0:
                return t, True
        M, b, lam_used = self._lexicographic(GtG, Gth, t_pref)
        gscale = 1e-9 * max(1.0, float(np.abs(Gth).max()))
        t = np.empty(self.n)
        f = np.ascontiguousarray
        exact = kernels.active_set(G, h, f(M), f(b), lam_used, f(t_max, dtype=float), f(t_pref, dtype=float),
                                   f(x0, dtype=float), tol_b, tscale, gscale, t)
        return t, bool(exact)
