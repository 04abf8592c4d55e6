"""Effectiveness matrices for the allocator, from the one M4 model.

m4.effectiveness_matrix gives B_O: moments about the base origin O. The rate loop and the
NMPC's ROM reason about rotation about the centre of mass c (w_dot = I_c^-1 (tau_O - c x F)),
so the allocator works with

    B_c = [ B_tau - [c]x B_F ;  B_F ]

which has the same force rows and moments about c.
"""
from __future__ import annotations

import numpy as np

from flightstack.model.m4 import M4Model, effectiveness_matrix


def skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def shift_moments(B_O: np.ndarray, c_B: np.ndarray) -> np.ndarray:
    """Re-express a 6xN wrench map's moments about point c instead of O."""
    B = B_O.copy()
    B[0:3] -= skew(c_B) @ B_O[3:6]
    return B


def effectiveness_about(model: M4Model, phi: np.ndarray, psi: np.ndarray, c_B: np.ndarray) -> np.ndarray:
    """B (6x4) per newton of delivered thrust, moments about c_B (body frame)."""
    return shift_moments(effectiveness_matrix(model, phi, psi), c_B)
