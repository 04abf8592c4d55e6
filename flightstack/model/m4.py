"""The M4 aerial-mode model: one source of truth for URDF, ROM, allocator and tests.

Frames: world NED (x north, y east, z down); body FRD (x forward, y right, z down).
Rotor thrust acts along the rotor axis, which at the nominal posture is body *up* (-z_B).

Leg layout, seen from above (body FRD, x up the page, y to the right)::

              x (forward)
              ^
     leg 3 o--+--o leg 1        rotor i sits at the end of leg i; legs point fore/aft
           |  |  |              from hips at the body's corners (+-hip_x, +-hip_y).
           |  +--|---> y (right)
           |     |              spin (PX4 quad-X numbering): rotors 1 and 2 turn
     leg 2 o-----o leg 4        counter-clockwise seen from above, 3 and 4 clockwise.

Joint-angle convention (the same for every leg, angles in rad, both in [0, pi/2]):

* sagittal phi_i: rotation of the leg about the body y-axis at the hip. phi = 0 is the leg
  horizontal, pointing forward (front legs) or backward (rear legs); increasing phi swings
  the rotor *down* under the body. The rotor axis turns with the leg, so a front rotor's
  thrust tilts forward and a rear rotor's backward: fore-aft thrust vectoring. Wheels of the
  two legs on one side collide under the body when phi_front + phi_rear exceeds ~110 deg.

      side view, front leg:   hip o------o rotor      phi = 0   (axis up)
                                   \\
                                    \\ phi            phi > 0  (rotor lower, axis tilted fwd)
                                     o rotor

* frontal psi_i: rotation of the rotor about the leg's own long axis ("pronation"). psi = 0
  keeps the axis in the leg's vertical plane; increasing psi tilts the thrust *inward*, toward
  the body's centre line (+y for left legs, -y for right legs): sideways thrust vectoring,
  and, because front and rear rotors tilt at opposite ends of the body, yaw authority.

So the nominal hover posture phi = psi = 0 has all rotor axes parallel to body up, and the
leg-end positions are (±(HIP_X + LEG_LENGTH), ±HIP_Y, 0).

The geometry functions are written with plain arithmetic on a `math`-like module so the same
code builds numpy values (allocator, plant, tests) and CasADi expressions (the NMPC's ROM).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numba import njit

G = 9.81  # thesis: 6 kg * 9.81 m/s^2 = 58.86 N

N_ROTORS = 4
# Front (+1) or rear (-1) leg, left (-1) or right (+1) side, in PX4 quad-X order.
LEG_FORE = (+1, -1, +1, -1)
LEG_SIDE = (+1, -1, -1, +1)
# Reaction moment of rotor i on the body is SPIN_i * k * T_i * n_i. A counter-clockwise rotor
# (1, 2) pushes the body clockwise seen from above, i.e. about +z_B = -n at rest: SPIN = -1.
SPIN = (-1, -1, +1, +1)


class ModelError(ValueError):
    """A physically impossible model parameter; the message names the parameter."""


@dataclass(frozen=True)
class Limits:
    """Actuator and state envelope of one NMPC configuration."""

    thrust_max_N: float
    thrust_min_N: float = 0.0
    joint_min_rad: float = 0.0
    joint_max_rad: float = math.pi / 2
    joint_acc_max_rad_s2: float = 50.0
    tilt_max_rad: float = math.pi / 2  # roll and pitch bound
    sagittal_pair_max_rad: float = math.radians(110.0)


FAULT_TOLERANT = Limits(thrust_max_N=30.0)
AGILE = Limits(thrust_max_N=50.0)


@dataclass(frozen=True)
class M4Model:
    """Mass, geometry and aerodynamic constants of the M4 in aerial mode.

    Thesis Table 4.1/4.2 for masses, k and gamma; geometry chosen to match the published M4's
    proportions (Sihite et al., Nat. Commun. 2023: ~0.7 m long with legs out, 6 kg)."""

    body_mass_kg: float = 4.4
    leg_mass_kg: float = 0.4  # per leg; ROM lumps it at the leg end
    # Plant split of the leg mass: thin link + wheel/rotor at its end.
    leg_link_mass_kg: float = 0.1
    body_size_m: tuple[float, float, float] = (0.30, 0.24, 0.10)  # box x, y, z
    hip_x_m: float = 0.15
    hip_y_m: float = 0.15
    leg_length_m: float = 0.20
    rotor_radius_m: float = 0.10
    rotor_thickness_m: float = 0.04
    k_moment: float = 0.055  # reaction moment per unit thrust, m
    gamma_damping: float = 0.275  # N m s / rad
    motor_time_constant_s: float = 0.02
    limits: Limits = FAULT_TOLERANT
    # Per-leg joint torque limits for the plant's motors.
    joint_torque_max_Nm: float = 20.0
    g: float = G

    def __post_init__(self) -> None:
        positive = {
            "body_mass_kg": self.body_mass_kg,
            "leg_mass_kg": self.leg_mass_kg,
            "hip_x_m": self.hip_x_m,
            "hip_y_m": self.hip_y_m,
            "leg_length_m": self.leg_length_m,
            "rotor_radius_m": self.rotor_radius_m,
            "gamma_damping": self.gamma_damping,
            "motor_time_constant_s": self.motor_time_constant_s,
            "joint_torque_max_Nm": self.joint_torque_max_Nm,
        }
        for name, v in positive.items():
            if not (math.isfinite(v) and v > 0):
                raise ModelError(f"model parameter {name} must be positive and finite, got {v}")
        for i, s in enumerate(self.body_size_m):
            if not s > 0:
                raise ModelError(f"model parameter body_size_m[{i}] must be positive, got {s}")
        if not 0 <= self.leg_link_mass_kg < self.leg_mass_kg:
            raise ModelError(
                f"model parameter leg_link_mass_kg must be in [0, leg_mass_kg), got {self.leg_link_mass_kg}")
        if self.k_moment < 0:
            raise ModelError(f"model parameter k_moment must be >= 0, got {self.k_moment}")
        lim = self.limits
        if not lim.thrust_max_N > self.hover_thrust_N:
            raise ModelError(
                f"model parameter limits.thrust_max_N = {lim.thrust_max_N} N is below the hover "
                f"thrust {self.hover_thrust_N:.3f} N per rotor")
        if not lim.joint_min_rad < lim.joint_max_rad:
            raise ModelError(
                f"model parameter limits.joint_min_rad..joint_max_rad is reversed "
                f"({lim.joint_min_rad} >= {lim.joint_max_rad})")
        if not lim.joint_acc_max_rad_s2 > 0:
            raise ModelError("model parameter limits.joint_acc_max_rad_s2 must be positive")

    # ---- derived quantities -------------------------------------------------------------
    @property
    def mass_kg(self) -> float:
        return self.body_mass_kg + N_ROTORS * self.leg_mass_kg

    @property
    def weight_N(self) -> float:
        return self.mass_kg * self.g

    @property
    def hover_thrust_N(self) -> float:
        return self.weight_N / N_ROTORS

    @property
    def rotor_mass_kg(self) -> float:
        return self.leg_mass_kg - self.leg_link_mass_kg

    @property
    def body_inertia_kgm2(self) -> np.ndarray:
        """Solid-box inertia of the body alone (diagonal, body frame)."""
        a, b, c = self.body_size_m
        m = self.body_mass_kg
        return np.diag([m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12])

    def hip_position_B(self, i: int) -> np.ndarray:
        return np.array([LEG_FORE[i] * self.hip_x_m, LEG_SIDE[i] * self.hip_y_m, 0.0])

    def with_limits(self, limits: Limits) -> "M4Model":
        return replace(self, limits=limits)


_FORE = np.asarray(LEG_FORE, dtype=float)
_SIDE = np.asarray(LEG_SIDE, dtype=float)
_SPIN = np.asarray(SPIN, dtype=float)


@dataclass(frozen=True)
class RotorGeometry:
    """One posture's geometry, body frame: per rotor the leg-end position r, the unit thrust
    axis n, the unit leg direction d and its derivative dd/dphi, and the hip h. Each field is
    an (x, y, z) tuple of whatever `m` computed with: floats or arrays over the rotors
    (numpy) or CasADi expressions."""

    r: tuple
    n: tuple
    d: tuple
    dd_dphi: tuple
    hip: tuple


def rotor_geometry(model: M4Model, phi, psi, i: int | None = None, m=np) -> RotorGeometry:
    """The one geometry of the M4's legs and rotors.

    i = None: all four rotors at once (phi, psi arrays of 4; `m` = numpy). i = 0..3: rotor i
    alone (phi, psi scalars; `m` = math or casadi for the NMPC's symbolic model)."""
    fore, side = (_FORE, _SIDE) if i is None else (LEG_FORE[i], LEG_SIDE[i])
    r, n, d, dd, hip = leg_geometry(fore, side, model.leg_length_m, model.hip_x_m, model.hip_y_m,
                                    m.sin(phi), m.cos(phi), m.sin(psi), m.cos(psi))
    return RotorGeometry(r, n, d, dd, hip)


def leg_geometry(fore, side, L, hip_x, hip_y, sp, cp, ss, cs):
    """The formula behind rotor_geometry, from sin/cos of phi and psi: plain arithmetic, so
    floats, numpy arrays, CasADi expressions and the compiled posture kernel
    (leg_geometry_compiled) all evaluate this one definition. Returns (r, n, d, dd_dphi, hip)."""
    # Leg direction after the sagittal swing: horizontal fore/aft at phi=0, down at pi/2.
    d = (fore * cp, 0.0 * cp, sp)
    dd = (-fore * sp, 0.0 * sp, cp)
    r = (fore * (hip_x + L * cp), side * hip_y, L * sp)
    # Rotor axis: up (-z) at rest, perpendicular to the leg in its vertical plane (tilted
    # fore/aft by phi), then rolled about the leg axis inward (toward -side) by psi.
    n = (cs * fore * sp, -side * ss, -cs * cp)
    return r, n, d, dd, (fore * hip_x, side * hip_y, 0.0)


leg_geometry_compiled = njit(cache=True)(leg_geometry)


def rotor_geometry_np(model: M4Model, phi: np.ndarray, psi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(r_B[4,3], n_B[4,3]) for joint-angle arrays phi[4], psi[4]: rotor_geometry stacked."""
    g = rotor_geometry(model, np.asarray(phi, dtype=float), np.asarray(psi, dtype=float))
    return np.column_stack(g.r), np.column_stack(g.n)


def effectiveness_matrix(model: M4Model, phi: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """B (6x4): body torque (rows 0-2, N m) and force (rows 3-5, N) per newton of rotor thrust.

    Column i = [r_i x n_i + SPIN_i k n_i ; n_i]. Moments about the hip-plane origin; the
    centre-of-mass shift with posture is the caller's concern (see `com_B`)."""
    return effectiveness_of(model, rotor_geometry(model, np.asarray(phi, dtype=float), np.asarray(psi, dtype=float)))


def effectiveness_of(model: M4Model, g: RotorGeometry) -> np.ndarray:
    """effectiveness_matrix from the four rotors' geometry (rotor_geometry with i = None)."""
    r, n = np.empty((N_ROTORS, 3)), np.empty((N_ROTORS, 3))
    r[:, 0], r[:, 1], r[:, 2] = g.r
    n[:, 0], n[:, 1], n[:, 2] = g.n
    B = np.empty((6, N_ROTORS))
    effectiveness_rows(r, n, _SPIN * model.k_moment, B)
    return B


@njit(cache=True)
def effectiveness_rows(r, n, km, B):
    """B (6x4) into B from rotor positions r[4, 3] and axes n[4, 3]; km[i] = SPIN_i k_moment.
    Compiled: the 250 Hz chain evaluates it at every new posture."""
    for i in range(r.shape[0]):
        B[0, i] = r[i, 1] * n[i, 2] - r[i, 2] * n[i, 1] + km[i] * n[i, 0]  # r x n + reaction moment
        B[1, i] = r[i, 2] * n[i, 0] - r[i, 0] * n[i, 2] + km[i] * n[i, 1]
        B[2, i] = r[i, 0] * n[i, 1] - r[i, 1] * n[i, 0] + km[i] * n[i, 2]
        B[3, i], B[4, i], B[5, i] = n[i, 0], n[i, 1], n[i, 2]


NOMINAL = M4Model()


@dataclass(frozen=True)
class AeroCoefficients:
    """Aerodynamic constants of the M4 in aerial mode (the plant applies them; the ROM may
    predict the body drag). The thesis neglects aerodynamics, so these are engineering
    estimates from the geometry above, documented so they can be replaced by measurements.

    Body drag, quadratic, per body axis: F_a = -1/2 rho CdA_a |v_a| v_a (a = x, y, z of the
    air-relative velocity in FRD). CdA from the box (0.30 x 0.24 x 0.10 m, Cd ~1.05 for a
    bluff box, Hoerner "Fluid-Dynamic Drag" ch. 3) plus the four legs at the nominal
    posture: links ~0.2 x 0.03 m cylinders (Cd 1.2) and the rotor guards/wheels, 0.2 m
    across and 0.04 m thick seen edge-on (Cd ~1.0). Seen from ahead: box 0.024 m^2 + four
    guards edge-on 0.032 m^2; from the side: box 0.030 + links 4 x 0.006 + guards 0.032;
    from above: box 0.072 + links 0.024 (the guards' top is the rotors' own disc, whose
    drag is the rotor term below)."""

    air_density_kg_m3: float = 1.225  # ISA sea level
    body_cda_m2: tuple[float, float, float] = (0.057, 0.091, 0.105)  # x (frontal), y (side), z (top)
    # Rotor drag (induced drag + blade flapping, the "H-force"): in the rotor plane, against
    # the rotor's in-plane airspeed, proportional to the rotor's speed omega ~ sqrt(T)
    # (Martin & Salaun, ICRA 2010; Faessler et al., RA-L 2018 lump it at hover as a
    # constant). sqrt(T) keeps a stopped rotor drag-free, which matters after a loss.
    # Value: 0.075 N per m/s per rotor at the hover thrust (0.3 N s/m for the vehicle),
    # the low end of what is measured on ~1 kg quadrotors per kg, since the M4's rotors
    # are small for its mass and shrouded.
    rotor_drag_N_per_m_s_at_hover: float = 0.075
    # Ground effect (Cheeseman & Bennett 1955): T_IGE / T_OGE = 1 / (1 - (R / 4z)^2), z the
    # rotor height along its axis; applied below one rotor diameter, made continuous at
    # the cut-off, and capped where the formula leaves its fitted range (z < R / 2).
    ground_effect_max_gain: float = 1.3
    # Maximum thrust follows the pack: T_max = T_max_rated (V / V_rated)^2 (thrust ~ omega^2,
    # omega ~ V at full throttle). V_rated: the pack at full charge carrying the hover
    # current, i.e. the thesis's 30 N / 50 N are the rotor's capability in flight on a full
    # pack; more load or less charge gives less.
    battery_thrust_exponent: float = 2.0


AERO = AeroCoefficients()


def battery_thrust_scale(v_pack: float, v_rated_pack: float, coeffs: AeroCoefficients = AERO) -> float:
    """A rotor's maximum thrust over its rated one at pack voltage v_pack (under its present
    load): min(1, (v / v_rated)^k). The plant applies it; the flight software predicts it from
    the measured voltage."""
    return min(1.0, (v_pack / v_rated_pack) ** coeffs.battery_thrust_exponent)
