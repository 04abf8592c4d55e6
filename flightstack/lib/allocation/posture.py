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

from dataclasses import dataclass

import numpy as np

from flightstack.lib.allocation.effectiveness import shift_moments
from flightstack.lib.allocation.mass_properties import MassProperties, mass_properties
from flightstack.model.m4 import M4Model, effectiveness_matrix

QUANTUM_RAD = 1e-3
_PER_RAD = 1.0 / QUANTUM_RAD


@dataclass(frozen=True)
class Posture:
    phi: np.ndarray  # the quantised joint angles the term was computed at, rad
    psi: np.ndarray
    mass: MassProperties
    B_c: np.ndarray  # 6x4 effectiveness, moments about the centre of mass


class PostureTerms:
    def __init__(self, model: M4Model, mass_model: str = "plant"):
        self.model = model
        self.mass_model = mass_model
        self._key: tuple | None = None
        self._term: Posture | None = None
        self.computed = 0  # how many postures were computed (tests, bench)

    def at(self, phi, psi) -> Posture:
        """The term at joint angles phi[4], psi[4] (rad), quantised to QUANTUM_RAD."""
        k = _PER_RAD
        key = tuple(round(x * k) for x in np.asarray(phi, dtype=float).tolist()) + \
            tuple(round(x * k) for x in np.asarray(psi, dtype=float).tolist())
        if key != self._key:
            q = np.array(key, dtype=float) * QUANTUM_RAD
            phi_q, psi_q = q[:4], q[4:]
            mp = mass_properties(self.model, phi_q, psi_q, self.mass_model)
            B_c = shift_moments(effectiveness_matrix(self.model, phi_q, psi_q), mp.com_B)
            self._term = Posture(phi_q, psi_q, mp, B_c)
            self._key = key
            self.computed += 1
        return self._term
