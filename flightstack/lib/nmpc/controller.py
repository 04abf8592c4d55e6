"""The NMPC as a step(now_us, inputs) -> NmpcPlan core (no bus; the wall clock is read only
to measure the solve time).

Per tick: pack the state, sample the reference on the horizon, bound the thrust by the
fault information, solve (RTI, or IPOPT for the baselines), publish the first inputs and the
predicted trajectory. Bad input (non-finite state or reference) never reaches the solver:
the last plan is held (shifted to now) and status = 3. A failed solve also holds the last
plan, status = 2 and failed_count + 1. Disarmed: zero thrust, zero joint acceleration, and
the warm start is dropped.
"""
from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from flightstack.lib.nmpc import kernels
from flightstack.lib.nmpc.config import NmpcConfig
from flightstack.lib.nmpc.disturbance import DisturbanceObserver
from flightstack.lib.nmpc.ocp import HorizonReference, Ocp
from flightstack.lib.nmpc.rti import FAILED, RtiSolver, SolveResult
from flightstack.lib.rotation import quat_to_euler
from flightstack.lib.finite import all_finite
from flightstack.model.m4 import M4Model
from flightstack.topics import NmpcPlan, ReferenceTrajectory, VehicleState

STATUS_OK, STATUS_MAX_ITER, STATUS_HELD, STATUS_BAD_INPUT = 0, 1, 2, 3


def sample_reference(ref: ReferenceTrajectory, t_us: np.ndarray) -> HorizonReference:
    """Linear interpolation of a ReferenceTrajectory at t_us (held beyond its ends)."""
    ts = np.asarray(ref.t_us, dtype=float)
    p = np.asarray(ref.p_N, dtype=float).reshape(-1, 3)
    v = np.asarray(ref.v_N, dtype=float).reshape(-1, 3)
    yaw = np.asarray(ref.yaw_rad, dtype=float).reshape(-1)
    t = np.asarray(t_us, dtype=float)
    # the usual tick (increasing times, yaw held) in one compiled call, numpy's numbers
    P, V, Y = np.empty((t.size, 3)), np.empty((t.size, 3)), np.empty(t.size)
    try:
        if kernels.sample_reference(ts, p, v, yaw, t, P, V, Y):
            return HorizonReference(P, V, Y)
    except (TypeError, ValueError):  # another layout or shape: numpy's answer or its error
        pass
    return _sample_reference_numpy(ts, p, v, yaw, t)


def _sample_reference_numpy(ts, p, v, yaw, t) -> HorizonReference:
    if ts.size == 1:
        n = t.size
        return HorizonReference(np.tile(p[0], (n, 1)), np.tile(v[0], (n, 1)), np.full(n, yaw[0]))
    P = np.column_stack([np.interp(t, ts, p[:, i]) for i in range(3)])
    V = np.column_stack([np.interp(t, ts, v[:, i]) for i in range(3)])
    fin = np.isfinite(yaw)
    if fin.all():
        Y = np.interp(t, ts, np.unwrap(yaw))
    elif fin.any():
        Y = np.interp(t, ts[fin], np.unwrap(yaw[fin]))
        # NaN (yaw free) wherever the nearest sample is NaN
        nearest = np.clip(np.searchsorted(ts, t), 0, ts.size - 1)
        Y[~fin[nearest]] = np.nan
    else:
        Y = np.full(t.size, np.nan)
    return HorizonReference(P, V, Y)


def _finite(*arrays: np.ndarray) -> bool:
    """all_finite(*arrays) for 2 or 8 arrays, in one compiled pass while every entry is below
    1e300 in magnitude: then no sum of them overflows, so all_finite's sums are finite exactly
    when the entries are. Its own answer otherwise, and for what is not a float64 array."""
    try:
        r = kernels.finite_below(tuple(a.ravel() for a in arrays), 1e300)
    except (TypeError, AttributeError):
        r = -1
    return all_finite(*arrays) if r < 0 else r == 1


