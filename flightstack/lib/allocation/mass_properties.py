"""Posture-dependent mass properties of the M4 (the allocator's and FDI's view).

Same mass split as the NMPC's ROM (flightstack/model/rom.py) and the plant: per leg the link
mass half-way along the leg and the rotor mass at its end, with the rod and disc inertias the
URDF gives them.
Everything is in the body frame (FRD) about the base origin O (the hip-plane centre).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from flightstack.model.m4 import N_ROTORS, M4Model, RotorGeometry, rotor_geometry

@dataclass(frozen=True)
class MassProperties:
    mass_kg: float
    com_B: np.ndarray  # centre of mass about O, m
    inertia_com_B: np.ndarray  # composite inertia about the centre of mass, kg m^2
    point_mass_kg: np.ndarray  # [P] the moving point masses
    point_r_B: np.ndarray  # [P, 3] their positions
    point_dr_dphi: np.ndarray  # [P, 3] d r / d phi of the leg they ride on
    point_leg: np.ndarray  # [P] leg index


def mass_properties(model: M4Model, phi: np.ndarray, psi: np.ndarray) -> MassProperties:
    """Mass properties at joint angles phi[4], psi[4] (rad)."""
    return mass_properties_of(model, rotor_geometry(model, np.asarray(phi, dtype=float),
                                                    np.asarray(psi, dtype=float)))


def _rows(t) -> np.ndarray:
    """[4, 3] rows from a geometry tuple of per-rotor arrays (or scalars shared by all)."""
    rows = np.empty((N_ROTORS, 3))
    rows[:, 0], rows[:, 1], rows[:, 2] = t
    return rows


def mass_properties_of(model: M4Model, g: RotorGeometry) -> MassProperties:
    """From the legs' geometry (rotor_geometry of all four rotors at once)."""
    return mass_properties_rows(model, _rows(g.hip), _rows(g.d), _rows(g.dd_dphi), _rows(g.n))


def mass_constants(model: M4Model) -> tuple:
    """(point masses, their distances along the leg, axial terms, body mass, body inertia):
    per leg the link mass half-way along the leg and the rotor mass at its end, with the rod
    and disc inertias the URDF gives them (axial: see _mass_kernel)."""
    L = model.leg_length_m
    ml, mr = model.leg_link_mass_kg, model.rotor_mass_kg
    rl = model.rotor_thickness_m / 2  # sitl.urdf.leg_radius_m
    la, lp = ml * rl * rl / 2, ml * (3 * rl * rl + L * L) / 12  # link rod: axial, perpendicular
    R, h = model.rotor_radius_m, model.rotor_thickness_m
    ra, rp = mr * R * R / 2, mr * (3 * R * R + h * h) / 12  # rotor disc
    axial = np.array([N_ROTORS * (lp + rp), la - lp, ra - rp])
    return (np.array([ml, mr]), np.array([L / 2, L]), axial, float(model.body_mass_kg),
            np.ascontiguousarray(model.body_inertia_kgm2, dtype=float))


def mass_properties_rows(model: M4Model, hip: np.ndarray, d: np.ndarray, dd_dphi: np.ndarray,
                         n: np.ndarray) -> MassProperties:
    """From per-rotor geometry rows [4, 3] (hip, leg direction, its phi-derivative, rotor
    axis)."""
    pm, ps, axial, body_mass, body_I = mass_constants(model)
    n_pts = N_ROTORS * len(pm)
    com, I_c = np.empty(3), np.empty((3, 3))
    m_pts, r_pts, dr_pts = np.empty(n_pts), np.empty((n_pts, 3)), np.empty((n_pts, 3))
    leg_of = np.empty(n_pts, dtype=np.int64)
    m_tot = _mass_kernel(hip, d, dd_dphi, n, pm, ps, axial, body_mass, body_I, com, I_c, m_pts, r_pts, dr_pts, leg_of)
    return MassProperties(m_tot, com, I_c, m_pts, r_pts, dr_pts, leg_of)


@njit(cache=True)
def _mass_kernel(hip, d, dd, nrm, pm, ps, axial, body_mass, body_I, com, I_c, m_pts, r_pts, dr_pts, leg_of):
    """Sums over the legs' point masses about O, then the parallel axis to the centre of mass.
    axial = (isotropic part of the parts' own inertia, rod axial - perpendicular, disc axial -
    perpendicular): (i_ax - i_pp) e e' about each part's own axis e (leg d, rotor n)."""
    I = np.zeros((3, 3))
    for a in range(3):
        for b in range(3):
            I[a, b] = body_I[a, b] if a == b else 0.0
        I[a, a] += axial[0]
    for i in range(hip.shape[0]):
        for a in range(3):
            for b in range(3):
                I[a, b] += axial[1] * d[i, a] * d[i, b] + axial[2] * nrm[i, a] * nrm[i, b]
    s0 = s1 = s2 = 0.0
    m_tot = body_mass
    k = 0
    for i in range(hip.shape[0]):
        for j in range(pm.shape[0]):
            mj, sj = pm[j], ps[j]
            r = (hip[i, 0] + sj * d[i, 0], hip[i, 1] + sj * d[i, 1], hip[i, 2] + sj * d[i, 2])
            m_pts[k] = mj
            for a in range(3):
                r_pts[k, a] = r[a]
                dr_pts[k, a] = sj * dd[i, a]
            leg_of[k] = i
            k += 1
            s0 += mj * r[0]
            s1 += mj * r[1]
            s2 += mj * r[2]
            m_tot += mj
            rr = r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
            for a in range(3):  # point inertia about O: m (|r|^2 I - r r')
                for b in range(3):
                    I[a, b] += mj * ((rr if a == b else 0.0) - r[a] * r[b])
    c = (s0 / m_tot, s1 / m_tot, s2 / m_tot)
    cc = c[0] * c[0] + c[1] * c[1] + c[2] * c[2]
    for a in range(3):
        com[a] = c[a]
        for b in range(3):  # parallel axis to the centre of mass
            I_c[a, b] = I[a, b] - m_tot * ((cc if a == b else 0.0) - c[a] * c[b])
    return m_tot
