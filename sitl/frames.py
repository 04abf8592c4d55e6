"""The one place where pybullet's frames meet ours.

pybullet world: x north, y west, z up ("NWU"); robot links are FLU (x forward, y left, z up).
Ours: world NED, body FRD. Both sides differ by the same 180 deg rotation about x,
F = diag(1, -1, -1):   x_N = x_W, y_N = -y_W, z_N = -z_W   and   v_B(FRD) = F v_B(FLU).

So R_NB = F R_WB F, i.e. for quaternions q_NB = q_F q_WB q_F^-1 with q_F = (0, 1, 0, 0),
which in components is (w, x, y, z) -> (w, x, -y, -z). The plain-float helpers (`*_t`) exist
for the plant's per-step path; the numpy ones for everything else.
"""
from __future__ import annotations

import numpy as np

from flightstack.lib.rotation import quat_multiply, quat_wxyz_to_xyzw, quat_xyzw_to_wxyz

_Q_F = np.array([0.0, 1.0, 0.0, 0.0])
_Q_F_INV = np.array([0.0, -1.0, 0.0, 0.0])


def vec_w_to_n(v) -> np.ndarray:
    """World (NWU) vector/point -> NED. Also FLU -> FRD for body vectors (same flip)."""
    return np.array([v[0], -v[1], -v[2]], dtype=float)


def vec_w_to_n_list(v) -> list[float]:
    return [v[0], -v[1], -v[2]]


vec_n_to_w = vec_w_to_n  # the flip is its own inverse
vec_flu_to_frd = vec_w_to_n
vec_frd_to_flu = vec_w_to_n


def quat_wb_xyzw_to_nb(q_xyzw) -> np.ndarray:
    """pybullet base orientation (x, y, z, w), body FLU -> world NWU, as q_NB (w first)."""
    q = quat_xyzw_to_wxyz(q_xyzw)  # = q_F q q_F^-1 written out (per-step path)
    q[2] = -q[2]
    q[3] = -q[3]
    return q


def quat_nb_to_wb_xyzw(q_NB) -> tuple[float, float, float, float]:
    """q_NB (w first) -> pybullet orientation (x, y, z, w) of the FLU body in the NWU world."""
    q = np.asarray(q_NB, dtype=float)
    q = q / np.linalg.norm(q)
    return quat_wxyz_to_xyzw(quat_multiply(quat_multiply(_Q_F_INV, q), _Q_F))


def z_axis_xyzw(q) -> tuple[float, float, float]:
    """Third column of the rotation matrix of a pybullet (x, y, z, w) quaternion, as floats."""
    x, y, z, w = q
    return (2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y))


def rotate_t_xyzw(q, v) -> tuple[float, float, float]:
    """R(q) v for a pybullet (x, y, z, w) quaternion and a 3-tuple, as floats."""
    x, y, z, w = q
    vx, vy, vz = v
    # v' = v + 2 w (u x v) + 2 u x (u x v), u = (x, y, z)
    cx, cy, cz = y * vz - z * vy, z * vx - x * vz, x * vy - y * vx
    return (vx + 2.0 * (w * cx + y * cz - z * cy),
            vy + 2.0 * (w * cy + z * cx - x * cz),
            vz + 2.0 * (w * cz + x * cy - y * cx))


def rotate_inv_t_xyzw(q, v) -> tuple[float, float, float]:
    """R(q)^T v."""
    x, y, z, w = q
    return rotate_t_xyzw((-x, -y, -z, w), v)


def base_state_w_to_n(pos, q_xyzw, v, w) -> list[float]:
    """pybullet base pose and world-frame velocities -> floats
    [p_N (3), v_N (3), q_NB (4, w first), w_B FRD (3)] for the plant's per-step path."""
    qx, qy, qz, qw = q_xyzw
    wx, wy, wz = rotate_inv_t_xyzw(q_xyzw, w)  # body FLU
    return [pos[0], -pos[1], -pos[2], v[0], -v[1], -v[2], qw, qx, -qy, -qz, wx, -wy, -wz]