class NmpcController:
    def __init__(self, model: M4Model, config: NmpcConfig, solver: str = "rti",
                 backend: str = "auto", cc: str | None = None):
        self.model, self.cfg = model, config
        self.ocp = Ocp(model, config)
        if solver == "rti":
            self.solver = RtiSolver(self.ocp, backend=backend, cc=cc)
        elif solver == "ipopt":
            from flightstack.lib.nmpc.ipopt import IpoptSolver
            self.solver = IpoptSolver(self.ocp)
        else:
            raise ValueError(f"solver must be 'rti' or 'ipopt', got {solver!r}")
        self.observer = (DisturbanceObserver(self.ocp, cc=cc)
                         if config.fault_info == "disturbance" or config.disturbance_observer else None)
        self.failed_count = 0
        self.bad_input_count = 0
        self._last: SolveResult | None = None
        self._last_t_us: int | None = None
        self._last_plan: NmpcPlan | None = None
        self._prev_t_us: int | None = None
        self._hold: tuple[np.ndarray, float] | None = None
        self.last_result: SolveResult | None = None
        self._t_rel_us: dict[int, np.ndarray] = {}  # plan node times relative to node k0
        self._t_nodes_us = 1e6 * self.ocp.t_nodes
        self.tilt_max_rad = config.limits.tilt_max_rad  # the plan's roll/pitch bound now

    # ---- helpers ---------------------------------------------------------------------------
    def state_vector(self, s: VehicleState) -> np.ndarray:
        return self.ocp.rom.state(s.p_N, quat_to_euler(np.asarray(s.q_NB, dtype=float)), s.phi, s.psi,
                                  s.v_N, s.w_B, s.phi_rate, s.psi_rate)

    def set_tilt_max(self, rad: float | None) -> None:
        """Tighten the plan's roll/pitch bound (never past the profile's own); None restores it."""
        own = self.cfg.limits.tilt_max_rad
        rad = own if rad is None else min(float(rad), own)
        if rad != self.tilt_max_rad:
            self.solver.set_tilt_max(rad)
            self.tilt_max_rad = rad

    def reset(self) -> None:
        self.solver.reset()
        self._last = None
        self._last_t_us = None
        self._prev_t_us = None
        self._hold = None
        if self.observer is not None:
            self.observer.reset()

    def _zero_plan(self, now_us: int, sample_us: int) -> NmpcPlan:
        return NmpcPlan(timestamp_us=now_us, timestamp_sample_us=sample_us, T=np.zeros(4),
                        phi_acc=np.zeros(4), psi_acc=np.zeros(4), dt_s=self.cfg.dt_s,
                        failed_count=self.failed_count)

    def _plan(self, now_us: int, sample_us: int, res: SolveResult, status: int,
              k0: int = 0, solve_time_us: int = 0) -> NmpcPlan:
        """The OCP plans delivered thrust and the topic carries it as planned: the mixer is
        the one place that turns delivered thrust into commands."""
        L, N = self.ocp.L, self.ocp.N
        X, U = res.X, res.U
        k0 = min(k0, N - 1)
        u0 = U[k0]
        rel = self._t_rel_us.get(k0)
        if rel is None:
            rel = self._t_rel_us[k0] = np.round(1e6 * (self.ocp.t_nodes - self.ocp.t_nodes[k0])).astype(np.int64)
        t_nodes = now_us + rel
        T_plan = np.empty((N, L.T.stop - L.T.start))
        kernels.clip_columns(U, L.T.start, 0.0, self.cfg.limits.thrust_max_N, T_plan)
        return NmpcPlan(
            timestamp_us=now_us, timestamp_sample_us=sample_us,
            T=T_plan[k0].copy(), phi_acc=u0[L.phi_acc].copy(),
            psi_acc=u0[L.psi_acc].copy() if L.full else np.zeros(4),
            dt_s=self.cfg.dt_s, t_us=t_nodes, w_B=X[:, L.w].copy(), euler=X[:, L.eul].copy(), p_N=X[:, L.p].copy(),
            T_plan=T_plan, phi_plan=X[:, L.phi].copy(),
            psi_plan=X[:, L.psi].copy() if L.full else np.zeros((N + 1, 4)),
            status=status, solve_time_us=int(solve_time_us), cost=float(res.cost),
            iterations=int(res.iterations), failed_count=self.failed_count)

    def _held(self, now_us: int, sample_us: int, status: int) -> NmpcPlan:
        """The last good plan, advanced to now (or zero thrust if there is none)."""
        if self._last is None:
            return replace(self._zero_plan(now_us, sample_us), status=status)
        age = (now_us - self._last_t_us) * 1e-6
        k = int(np.searchsorted(self.ocp.t_nodes, age, side="right") - 1)
        return self._plan(now_us, sample_us, self._last, status, k0=max(k, 0))

    # ---- the tick ------------------------------------------------------------------------
    def step(self, now_us: int, state: VehicleState | None, reference: ReferenceTrajectory | None,
             effectiveness: np.ndarray | None = None, armed: bool = True,
             applied_T: np.ndarray | None = None, landed: bool = False, thrust_scale: float = 1.0,
             wind_N: tuple[float, float] | None = None) -> NmpcPlan:
        """applied_T: the thrust the NMPC should believe was delivered since the last tick
        (the allocation's, ControlAllocatorStatus.thrust_delivered_N), for the disturbance
        observer; default the plan's own. landed: ground contact, where the observer would integrate the ground's
        reaction as a disturbance: it is reset instead. thrust_scale: each rotor's reachable share of its
        rated thrust at the measured battery voltage. wind_N: the horizontal wind (north, east)
        the ROM's drag acts in; None for still air."""
        sample_us = state.timestamp_sample_us if state is not None else now_us
        if not armed:
            self.reset()
            plan = self._zero_plan(now_us, sample_us)
            self._last_plan = plan
            return plan
        if state is None or not _finite(state.p_N, state.v_N, state.q_NB, state.w_B, state.phi,
                                     state.psi, state.phi_rate, state.psi_rate):
            return self._bad(now_us, sample_us)
        x0 = self.state_vector(state)
        t_us = now_us + self._t_nodes_us
        if reference is None:
            # no reference: hold where we were when it went missing
            if self._hold is None:
                self._hold = (x0[self.ocp.L.p].copy(), float(x0[self.ocp.yaw_index]))
            href = HorizonReference.hold(self._hold[0], self._hold[1], self.ocp.N + 1)
        else:
            self._hold = None
            try:
                href = sample_reference(reference, t_us)
            except (ValueError, TypeError):
                return self._bad(now_us, sample_us)
            if not href.is_finite():
                return self._bad(now_us, sample_us)
        eta = None
        if effectiveness is not None and self.cfg.fault_info == "effectiveness":
            eta = np.asarray(effectiveness, dtype=float)
            if eta.shape != (4,) or not all(map(math.isfinite, eta.tolist())):
                eta = None  # a broken estimate is no information, not a reason to stop
        lbu, ubu = self.ocp.input_bounds(eta, thrust_scale)
        Xref, Uref, Qw = self.ocp.reference(x0, href, ubu)
        if self.observer is not None:
            if landed:
                self.observer.reset()
            if applied_T is not None and np.all(np.isfinite(applied_T)):
                self.observer.override_thrust(np.asarray(applied_T, dtype=float))
            F, tau = self.observer.update(now_us, x0)
            P = self.ocp.params(F, tau, wind_N)
        else:
            P = self.ocp.params(wind_N=wind_N)
        elapsed = 0.0 if self._prev_t_us is None else (now_us - self._prev_t_us) * 1e-6
        t0 = time.perf_counter()
        res = self.solver.solve(x0, Xref, Uref, Qw, lbu, ubu, P, elapsed)
        solve_us = int(1e6 * (time.perf_counter() - t0))
        self._prev_t_us = now_us
        self.last_result = res
        ok = res.status != FAILED and _finite(res.U, res.X)
        late = self.cfg.deadline_us > 0 and solve_us > self.cfg.deadline_us
        if ok and not late:
            # inputs leave here inside their bounds, whatever the solver tolerances did
            kernels.clip_rows(res.U, lbu, ubu)
            self._last, self._last_t_us = res, now_us
            plan = self._plan(now_us, sample_us, res, res.status, solve_time_us=solve_us)
        else:
            self.failed_count += 1
            plan = self._held(now_us, sample_us, STATUS_HELD)
            plan = replace(plan, solve_time_us=solve_us, failed_count=self.failed_count)
        if self.observer is not None:
            self.observer.applied(now_us, x0, plan, P)
        self._last_plan = plan
        return plan

    def _bad(self, now_us: int, sample_us: int) -> NmpcPlan:
        self.bad_input_count += 1
        plan = self._held(now_us, sample_us, STATUS_BAD_INPUT)
        self._last_plan = plan
        return plan
