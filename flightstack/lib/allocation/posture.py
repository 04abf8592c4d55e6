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

from flightstack.lib.allocation.effectiveness import shift_moments
from flightstack.lib.allocation.mass_properties import MassProperties, mass_properties_rows
from flightstack.model.m4 import SPIN, M4Model, effectiveness_rows, rotor_geometry

QUANTUM_RAD = 1e-3
_SPIN_K = np.asarray(SPIN, dtype=float)
_PER_RAD = 1.0 / QUANTUM_RAD


@dataclass(frozen=True)
class Posture:
    phi: np.ndarray  # the quantised joint angles the term was computed at, rad
    psi: np.ndarray
    mass: MassProperties
    B_c: np.ndarray  # 6x4 effectiveness, moments about the centre of mass


def posture_term(model: M4Model, phi: np.ndarray, psi: np.ndarray) -> tuple[MassProperties, np.ndarray]:
    """(mass properties, B about the centre of mass) at joint angles phi[4], psi[4], from one
    evaluation of the legs' geometry (per rotor in floats: numpy's per-call cost on 4-vectors
    would dominate at 250 Hz)."""
    phi_l, psi_l = np.asarray(phi, dtype=float).tolist(), np.asarray(psi, dtype=float).tolist()
    gs = [rotor_geometry(model, phi_l[i], psi_l[i], i=i, m=math) for i in range(len(phi_l))]
    rows = np.array([(*g.hip, *g.d, *g.dd_dphi, *g.n, *g.r) for g in gs])
    hip, d, dd, n, r = (np.ascontiguousarray(rows[:, k:k + 3]) for k in range(0, 15, 3))
    mp = mass_properties_rows(model, hip, d, dd, n)
    B = np.empty((6, len(gs)))
    effectiveness_rows(r, n, _SPIN_K * model.k_moment, B)
    return mp, shift_moments(B, mp.com_B)


class PostureTerms:
    def __init__(self, model: M4Model):
        self.model = model
        self._key: tuple | None = None
        self._term: Posture | None = None
        self.computed = 0  # how many postures were computed (tests, bench)

    def at(self, phi, psi) -> Posture:
        """The term at joint angles phi[4], psi[4] (rad), quantised to QUANTUM_RAD."""
        steps = np.rint(np.concatenate((np.asarray(phi, dtype=float), np.asarray(psi, dtype=float))) * _PER_RAD)
        key = steps.tobytes()
        if key != self._key:
            q = steps * QUANTUM_RAD
            phi_q, psi_q = q[:4], q[4:]
            mp, B_c = posture_term(self.model, phi_q, psi_q)
            self._term = Posture(phi_q, psi_q, mp, B_c)
            self._key = key
            self.computed += 1
        return self._term
