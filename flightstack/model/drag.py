"""Aerodynamic drag of the M4 from the AERO coefficients: one definition for the plant
(sitl/aero.py), the failure detector's residual and the NMPC's ROM.

- Body drag, quadratic per body axis: F_a = -1/2 rho CdA_a |v_a| v_a, v the air-relative
  velocity in body axes (the areas are symmetric, so FRD or FLU give the same force).
- Rotor drag: against the rotor's in-plane air-relative velocity, proportional to the rotor
  speed omega ~ sqrt(T): F = -c sqrt(T) (v - (v.n) n), n the thrust axis, any frame that v and
  n share; c = rotor_drag_N_per_m_s_at_hover / sqrt(T_hover), so a hovering rotor gives the
  coefficient's N per m/s and a stopped one none.

Every function takes `m`, the maths module: `math` for floats (the plant, the detector) or
`casadi` for symbols (the ROM).
"""
from __future__ import annotations

import math

from flightstack.model.m4 import AERO, AeroCoefficients, M4Model


def rotor_drag_coeff(model: M4Model, coeffs: AeroCoefficients = AERO) -> float:
    """c in F = -c sqrt(T) v_inplane: N per m/s per sqrt(N)."""
    return coeffs.rotor_drag_N_per_m_s_at_hover / math.sqrt(model.hover_thrust_N)


def body_drag(v0, v1, v2, coeffs: AeroCoefficients = AERO, m=math):
    """Body drag (body axes, N) for air-relative velocity (v0, v1, v2) in body axes, m/s."""
    h = 0.5 * coeffs.air_density_kg_m3
    a0, a1, a2 = coeffs.body_cda_m2
    return -h * a0 * m.fabs(v0) * v0, -h * a1 * m.fabs(v1) * v1, -h * a2 * m.fabs(v2) * v2


def rotor_drag(v0, v1, v2, n0, n1, n2, sqrt_T, c_rotor: float):
    """One rotor's drag for air-relative velocity v and unit thrust axis n (same frame), at
    rotor speed sqrt_T = sqrt(thrust in N); pure arithmetic, so floats and symbols alike."""
    d = v0 * n0 + v1 * n1 + v2 * n2
    c = -c_rotor * sqrt_T
    return c * (v0 - d * n0), c * (v1 - d * n1), c * (v2 - d * n2)


def drag_wrench_B(v_B, n_B, r_B, T, com_B, c_rotor: float, coeffs: AeroCoefficients = AERO):
    """(moment about the centre of mass, force), both body axes, of body and rotor drag: body
    drag acts at the base origin, each rotor's at its hub r_B[i]; T[i] is each rotor's thrust
    as believed (negative counts as zero). Floats in, a 6-tuple out (moment, force)."""
    v0, v1, v2 = v_B
    F0, F1, F2 = body_drag(v0, v1, v2, coeffs)
    c0, c1, c2 = com_B
    # Body drag at O: moment (0 - c) x F.
    M0, M1, M2 = -(c1 * F2 - c2 * F1), -(c2 * F0 - c0 * F2), -(c0 * F1 - c1 * F0)
    for i in range(len(T)):
        Ti = T[i]
        if not Ti > 0.0:
            continue
        n = n_B[i]
        f0, f1, f2 = rotor_drag(v0, v1, v2, n[0], n[1], n[2], math.sqrt(Ti), c_rotor)
        r = r_B[i]
        x0, x1, x2 = r[0] - c0, r[1] - c1, r[2] - c2
        M0 += x1 * f2 - x2 * f1
        M1 += x2 * f0 - x0 * f2
        M2 += x0 * f1 - x1 * f0
        F0, F1, F2 = F0 + f0, F1 + f1, F2 + f2
    return M0, M1, M2, F0, F1, F2
