"""What the vehicle can still lift: the best static hover for a set of rotor effectivenesses.

Searches posture (8 joint angles), body roll and pitch, and the four thrusts for the largest
thrust ratio lam such that the rotors hold the body still with no torque about the centre of
mass (yaw included) while their force points straight up with magnitude lam * weight:

    maximise lam   s.t.   B_c(phi, psi) t = [0; 0; 0; lam W R(roll, pitch)' e_up]
                          0 <= t_i <= eta_i T_max,  joint limits,  sagittal pairs <= limit,
                          |roll|, |pitch| <= tilt_max

lam - 1 is the thrust margin: what is left for climbing, accelerating and disturbances.
An M4 that loses one rotor at 30 N keeps about 5 % (the other diagonal carries it at ~29.5 N);
two diagonal rotors leave ~1 % at 30 N and ~68 % at 50 N; with two adjacent rotors lost no
static hover holds yaw (lam = 0: it must spin). SLSQP from a few starts; pure numpy/scipy,
computed once per change of the effectiveness, never per tick.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from flightstack.lib.allocation.posture import effectiveness_batch, posture_term
from flightstack.model.m4 import LEG_SIDE, N_ROTORS, M4Model


@dataclass(frozen=True)
class StaticHover:
    thrust_ratio: float  # lam: reachable upward force / weight with every torque balanced (0: none)
    T_N: np.ndarray  # thrusts of that hover at lam = 1 (None-like zeros when infeasible)
    phi: np.ndarray
    psi: np.ndarray
    roll_rad: float
    pitch_rad: float


def _up_B(roll: float, pitch: float) -> np.ndarray:
    """World up (-z_N) in body FRD coordinates for a ZYX attitude with zero yaw."""
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    return -np.array([-sp, sr * cp, cr * cp])


def _wrench(model: M4Model, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    phi, psi, att, t = x[0:4], x[4:8], x[8:10], x[10:14]
    _, B_c = posture_term(model, phi, psi)
    return B_c @ t, _up_B(att[0], att[1])


_H_JOINT = 1e-7  # rad: forward-difference step of B_c in each joint angle


def _balance(model: M4Model, W: float, x: np.ndarray) -> np.ndarray:
    """The equality constraint: torques / W = 0 and force / W = lam * up (6)."""
    w, up = _wrench(model, x[:14])
    return np.concatenate([w[0:3] / W, w[3:6] / W - x[14] * up])


def _balance_jac(model: M4Model, W: float, x: np.ndarray) -> np.ndarray:
    """d balance / dx (6 x 15): exact in thrusts, attitude and lam; B_c's dependence on the
    joint angles by forward differences (one posture term per angle, where generic finite
    differences would evaluate the whole constraint per variable)."""
    (roll, pitch), t, lam = x[8:10], x[10:14], x[14]
    Bs = effectiveness_batch(model, x[0:8], _H_JOINT)  # B and the 8 perturbed ones, one call
    B = Bs[0]
    J = np.zeros((6, 15))
    J[:, 10:14] = B / W
    Bt = B @ t
    for k in range(8):
        J[:, k] = (Bs[k + 1] @ t - Bt) / (_H_JOINT * W)
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    J[3:6, 8] = -lam * np.array([0.0, -cr * cp, sr * cp])  # d up / d roll
    J[3:6, 9] = -lam * np.array([cp, sr * sp, cr * sp])  # d up / d pitch
    J[3:6, 14] = -_up_B(roll, pitch)
    return J


def best_hover(model: M4Model, eta, tilt_max_rad: float = math.radians(10.0), full: bool = True) -> StaticHover:
    """The static hover with the largest thrust ratio for effectivenesses eta (0..1 each)."""
    eta = np.clip(np.nan_to_num(np.asarray(eta, dtype=float), nan=0.0), 0.0, 1.0)
    lim = model.limits
    W = model.mass_kg * model.g
    t_max = eta * lim.thrust_max_N
    j_hi = lim.joint_max_rad
    bounds = ([(lim.joint_min_rad, j_hi)] * 4 + [(lim.joint_min_rad, j_hi if full else lim.joint_min_rad)] * 4
              + [(-tilt_max_rad, tilt_max_rad)] * 2 + [(0.0, float(tm)) for tm in t_max] + [(0.0, 5.0)])

    def eq(x):
        return _balance(model, W, x)

    pairs = [[i for i in range(N_ROTORS) if LEG_SIDE[i] == s] for s in (-1, +1)]
    pair_rows = [-np.isin(np.arange(15), p).astype(float) for p in pairs]  # linear: constant jacobian
    cons = [{"type": "eq", "fun": eq, "jac": lambda x: _balance_jac(model, W, x)}] + [
        {"type": "ineq", "fun": (lambda x, p=p: lim.sagittal_pair_max_rad - x[p[0]] - x[p[1]]),
         "jac": (lambda x, row=row: row)} for p, row in zip(pairs, pair_rows)]
    e_lam = np.zeros(15)
    e_lam[14] = -1.0
    best = None
    starts = [np.full(4, 0.3), np.full(4, 0.8), np.array([0.2, 0.9, 0.9, 0.2]), np.array([0.9, 0.2, 0.2, 0.9])]
    for phi0 in starts:
        psi0 = np.full(4, 0.2 if full else 0.0)
        x0 = np.concatenate([phi0, psi0, [0.0, 0.0], 0.9 * t_max, [0.5]])
        r = minimize(lambda x: -x[14], x0, jac=lambda x: e_lam, method="SLSQP", bounds=bounds, constraints=cons,
                     options={"maxiter": 200, "ftol": 1e-9})
        if r.success and np.abs(eq(r.x)).max() < 1e-5 and (best is None or r.x[14] > best[14]):
            best = r.x
    if best is None or best[14] < 1e-3:
        z = np.zeros(4)
        return StaticHover(0.0, z, z, z, 0.0, 0.0)
    lam = float(best[14])
    return StaticHover(lam, best[10:14] / lam, best[0:4], best[4:8], float(best[8]), float(best[9]))
