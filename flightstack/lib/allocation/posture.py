"""The posture term: mass properties and the effectiveness B about the centre of mass at
one leg posture, computed once per posture and shared by everything that needs it (the
mixer and the failure detector's effectiveness estimator).

Postures are quantised to 1 mrad (0.06 deg: the centre of mass moves < 0.1 mm, B's entries
< 0.1 %) and the term is computed *at the quantised posture*, so its value depends only on
the posture, never on who asked first: sharing one PostureTerms between modules changes no
result. One PostureTerms serves one vehicle model (and mass model); it keeps one entry,
the posture of this tick.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from flightstack.lib.allocation.mass_properties import MassProperties, _mass_kernel, mass_constants
from flightstack.model.m4 import LEG_FORE, LEG_SIDE, N_ROTORS, SPIN, M4Model, effectiveness_rows, leg_geometry_compiled

QUANTUM_RAD = 1e-3
_SPIN_K = np.asarray(SPIN, dtype=float)
_PER_RAD = 1.0 / QUANTUM_RAD


@dataclass(frozen=True)
class Posture:
    phi: np.ndarray  # the quantised joint angles the term was computed at, rad
    psi: np.ndarray
    mass: MassProperties
    B_c: np.ndarray  # 6x4 effectiveness, moments about the centre of mass
    rotor_r_B: np.ndarray | None = None  # [4, 3] rotor hubs about O (for the drag model)
    rotor_n_B: np.ndarray | None = None  # [4, 3] unit thrust axes


def posture_term(model: M4Model, phi: np.ndarray, psi: np.ndarray) -> tuple[MassProperties, np.ndarray]:
    """(mass properties, B about the centre of mass) at joint angles phi[4], psi[4]: the legs'
    geometry (m4.leg_geometry), the mass sums and B in one compiled call."""
    return _posture_term(model, phi, psi)[:2]


def _posture_term(model: M4Model, phi, psi):
    """posture_term plus the rotor hubs and thrust axes it computed on the way: (mp, B_c, r, n)."""
    c = _constants(model)
    r, nrm = np.empty((N_ROTORS, 3)), np.empty((N_ROTORS, 3))
    com, I_c, B_c = np.empty(3), np.empty((3, 3)), np.empty((6, N_ROTORS))
    n_pts = N_ROTORS * len(c[_POINT_MASSES])
    m_pts, r_pts, dr_pts = np.empty(n_pts), np.empty((n_pts, 3)), np.empty((n_pts, 3))
    leg_of = np.empty(n_pts, dtype=np.int64)
    m_tot = _posture_kernel(np.asarray(phi, dtype=float), np.asarray(psi, dtype=float), *c,
                            com, I_c, m_pts, r_pts, dr_pts, leg_of, B_c, r, nrm)
    return MassProperties(m_tot, com, I_c, m_pts, r_pts, dr_pts, leg_of), B_c, r, nrm


_CONSTANTS: dict[int, tuple] = {}
_POINT_MASSES = 6  # index of mass_constants' point masses in _constants(model)


def _constants(model: M4Model) -> tuple:
    """The posture kernel's per-model constants, derived once per model."""
    hit = _CONSTANTS.get(id(model))
    if hit is None or hit[0] is not model:
        geo = (np.asarray(LEG_FORE, dtype=float), np.asarray(LEG_SIDE, dtype=float), float(model.leg_length_m),
               float(model.hip_x_m), float(model.hip_y_m), _SPIN_K * model.k_moment)
        hit = _CONSTANTS[id(model)] = (model, geo + mass_constants(model))
    return hit[1]


