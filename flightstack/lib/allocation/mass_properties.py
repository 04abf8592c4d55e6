"""Posture-dependent mass properties of the M4 in numpy (the allocator's and FDI's view).

Same mass split as the NMPC's ROM (flightstack/model/rom.py, mass_model "plant"): per leg the
link mass half-way along the leg and the rotor mass at its end, with the rod and disc
inertias the URDF gives them; "lumped" puts leg_mass_kg at the leg end (m4.com_B's view).
Everything is in the body frame (FRD) about the base origin O (the hip-plane centre).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flightstack.model.m4 import N_ROTORS, M4Model, rotor_geometry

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


def mass_properties(model: M4Model, phi: np.ndarray, psi: np.ndarray,
                    mass_model: str = "plant") -> MassProperties:
    """Vectorised over the legs (this runs twice per 250 Hz tick)."""
    if mass_model not in MASS_MODELS:
        raise ValueError(f"mass_model must be one of {MASS_MODELS}, got {mass_model!r}")
    phi = np.asarray(phi, dtype=float)
    psi = np.asarray(psi, dtype=float)
    L = model.leg_length_m
    geo = rotor_geometry(model, phi, psi)
    e_leg = np.zeros((N_ROTORS, 3))  # leg directions
    e_leg[:, 0], e_leg[:, 2] = geo.d[0], geo.d[2]
    de_leg = np.zeros((N_ROTORS, 3))
    de_leg[:, 0], de_leg[:, 2] = geo.dd_dphi[0], geo.dd_dphi[2]
    hip = np.zeros((N_ROTORS, 3))
    hip[:, 0], hip[:, 1] = geo.hip[0], geo.hip[1]
    I_rot = np.array(model.body_inertia_kgm2, dtype=float)
    eye = np.eye(3)
    if mass_model == "plant":
        ml, mr = model.leg_link_mass_kg, model.rotor_mass_kg
        s = np.array([L / 2, L])
        m_pts = np.repeat([[ml, mr]], N_ROTORS, axis=0).ravel()  # leg 0 link, leg 0 rotor, ...
        rl = model.rotor_thickness_m / 2  # sitl.urdf.leg_radius_m
        i_ax, i_pp = ml * rl * rl / 2, ml * (3 * rl * rl + L * L) / 12
        I_rot = I_rot + N_ROTORS * i_pp * eye + (i_ax - i_pp) * (e_leg.T @ e_leg)
        n = np.empty((N_ROTORS, 3))  # rotor axes
        n[:, 0], n[:, 1], n[:, 2] = geo.n
        R, h = model.rotor_radius_m, model.rotor_thickness_m
        i_ax, i_pp = mr * R * R / 2, mr * (3 * R * R + h * h) / 12
        I_rot = I_rot + N_ROTORS * i_pp * eye + (i_ax - i_pp) * (n.T @ n)
    else:
        s = np.array([L])
        m_pts = np.full(N_ROTORS, model.leg_mass_kg)
    k = s.size
    r = (hip[:, None, :] + s[None, :, None] * e_leg[:, None, :]).reshape(-1, 3)
    dr = (s[None, :, None] * de_leg[:, None, :]).reshape(-1, 3)
    legs = np.repeat(np.arange(N_ROTORS), k)
    m_tot = model.body_mass_kg + float(m_pts.sum())
    mr_ = m_pts[:, None] * r
    c = mr_.sum(axis=0) / m_tot
    I_O = I_rot + eye * float((mr_ * r).sum()) - mr_.T @ r
    I_c = I_O - m_tot * (float(c @ c) * eye - np.outer(c, c))
    return MassProperties(m_tot, c, I_c, m_pts, r, dr, legs)
