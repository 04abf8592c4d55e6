"""What the 3-D view draws of the M4, as plain arrays: legs, rotor discs, thrust arrows.

All geometry comes from the one M4 model (`flightstack.model.m4`): hip positions and the
rotor position/axis for given joint angles. This module only turns them into the shapes a
viewer draws (line strips, oriented discs, arrows, colours), vectorised over a batch of
samples so a recorder can send whole columns at once.
"""
from __future__ import annotations

import numpy as np

from flightstack.model.m4 import N_ROTORS, M4Model, rotor_geometry

# Arrow length per newton of thrust: hover (~15 N) draws about the leg length.
THRUST_ARROW_M_PER_N = 0.015

# Estimated effectiveness 0 -> red, 0.5 -> amber, 1 -> green.
_RAMP_X = np.array([0.0, 0.5, 1.0])
_RAMP_RGB = np.array([[220, 40, 40], [240, 170, 30], [40, 190, 80]], dtype=float)


def hips_B(model: M4Model) -> np.ndarray:
    """Hip positions [4, 3] in the body frame (FRD, m)."""
    return np.array([model.hip_position_B(i) for i in range(N_ROTORS)])


def rotors_B(model: M4Model, phi: np.ndarray, psi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotor centres and thrust axes for a batch: phi, psi [n, 4] -> r_B, n_B [n, 4, 3].

    The model's own rotor_geometry, which broadcasts over a leading axis of samples."""
    phi = np.atleast_2d(np.asarray(phi, dtype=float))
    psi = np.atleast_2d(np.asarray(psi, dtype=float))
    g = rotor_geometry(model, phi, psi)
    return np.stack(np.broadcast_arrays(*g.r), axis=-1), np.stack(np.broadcast_arrays(*g.n), axis=-1)


def leg_strips(model: M4Model, r_B: np.ndarray) -> np.ndarray:
    """Hip-to-rotor segments [n, 4, 2, 3] for rotor centres r_B [n, 4, 3]."""
    hips = np.broadcast_to(hips_B(model), r_B.shape)
    return np.stack([hips, r_B], axis=-2)


def disc_quaternions_xyzw(n_B: np.ndarray) -> np.ndarray:
    """Rotation taking a disc's local +z onto the rotor's up axis (-n_B), as xyzw [..., 4].

    The half-way quaternion (z x a, 1 + z . a), normalised: exact, and never singular here
    because the axes stay within 90 deg of body up."""
    a = -np.asarray(n_B, dtype=float)
    q = np.concatenate([-a[..., 1:2], a[..., 0:1], np.zeros_like(a[..., :1]), 1.0 + a[..., 2:3]], axis=-1)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def thrust_vectors(n_B: np.ndarray, T_N: np.ndarray) -> np.ndarray:
    """Arrows along each rotor's thrust axis, THRUST_ARROW_M_PER_N long per newton [n, 4, 3]."""
    T = np.clip(np.nan_to_num(np.asarray(T_N, dtype=float)), 0.0, None)
    return n_B * (T[..., None] * THRUST_ARROW_M_PER_N)


def effectiveness_colors(eff: np.ndarray) -> np.ndarray:
    """RGB uint8 [..., 3] for estimated effectiveness in [0, 1] (clipped; NaN counts as 0)."""
    e = np.clip(np.nan_to_num(np.asarray(eff, dtype=float)), 0.0, 1.0)
    rgb = np.stack([np.interp(e, _RAMP_X, _RAMP_RGB[:, c]) for c in range(3)], axis=-1)
    return rgb.round().astype(np.uint8)

