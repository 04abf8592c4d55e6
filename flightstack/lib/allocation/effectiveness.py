"""Effectiveness matrices for the allocator, from the one M4 model.

m4.effectiveness_matrix gives B_O: moments about the base origin O. The rate loop and the
NMPC's ROM reason about rotation about the centre of mass c (w_dot = I_c^-1 (tau_O - c x F)),
so the allocator works with

    B_c = [ B_tau - [c]x B_F ;  B_F ]

which has the same force rows and moments about c.
"""
from __future__ import annotations

import numpy as np

from flightstack.lib.rotation import skew
from flightstack.model.m4 import M4Model, effectiveness_matrix


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors or [N, 3] rows (broadcasting); np.cross costs ~20 us per call."""
    if a.ndim == 1 and b.ndim == 1:
        a0, a1, a2 = a.tolist()
        b0, b1, b2 = b.tolist()
        return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def shift_moments(B_O: np.ndarray, c_B: np.ndarray) -> np.ndarray:
    """Re-express a 6xN wrench map's moments about point c instead of O."""
    B = B_O.copy()
    B[0:3] -= skew(c_B) @ B_O[3:6]
    return B


def effectiveness_about(model: M4Model, phi: np.ndarray, psi: np.ndarray, c_B: np.ndarray) -> np.ndarray:
    """B (6x4) per newton of delivered thrust, moments about c_B (body frame)."""
    return shift_moments(effectiveness_matrix(model, phi, psi), c_B)
