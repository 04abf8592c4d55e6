"""Disturbance (integral) state for the NMPC: a force and a moment that explain the ROM's
one-tick prediction error, fed back into the model as parameters (offset-free MPC).

After each tick the applied inputs are remembered; at the next tick the ROM predicts the
state reached and the velocity / body-rate residuals, divided by the tick, become an
acceleration error that is integrated (gain `gain` per tick) into F_dist (world, N) and
tau_dist (body, N m). A lost rotor shows up within a tick or two as a large moment."""
from __future__ import annotations

import numpy as np

from flightstack.lib.nmpc import codegen
from flightstack.lib.nmpc.ocp import Ocp


class DisturbanceObserver:
    def __init__(self, ocp: Ocp, gain: float = 0.2, cc: str | None = None):
        self.ocp = ocp
        self.gain = float(gain)
        rom = ocp.rom
        self._rk4, self.compiled = codegen.compiled_function(rom.rk4(2), f"{rom.fingerprint()}:dist", cc=cc)
        m = rom.mass_kg
        self._mass = m
        self._inertia = self._nominal_inertia()
        self._Fmax = 2.0 * m * ocp.model.g
        self._taumax = 20.0
        self.reset()

    def _nominal_inertia(self) -> np.ndarray:
        """Diagonal of the composite inertia at hover posture, from the ROM's response to a
        unit moment (one numerical evaluation, no second model)."""
        rom = self.ocp.rom
        x = np.zeros(rom.nx)
        u = rom.hover_input()
        I = np.zeros(3)
        for a in range(3):
            p = np.zeros(self.ocp.np)
            p[0:4] = 1.0
            p[7 + a] = 1.0
            base = np.zeros(self.ocp.np)
            base[0:4] = 1.0
            wd1 = np.asarray(rom.f(x, u, p)).ravel()[rom.L.w]
            wd0 = np.asarray(rom.f(x, u, base)).ravel()[rom.L.w]
            I[a] = 1.0 / max(wd1[a] - wd0[a], 1e-9)
        return I

    def reset(self) -> None:
        self.F = np.zeros(3)
        self.tau = np.zeros(3)
        self._prev = None

    def update(self, now_us: int, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self._prev is not None:
            t_prev, x_prev, u_prev, P_prev = self._prev
            tau = (now_us - t_prev) * 1e-6
            if 0.0 < tau < 0.1:
                L = self.ocp.L
                x_pred = np.asarray(self._rk4(x_prev, u_prev, P_prev, tau)).ravel()
                a_res = (x[L.v] - x_pred[L.v]) / tau
                wd_res = (x[L.w] - x_pred[L.w]) / tau
                if np.all(np.isfinite(a_res)) and np.all(np.isfinite(wd_res)):
                    self.F = np.clip(self.F + self.gain * self._mass * a_res, -self._Fmax, self._Fmax)
                    self.tau = np.clip(self.tau + self.gain * self._inertia * wd_res,
                                       -self._taumax, self._taumax)
        return self.F.copy(), self.tau.copy()

    def override_thrust(self, T: np.ndarray) -> None:
        """Replace the remembered thrust by what was really commanded (e.g. by the mixer)."""
        if self._prev is not None:
            t_prev, x_prev, u_prev, P_prev = self._prev
            u = u_prev.copy()
            u[self.ocp.L.T] = T
            self._prev = (t_prev, x_prev, u, P_prev)

    def applied(self, now_us: int, x: np.ndarray, plan, P: np.ndarray) -> None:
        L = self.ocp.L
        u = np.zeros(self.ocp.nu)
        u[L.T] = plan.T  # delivered thrust
        u[L.phi_acc] = plan.phi_acc
        if L.full:
            u[L.psi_acc] = plan.psi_acc
        self._prev = (now_us, x.copy(), u, P.copy())
