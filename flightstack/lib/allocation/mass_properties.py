"""Posture-dependent mass properties of the M4 in numpy (the allocator's and FDI's view).

Same mass split as the NMPC's ROM (flightstack/model/rom.py, mass_model "plant"): per leg the
link mass half-way along the leg and the rotor mass at its end, with the rod and disc
inertias the URDF gives them; "lumped" puts leg_mass_kg at the leg end (m4.com_B's view).
Everything is in the body frame (FRD) about the base origin O (the hip-plane centre).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flightstack.model.m4 import LEG_FORE, LEG_SIDE, N_ROTORS, M4Model

MASS_MODELS = ("plant", "lumped")


@dataclass(frozen=True)
class MassProperties:
    mass_kg: float
    com_B: np.ndarray  # centre of mass about O, m
    inertia_com_B: np.ndarray  # composite inertia about the centre of mass, kg m^2
    point_mass_kg: np.ndarray  # [P] the moving point masses
    point_r_B: np.ndarray  # [P, 3] their positions
    point_dr_dphi: np.ndarray  # [P, 3] d r / d phi of the leg they ride on
    point_leg: np.ndarray  # [P] leg index


def _axis_inertia(i_axial: float, i_perp: float, e: np.ndarray) -> np.ndarray:
    return i_perp * np.eye(3) + (i_axial - i_perp) * np.outer(e, e)


def mass_properties(model: M4Model, phi: np.ndarray, psi: np.ndarray,
                    mass_model: str = "plant") -> MassProperties:
    if mass_model not in MASS_MODELS:
        raise ValueError(f"mass_model must be one of {MASS_MODELS}, got {mass_model!r}")
    L = model.leg_length_m
    masses, rs, drs, legs = [], [], [], []
    I_rot = np.array(model.body_inertia_kgm2, dtype=float)
    for i in range(N_ROTORS):
        fore, side = LEG_FORE[i], LEG_SIDE[i]
        sp, cp = math.sin(phi[i]), math.cos(phi[i])
        e_leg = np.array([fore * cp, 0.0, sp])
        de_leg = np.array([-fore * sp, 0.0, cp])
        hip = np.array([fore * model.hip_x_m, side * model.hip_y_m, 0.0])
        if mass_model == "plant":
            ml, mr = model.leg_link_mass_kg, model.rotor_mass_kg
            parts = ((ml, L / 2), (mr, L))
            rl = model.rotor_thickness_m / 2  # sitl.urdf.leg_radius_m
            I_rot += _axis_inertia(ml * rl * rl / 2, ml * (3 * rl * rl + L * L) / 12, e_leg)
            ss, cs = math.sin(psi[i]), math.cos(psi[i])
            n = np.array([cs * fore * sp, -side * ss, -cs * cp])
            R, h = model.rotor_radius_m, model.rotor_thickness_m
            I_rot += _axis_inertia(mr * R * R / 2, mr * (3 * R * R + h * h) / 12, n)
        else:
            parts = ((model.leg_mass_kg, L),)
        for m, s in parts:
            masses.append(m)
            rs.append(hip + s * e_leg)
            drs.append(s * de_leg)
            legs.append(i)
    m_pts = np.array(masses)
    r = np.array(rs)
    m_tot = model.body_mass_kg + float(m_pts.sum())
    c = (m_pts[:, None] * r).sum(axis=0) / m_tot
    r2 = np.einsum("pi,pi->p", r, r)
    I_O = I_rot + np.eye(3) * float(m_pts @ r2) - np.einsum("p,pi,pj->ij", m_pts, r, r)
    I_c = I_O - m_tot * (float(c @ c) * np.eye(3) - np.outer(c, c))
    return MassProperties(m_tot, c, I_c, m_pts, r, np.array(drs), np.array(legs))
