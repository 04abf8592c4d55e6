"""Reduced-order model (ROM) of the M4 in CasADi, built only from flightstack.model.m4.

Thesis §3.1.1: the body is a 6-DoF rigid body, the legs are point masses carried by the
joints (so posture moves the centre of mass and the inertia), rotor thrust acts along the
posture-dependent axis n_i at the leg end r_i, each rotor adds the reaction moment
SPIN_i k T_i n_i, the body is damped by -gamma w_B, and the joints are double integrators
driven by the commanded joint accelerations.

The joint motion is prescribed (its accelerations are inputs), so the body's equations are
exact Newton-Euler for "body + moving point masses": with c the centre of mass (body frame)
and I_c the composite inertia about it,

    w_dot = I_c^-1 (f2 - c x f1),    a_O = f1 / m + c x w_dot

where f1 / f2 collect external force / moment about the base origin O minus the point
masses' velocity-product and joint-acceleration terms. The position state is the base origin
(hip-plane centre), the same reference point as the plant's ground truth.

Mass model: each leg is split as m4 does, the link mass half-way along the leg and the rotor
mass at its end, plus the rod / disc inertias the URDF gives them, so the ROM's centre of
mass and inertia match the pybullet plant's at every posture.

State  x = [p_N(3), euler(3) roll/pitch/yaw ZYX, phi(4), psi(4), v_N(3), w_B(3),
            phi_dot(4), psi_dot(4)]                                  (28; 20 when sagittal)
Input  u = [T(4), phi_acc(4), psi_acc(4)]                            (12;  8 when sagittal)
Param  p = [eta(4) thrust effectiveness, F_dist_N(3) force, tau_dist_B(3) moment,
          wind_N(2) north, east]  (12)

In "sagittal" articulation psi is held at 0 and its states and inputs are dropped.

With `drag`, the body and rotor drag of flightstack.model.drag (the plant's own formulas and
AERO coefficients) act on the ROM's velocity relative to the air (the wind parameter, zero for
still air): body drag at O, each rotor's at its hub, scaled by sqrt(eta T) (softened by DRAG_SQRT_EPS_N so its derivative stays finite at T = 0).
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from flightstack.model.drag import body_drag, rotor_drag, rotor_drag_coeff
from flightstack.model.m4 import FAULT_TOLERANT, N_ROTORS, SPIN, M4Model, rotor_geometry

ARTICULATIONS = ("full", "sagittal")
N_PARAM = 12  # eta(4), F_dist_N(3), tau_dist_B(3), wind_N(2)
DRAG_SQRT_EPS_N = 0.01  # sqrt(T + eps): 0.03 % off at hover, a finite slope at T = 0


@dataclass(frozen=True)
class RomLayout:
    """Index map of the state / input vectors of one articulation."""

    articulation: str
    nx: int
    nu: int
    p: slice
    eul: slice
    phi: slice
    psi: slice | None
    v: slice
    w: slice
    phid: slice
    psid: slice | None
    T: slice
    phi_acc: slice
    psi_acc: slice | None
    names: tuple[str, ...] = field(default=())

    @property
    def full(self) -> bool:
        return self.articulation == "full"

    @property
    def nq(self) -> int:
        return 8 if self.full else 4


def layout(articulation: str) -> RomLayout:
    if articulation not in ARTICULATIONS:
        raise ValueError(f"articulation must be one of {ARTICULATIONS}, got {articulation!r}")
    if articulation == "full":
        names = (["x", "y", "z", "roll", "pitch", "yaw"] + [f"phi{i}" for i in range(4)]
                 + [f"psi{i}" for i in range(4)] + ["vx", "vy", "vz", "p", "q", "r"]
                 + [f"phid{i}" for i in range(4)] + [f"psid{i}" for i in range(4)])
        return RomLayout("full", 28, 12, slice(0, 3), slice(3, 6), slice(6, 10), slice(10, 14),
                         slice(14, 17), slice(17, 20), slice(20, 24), slice(24, 28),
                         slice(0, 4), slice(4, 8), slice(8, 12), tuple(names))
    names = (["x", "y", "z", "roll", "pitch", "yaw"] + [f"phi{i}" for i in range(4)]
             + ["vx", "vy", "vz", "p", "q", "r"] + [f"phid{i}" for i in range(4)])
    return RomLayout("sagittal", 20, 8, slice(0, 3), slice(3, 6), slice(6, 10), None,
                     slice(10, 13), slice(13, 16), slice(16, 20), None,
                     slice(0, 4), slice(4, 8), None, tuple(names))


def euler_to_dcm(eul, m=ca):
    """R_NB for ZYX Euler angles (roll, pitch, yaw); `m` is casadi or numpy."""
    r, p, y = eul[0], eul[1], eul[2]
    cr, sr, cp, sp, cy, sy = m.cos(r), m.sin(r), m.cos(p), m.sin(p), m.cos(y), m.sin(y)
    rows = [[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr]]
    if m is ca:
        return ca.vertcat(*[ca.horzcat(*row) for row in rows])
    return np.array(rows, dtype=float)


def euler_rates(eul, w):
    """ZYX Euler angle rates from body rates (singular at pitch = +-90 deg)."""
    r, p = eul[0], eul[1]
    cr, sr, cp, tp = ca.cos(r), ca.sin(r), ca.cos(p), ca.tan(p)
    return ca.vertcat(w[0] + sr * tp * w[1] + cr * tp * w[2],
                      cr * w[1] - sr * w[2],
                      (sr * w[1] + cr * w[2]) / cp)


def _solve_sym3(A, b):
    """A^-1 b for a symmetric positive definite 3x3 A, by the adjugate (cheap symbolically)."""
    a, bb, c = A[0, 0], A[1, 1], A[2, 2]
    d, e, f = A[0, 1], A[1, 2], A[0, 2]
    c00, c11, c22 = bb * c - e * e, a * c - f * f, a * bb - d * d
    c01, c12, c02 = f * e - d * c, d * f - a * e, d * e - bb * f
    det = a * c00 + d * c01 + f * c02
    return ca.vertcat(c00 * b[0] + c01 * b[1] + c02 * b[2],
                      c01 * b[0] + c11 * b[1] + c12 * b[2],
                      c02 * b[0] + c12 * b[1] + c22 * b[2]) / det


def _axis_inertia(i_axial: float, i_perp: float, e):
    """Inertia of an axisymmetric body with unit axis e: i_perp (I - e e') + i_axial e e'."""
    return i_perp * ca.SX.eye(3) + (i_axial - i_perp) * (e @ e.T)


class Rom:
    """The ROM's symbolic dynamics and its compiled-able CasADi functions.

    f(x, u, p) -> x_dot;  rk4(x, u, p, dt) -> x_next (`substeps` RK4 steps over dt)."""

    def __init__(self, model: M4Model, articulation: str = "full", drag: bool = False):
        self.model = model
        self.articulation = articulation
        self.drag = bool(drag)
        self.L = layout(articulation)
        self.nx, self.nu, self.np = self.L.nx, self.L.nu, N_PARAM
        self._build()

    # ---- dynamics -----------------------------------------------------------------------
    def _build(self) -> None:
        md, L = self.model, self.L
        x = ca.SX.sym("x", L.nx)
        u = ca.SX.sym("u", L.nu)
        p = ca.SX.sym("p", N_PARAM)
        eta, F_dist, tau_dist = p[0:4], p[4:7], p[7:10]
        eul, v, w = x[L.eul], x[L.v], x[L.w]
        phi, phid = x[L.phi], x[L.phid]
        phi_acc = u[L.phi_acc]
        if L.full:
            psi, psid, psi_acc = x[L.psi], x[L.psid], u[L.psi_acc]
        else:
            psi = psid = psi_acc = ca.SX.zeros(4)
        T = u[L.T]
        R = euler_to_dcm(eul)
        g_B = R.T @ ca.vertcat(0, 0, md.g)
        v_B = R.T @ (v - ca.vertcat(p[10], p[11], 0))  # air-relative, the wind horizontal
        c_rotor = rotor_drag_coeff(md)

        # Each leg carries point masses on its own line r(s) = h + s d(phi) (hip h, unit leg
        # direction d): link mass at s = L/2 and rotor mass at s = L. Only the moments
        # M0, M1, M2 = sum m s^k enter the dynamics.
        Lleg = md.leg_length_m
        masses = ((md.leg_link_mass_kg, Lleg / 2), (md.rotor_mass_kg, Lleg))
        M0 = sum(mj for mj, _ in masses)
        M1 = sum(mj * sj for mj, sj in masses)
        M2 = sum(mj * sj * sj for mj, sj in masses)
        m_tot = md.body_mass_kg + N_ROTORS * M0
        I_rot = ca.SX(ca.DM(md.body_inertia_kgm2))  # rigid inertias about their own centres
        F_B = ca.SX.zeros(3)
        tau_O = ca.SX.zeros(3)
        S = ca.SX.zeros(3)  # first mass moment sum m r
        Sd = ca.SX.zeros(3)  # its body-frame rate
        Sdd = ca.SX.zeros(3)
        f2_extra = ca.SX.zeros(3)  # sum m r x (2 w x rdot + rddot)
        I_pts = ca.SX.zeros(3, 3)  # sum m (|r|^2 I - r r')
        eye3 = ca.SX.eye(3)
        for i in range(N_ROTORS):
            geo = rotor_geometry(md, phi[i], psi[i], i=i, m=ca)
            r_i, n_i = ca.vertcat(*geo.r), ca.vertcat(*geo.n)
            h = ca.DM(list(geo.hip))
            d, dp = ca.vertcat(*geo.d), ca.vertcat(*geo.dd_dphi)  # leg direction, d'(phi)
            dd = dp * phid[i]  # d_dot
            ddd = dp * phi_acc[i] - d * phid[i] ** 2  # d_ddot
            S += M0 * h + M1 * d
            Sd += M1 * dd
            Sdd += M1 * ddd
            lever = M1 * h + M2 * d  # sum m s r
            f2_extra += ca.cross(lever, 2 * ca.cross(w, dd) + ddd)
            hd = ca.dot(h, d)
            I_pts += (M0 * (ca.dot(h, h) * eye3 - h @ h.T) + M1 * (2 * hd * eye3 - h @ d.T - d @ h.T)
                      + M2 * (eye3 - d @ d.T))
            ml, mr = md.leg_link_mass_kg, md.rotor_mass_kg
            rl = md.rotor_thickness_m / 2  # the URDF's rod radius (sitl.urdf.leg_radius_m)
            I_rot += _axis_inertia(ml * rl * rl / 2, ml * (3 * rl * rl + Lleg * Lleg) / 12, d)
            Rr, hh = md.rotor_radius_m, md.rotor_thickness_m
            I_rot += _axis_inertia(mr * Rr * Rr / 2, mr * (3 * Rr * Rr + hh * hh) / 12, n_i)
            Ti = eta[i] * T[i]
            F_B += Ti * n_i
            tau_O += ca.cross(r_i, Ti * n_i) + SPIN[i] * md.k_moment * Ti * n_i
            if self.drag:
                sq = ca.sqrt(ca.fmax(Ti, 0) + DRAG_SQRT_EPS_N)
                f_r = ca.vertcat(*rotor_drag(v_B[0], v_B[1], v_B[2], n_i[0], n_i[1], n_i[2], sq, c_rotor))
                F_B += f_r
                tau_O += ca.cross(r_i, f_r)
        tau_O += -md.gamma_damping * w + tau_dist
        F_B += R.T @ F_dist
        if self.drag:
            F_B += ca.vertcat(*body_drag(v_B[0], v_B[1], v_B[2], m=ca))

        c = S / m_tot
        # point-mass gyroscopic terms: sum m r x (w x (w x r)) = w x (I_pts w)
        f1 = F_B + m_tot * g_B - (ca.cross(w, ca.cross(w, S)) + 2 * ca.cross(w, Sd) + Sdd)
        f2 = tau_O + m_tot * ca.cross(c, g_B) - ca.cross(w, (I_rot + I_pts) @ w) - f2_extra
        I_c = I_rot + I_pts - m_tot * ((c.T @ c) * eye3 - c @ c.T)
        w_dot = _solve_sym3(I_c, f2 - ca.cross(c, f1))
        a_O = f1 / m_tot + ca.cross(c, w_dot)

        parts = [v, euler_rates(eul, w), phid]
        if L.full:
            parts.append(psid)
        parts += [R @ a_O, w_dot, phi_acc]
        if L.full:
            parts.append(psi_acc)
        xdot = ca.vertcat(*parts)
        self.x_sym, self.u_sym, self.p_sym = x, u, p
        self.f = ca.Function("rom_f", [x, u, p], [xdot], ["x", "u", "p"], ["xdot"])
        self.mass_kg = float(m_tot)

    def rk4_expr(self, x, u, p, dt, substeps: int = 1):
        h = dt / substeps
        for _ in range(substeps):
            k1 = self.f(x, u, p)
            k2 = self.f(x + h / 2 * k1, u, p)
            k3 = self.f(x + h / 2 * k2, u, p)
            k4 = self.f(x + h * k3, u, p)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return x

    def rk4(self, substeps: int = 1) -> ca.Function:
        x, u, p = self.x_sym, self.u_sym, self.p_sym
        dt = ca.SX.sym("dt")
        return ca.Function("rom_rk4", [x, u, p, dt], [self.rk4_expr(x, u, p, dt, substeps)],
                           ["x", "u", "p", "dt"], ["x_next"])

    # ---- numeric helpers ----------------------------------------------------------------
    def default_params(self, eta=None) -> np.ndarray:
        p = np.zeros(N_PARAM)
        p[0:4] = 1.0 if eta is None else np.asarray(eta, dtype=float)
        return p

    def hover_input(self) -> np.ndarray:
        u = np.zeros(self.nu)
        u[self.L.T] = self.mass_kg * self.model.g / N_ROTORS
        return u

    def state(self, p_N, euler, phi, psi, v_N, w_B, phi_rate, psi_rate) -> np.ndarray:
        """Pack a state vector (psi parts are ignored in sagittal articulation)."""
        L = self.L
        x = np.zeros(L.nx)
        x[L.p], x[L.eul], x[L.phi] = p_N, euler, phi
        x[L.v], x[L.w], x[L.phid] = v_N, w_B, phi_rate
        if L.full:
            x[L.psi], x[L.psid] = psi, psi_rate
        return x

    def fingerprint(self) -> str:
        """Hash of everything the symbolic model depends on (compiled-code cache key)."""
        # limits do not enter the dynamics: both thrust profiles share the compiled code
        text = repr((replace(self.model, limits=FAULT_TOLERANT), self.articulation, self.drag, _SOURCE_TAG))
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def _source_tag() -> str:
    """This file, m4.py (rotor_geometry, AERO) and drag.py shape the generated code: hash them."""
    from flightstack.model import drag, m4

    h = hashlib.sha256()
    for path in (__file__, m4.__file__, drag.__file__):
        try:
            with open(path, "rb") as f:
                h.update(f.read())
        except OSError:
            h.update(path.encode())
    return h.hexdigest()[:16]


_SOURCE_TAG = _source_tag()


def simulate(rom: Rom, x0: np.ndarray, inputs: np.ndarray, params: np.ndarray, dt: float,
             substeps: int = 4) -> np.ndarray:
    """Open-loop ROM prediction: rows x_0..x_K for inputs[K, nu] held dt each."""
    F = rom.rk4(substeps)
    xs = [np.asarray(x0, dtype=float)]
    for u in inputs:
        xs.append(np.asarray(F(xs[-1], u, params, dt)).ravel())
    return np.array(xs)


def hover_thrust_N(model: M4Model) -> float:
    return model.weight_N / N_ROTORS


