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
    """In plain floats over the legs: a few hundred flops, where numpy's per-call cost on
    3-vectors would dominate (this runs every 250 Hz tick)."""
    if mass_model not in MASS_MODELS:
        raise ValueError(f"mass_model must be one of {MASS_MODELS}, got {mass_model!r}")
    L = model.leg_length_m
    phi_l = np.asarray(phi, dtype=float).tolist()
    psi_l = np.asarray(psi, dtype=float).tolist()
    legs_geo = [rotor_geometry(model, phi_l[i], psi_l[i], i=i, m=math) for i in range(N_ROTORS)]
    Ib = model.body_inertia_kgm2
    # Symmetric 3x3 sums as (xx, yy, zz, xy, xz, yz).
    Ixx, Iyy, Izz, Ixy, Ixz, Iyz = float(Ib[0, 0]), float(Ib[1, 1]), float(Ib[2, 2]), 0.0, 0.0, 0.0
    if mass_model == "plant":
        ml, mr = model.leg_link_mass_kg, model.rotor_mass_kg
        pts = ((ml, L / 2), (mr, L))
        rl = model.rotor_thickness_m / 2  # sitl.urdf.leg_radius_m
        la, lp = ml * rl * rl / 2, ml * (3 * rl * rl + L * L) / 12  # link rod: axial, perpendicular
        R, h = model.rotor_radius_m, model.rotor_thickness_m
        ra, rp = mr * R * R / 2, mr * (3 * R * R + h * h) / 12  # rotor disc
        iso = N_ROTORS * (lp + rp)
        Ixx, Iyy, Izz = Ixx + iso, Iyy + iso, Izz + iso
        for g in legs_geo:  # (i_ax - i_pp) e e' about each part's own axis
            for k, (ex, ey, ez) in ((la - lp, g.d), (ra - rp, g.n)):
                Ixx += k * ex * ex
                Iyy += k * ey * ey
                Izz += k * ez * ez
                Ixy += k * ex * ey
                Ixz += k * ex * ez
                Iyz += k * ey * ez
    else:
        pts = ((model.leg_mass_kg, L),)
    m_pts, r_pts, dr_pts, leg_of = [], [], [], []
    sx = sy = sz = 0.0  # first moment sum m r
    for i, g in enumerate(legs_geo):
        (hx, hy, hz), (dx, dy, dz), (qx, qy, qz) = g.hip, g.d, g.dd_dphi
        for mj, sj in pts:
            rx, ry, rz = hx + sj * dx, hy + sj * dy, hz + sj * dz
            m_pts.append(mj)
            r_pts.append((rx, ry, rz))
            dr_pts.append((sj * qx, sj * qy, sj * qz))
            leg_of.append(i)
            sx += mj * rx
            sy += mj * ry
            sz += mj * rz
            # point inertia about O: m (|r|^2 I - r r')
            Ixx += mj * (ry * ry + rz * rz)
            Iyy += mj * (rx * rx + rz * rz)
            Izz += mj * (rx * rx + ry * ry)
            Ixy -= mj * rx * ry
            Ixz -= mj * rx * rz
            Iyz -= mj * ry * rz
    m_tot = model.body_mass_kg + sum(m_pts)
    cx, cy, cz = sx / m_tot, sy / m_tot, sz / m_tot
    # parallel axis to the centre of mass
    Ixx -= m_tot * (cy * cy + cz * cz)
    Iyy -= m_tot * (cx * cx + cz * cz)
    Izz -= m_tot * (cx * cx + cy * cy)
    Ixy += m_tot * cx * cy
    Ixz += m_tot * cx * cz
    Iyz += m_tot * cy * cz
    I_c = np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]])
    return MassProperties(m_tot, np.array([cx, cy, cz]), I_c, np.array(m_pts), np.array(r_pts),
                          np.array(dr_pts), np.array(leg_of))
