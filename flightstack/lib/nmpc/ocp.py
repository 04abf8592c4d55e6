"""The optimal control problem both solvers share: weights, bounds, references, grid.

Cost   sum_k |x_k - xref_k|^2_Q + |u_k - uref_k|^2_R  (terminal Q scaled), halved.
Bounds thrust in [0, T_max * eta_i] (the delivered thrust; eta from the fault information),
       joint accelerations in [-a_max, a_max]                                  (hard)
       roll/pitch in [-tilt_max, tilt_max], joint angles in [min, max], body rates in
       [-rate_max, rate_max] when configured, and in sagittal-only
       mode phi_front + phi_rear <= pair_max per side                          (soft)
The soft constraints carry a quadratic slack penalty so the QP is never infeasible.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flightstack.lib.nmpc import kernels
from flightstack.lib.nmpc.config import NmpcConfig
from flightstack.model.m4 import LEG_SIDE, N_ROTORS, M4Model
from flightstack.model.rom import N_PARAM, Rom


@dataclass
class HorizonReference:
    """Reference sampled on the NMPC grid (k = 0..N): position, velocity, yaw (NaN = free)."""

    p_N: np.ndarray  # [N+1, 3]
    v_N: np.ndarray  # [N+1, 3]
    yaw: np.ndarray  # [N+1]

    @classmethod
    def hold(cls, p_N, yaw: float, n: int) -> "HorizonReference":
        p = np.tile(np.asarray(p_N, dtype=float), (n, 1))
        return cls(p, np.zeros((n, 3)), np.full(n, float(yaw)))

    def is_finite(self) -> bool:
        """Position and velocity finite, yaw never infinite (NaN: free)."""
        try:
            return kernels.horizon_finite(self.p_N, self.v_N, self.yaw)  # one compiled pass
        except TypeError:  # arrays of another layout
            return bool(np.all(np.isfinite(self.p_N)) and np.all(np.isfinite(self.v_N))
                        and not np.any(np.isinf(self.yaw)))


class Ocp:
    def __init__(self, model: M4Model, config: NmpcConfig):
        self.model, self.cfg = model, config
        self.rom = Rom(model, config.articulation, drag=config.rom_drag)
        rom, L, lim = self.rom, self.rom.L, config.limits
        self.L = L
        self.nx, self.nu, self.np, self.N = rom.nx, rom.nu, N_PARAM, config.N
        self.dts = np.full(config.N, config.dt_s)
        self.t_nodes = np.concatenate([[0.0], np.cumsum(self.dts)])
        self.hover_N = rom.mass_kg * model.g / N_ROTORS

        # soft state constraints: roll, pitch, joint angles (+ body rates, sagittal pairs)
        idx = [L.eul.start, L.eul.start + 1] + list(range(L.phi.start, L.phi.stop))
        lo = [-lim.tilt_max_rad] * 2 + [lim.joint_min_rad] * 4
        hi = [lim.tilt_max_rad] * 2 + [lim.joint_max_rad] * 4
        if L.full:
            idx += list(range(L.psi.start, L.psi.stop))
            lo += [lim.joint_min_rad] * 4
            hi += [lim.joint_max_rad] * 4
        if config.rate_max_rad_s > 0.0:  # each body-rate axis; yaw only where yaw is held
            axes = list(range(L.w.start, L.w.stop - (1 if config.yaw_free else 0)))
            idx += axes
            lo += [-config.rate_max_rad_s] * len(axes)
            hi += [config.rate_max_rad_s] * len(axes)
        self.idxbx = np.array(idx, dtype=np.int32)
        rows = []
        if not L.full:
            for side in (-1, +1):  # each side has one front and one rear leg
                legs = [i for i in range(N_ROTORS) if LEG_SIDE[i] == side]
                row = np.zeros(self.nx)
                for i in legs:
                    row[L.phi.start + i] = 1.0
                rows.append(row)
                lo.append(-1.0)  # never binding: joint angles are >= 0
                hi.append(lim.sagittal_pair_max_rad)
        self.C = np.array(rows) if rows else None
        self.nc = len(lo)
        self.lc = np.array(lo, dtype=float)
        self.uc = np.array(hi, dtype=float)
        # The soft-constrained combinations of the state: the bounded entries, then C's rows.
        sel = np.zeros((self.nc, self.nx))
        sel[np.arange(len(idx)), self.idxbx] = 1.0
        if self.C is not None:
            sel[len(idx):] = self.C
        self.selection = sel
        self.Zc = np.full(self.nc, config.soft_weight)

        w, s = config.weights, config.weights_scale
        Q = np.zeros(self.nx)
        Q[L.p] = [w.pos_xy, w.pos_xy, w.pos_z]
        Q[L.eul] = [w.roll_pitch, w.roll_pitch, 0.0 if config.yaw_free else w.yaw]
        Q[L.phi] = w.joint_angle
        Q[L.v] = [w.vel_xy, w.vel_xy, w.vel_z]
        Q[L.w] = [w.rate_roll_pitch, w.rate_roll_pitch, 0.0 if config.yaw_free else w.rate_yaw]
        Q[L.phid] = w.joint_rate
        if L.full:
            Q[L.psi] = w.joint_angle
            Q[L.psid] = w.joint_rate
        R = np.zeros(self.nu)
        R[L.T] = w.thrust
        R[L.phi_acc] = w.joint_acc
        if L.full:
            R[L.psi_acc] = w.joint_acc
        self.Q, self.R = s * Q, s * R
        self.Qw = np.tile(self.Q, (self.N + 1, 1))
        self.Qw[-1] *= w.terminal_scale
        self.Rw = np.tile(self.R, (self.N, 1))
        self.yaw_index = L.eul.start + 2
        self._bounds_cache = None
        self._uref_cache = None
        self._xref0 = np.zeros((self.N + 1, self.nx))
        self._xref0[:, L.phi] = config.posture_ref_rad
        if L.full:
            self._xref0[:, L.psi] = config.posture_ref_rad

    # ---- per-tick data -------------------------------------------------------------------
    def input_bounds(self, eta=None, thrust_scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """(lbu, ubu), read-only; the last answer is reused while eta and thrust_scale (each
        rotor's reachable share of its rated thrust: the battery) repeat (per-tick cost)."""
        scale = float(thrust_scale) if 0.0 < thrust_scale <= 1.0 else 1.0
        key = (None if eta is None else np.asarray(eta, dtype=float).tobytes(), scale)
        if self._bounds_cache is None or self._bounds_cache[0] != key:
            lb, ub = self._input_bounds(eta, scale)
            lb.flags.writeable = ub.flags.writeable = False
            self._bounds_cache = (key, lb, ub)
        return self._bounds_cache[1], self._bounds_cache[2]

    def _input_bounds(self, eta, scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        cfg, L, lim = self.cfg, self.L, self.cfg.limits
        lb, ub = np.zeros(self.nu), np.zeros(self.nu)
        t_max = lim.thrust_max_N * scale
        tmax = np.full(N_ROTORS, t_max)
        if eta is not None and cfg.fault_info == "effectiveness":
            e = np.clip(np.asarray(eta, dtype=float), 0.0, 1.0)
            tmax = np.where(e < cfg.dead_rotor_eta, 0.0, t_max * e)
        lb[L.T], ub[L.T] = lim.thrust_min_N, np.maximum(tmax, lim.thrust_min_N)
        a = lim.joint_acc_max_rad_s2
        lb[L.phi_acc], ub[L.phi_acc] = -a, a
        if L.full:
            lb[L.psi_acc], ub[L.psi_acc] = -a, a
        return lb, ub

    def params(self, dist_F_N=None, dist_tau_B=None, wind_N=None) -> np.ndarray:
        """ROM parameters: thrust effectiveness 1 (the plan is delivered thrust), disturbance,
        the horizontal wind its drag acts in (north, east)."""
        p = np.zeros(self.np)
        p[0:4] = 1.0
        if dist_F_N is not None:
            p[4:7] = dist_F_N
        if dist_tau_B is not None:
            p[7:10] = dist_tau_B
        if wind_N is not None:
            p[10:12] = wind_N
        return p

    def reference(self, x0: np.ndarray, href: HorizonReference, ubu: np.ndarray):
        """(Xref [N+1, nx], Uref [N, nu], Qw [N+1, nx]) for this tick."""
        L = self.L
        X = self._xref0.copy()  # joint angles at the posture reference
        Qw = self.Qw
        yaw0 = x0[self.yaw_index]
        if not self._fill_held(X, href, yaw0):
            X[:, L.p], X[:, L.v] = href.p_N, href.v_N
            yaw = href.yaw
            free = ~np.isfinite(yaw)
            # unwrap each reference yaw to within pi of the current yaw (no 2 pi detours)
            if free.any():
                X[:, self.yaw_index] = np.where(free, yaw0, yaw0 + np.mod(np.nan_to_num(yaw) - yaw0 + np.pi,
                                                                            2 * np.pi) - np.pi)
                if Qw[0, self.yaw_index] != 0.0:
                    Qw = Qw.copy()
                    Qw[free, self.yaw_index] = 0.0
            else:
                X[:, self.yaw_index] = yaw0 + np.mod(yaw - yaw0 + np.pi, 2 * np.pi) - np.pi
        live = ubu[L.T] > 0.0
        key = live.tobytes()
        if self._uref_cache is None or self._uref_cache[0] != key:  # read-only, reused
            U = np.zeros((self.N, self.nu))
            share = self.hover_N * N_ROTORS / max(int(live.sum()), 1)
            U[:, L.T] = np.where(live, share, 0.0)
            U.flags.writeable = False
            self._uref_cache = (key, U)
        return X, self._uref_cache[1], Qw

    def _fill_held(self, X: np.ndarray, href: HorizonReference, yaw0: float) -> bool:
        """The usual tick of reference(), every yaw held, in one compiled call (the numpy
        path's numbers); False leaves it to the numpy path: free yaw, another layout or shape."""
        try:
            return kernels.fill_xref(X, href.p_N, href.v_N, href.yaw, yaw0, self.L.p.start, self.L.v.start,
                                     self.yaw_index)
        except (TypeError, ValueError):
            return False

    def hover_inputs(self) -> np.ndarray:
        u = np.zeros(self.nu)
        u[self.L.T] = self.hover_N
        return u