@njit(cache=True)
def _posture_kernel(phi, psi, fore, side, L, hip_x, hip_y, km, pm, ps, axial, body_mass, body_I,
                    com, I_c, m_pts, r_pts, dr_pts, leg_of, B_c, r, nrm):
    n_rot = phi.shape[0]
    hip, d, dd = np.empty((n_rot, 3)), np.empty((n_rot, 3)), np.empty((n_rot, 3))
    for i in range(n_rot):
        gr, gn, gd, gdd, gh = leg_geometry_compiled(fore[i], side[i], L, hip_x, hip_y, math.sin(phi[i]),
                                                    math.cos(phi[i]), math.sin(psi[i]), math.cos(psi[i]))
        for a in range(3):
            r[i, a], nrm[i, a], d[i, a], dd[i, a], hip[i, a] = gr[a], gn[a], gd[a], gdd[a], gh[a]
    m_tot = _mass_kernel(hip, d, dd, nrm, pm, ps, axial, body_mass, body_I, com, I_c, m_pts, r_pts, dr_pts, leg_of)
    effectiveness_rows(r, nrm, km, B_c)
    # Moments about the centre of mass: tau_c = tau_O - c x F (effectiveness.shift_moments).
    for i in range(n_rot):
        fx, fy, fz = B_c[3, i], B_c[4, i], B_c[5, i]
        B_c[0, i] -= com[1] * fz - com[2] * fy
        B_c[1, i] -= com[2] * fx - com[0] * fz
        B_c[2, i] -= com[0] * fy - com[1] * fx
    return m_tot


def effectiveness_batch(model: M4Model, q: np.ndarray, h: float) -> np.ndarray:
    """B about the centre of mass at joint angles q = [phi; psi] (8) and at q + h e_k for each
    k: [9, 6, 4], row 0 the base posture (the envelope search's forward differences, in one
    compiled call; the same sums as posture_term, so the same values)."""
    out = np.empty((9, 6, N_ROTORS))
    _batch_kernel(np.ascontiguousarray(q, dtype=float), float(h), *_constants(model), out)
    return out


@njit(cache=True)
def _batch_kernel(q, h, fore, side, L, hip_x, hip_y, km, pm, ps, axial, body_mass, body_I, out):
    n_rot = out.shape[2]
    n_pts = n_rot * pm.shape[0]
    r, nrm = np.empty((n_rot, 3)), np.empty((n_rot, 3))
    com, I_c = np.empty(3), np.empty((3, 3))
    m_pts, r_pts, dr_pts = np.empty(n_pts), np.empty((n_pts, 3)), np.empty((n_pts, 3))
    leg_of = np.empty(n_pts, dtype=np.int64)
    for k in range(out.shape[0]):
        qk = q.copy()
        if k > 0:
            qk[k - 1] += h
        _posture_kernel(qk[:n_rot], qk[n_rot:], fore, side, L, hip_x, hip_y, km, pm, ps, axial, body_mass, body_I,
                        com, I_c, m_pts, r_pts, dr_pts, leg_of, out[k], r, nrm)


class PostureTerms:
    def __init__(self, model: M4Model):
        self.model = model
        self._key: tuple | None = None
        self._term: Posture | None = None
        self._phi_in = self._psi_in = None  # the arrays of the last call
        self.computed = 0  # how many postures were computed (tests, bench)

    def at(self, phi, psi) -> Posture:
        """The term at joint angles phi[4], psi[4] (rad), quantised to QUANTUM_RAD."""
        if phi is self._phi_in and psi is self._psi_in:
            # The same arrays as the last call (the detector and the mixer read one
            # VehicleState each tick; topics are never written after publication).
            return self._term
        self._phi_in, self._psi_in = phi, psi
        steps = np.rint(np.concatenate((np.asarray(phi, dtype=float), np.asarray(psi, dtype=float))) * _PER_RAD)
        key = steps.tobytes()
        if key != self._key:
            q = steps * QUANTUM_RAD
            phi_q, psi_q = q[:4], q[4:]
            mp, B_c, r, n = _posture_term(self.model, phi_q, psi_q)
            self._term = Posture(phi_q, psi_q, mp, B_c, r, n)
            self._key = key
            self.computed += 1
        return self._term
