"""NMPC configurations (thesis §3.3): parameter sets, not code paths.

Two profiles — fault-tolerant (T_max 30 N, weights that favour roll/pitch) and agile
(T_max 50 N, tracking and velocity weights, on the navigator's collocated reference) — times two
articulation modes — full (sagittal + frontal joints, yaw penalised) and sagittal-only (frontal
joints fixed at 0 and dropped from the OCP, yaw free). `fault_info` chooses what the NMPC is
told about rotor faults: "none" (the thesis' claim), "effectiveness" (the estimated rotor
effectiveness bounds each rotor's thrust) or "disturbance" (a wrench estimated from the
prediction error enters the model).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from flightstack.model.m4 import AGILE, FAULT_TOLERANT, Limits

PROFILES = ("fault_tolerant", "agile")
FAULT_INFO = ("none", "effectiveness", "disturbance")


@dataclass(frozen=True)
class Weights:
    """Diagonal cost weights, in SI units of the ROM state and input."""

    pos_xy: float = 20.0
    pos_z: float = 200.0
    roll_pitch: float = 400.0
    yaw: float = 30.0
    joint_angle: float = 2.0
    vel_xy: float = 8.0
    vel_z: float = 30.0
    rate_roll_pitch: float = 10.0
    rate_yaw: float = 8.0
    joint_rate: float = 0.05
    thrust: float = 0.02  # on T - T_hover, per N^2
    joint_acc: float = 2e-4
    terminal_scale: float = 4.0


@dataclass(frozen=True)
class NmpcConfig:
    articulation: str = "full"
    profile: str = "fault_tolerant"
    N: int = 20
    dt_s: float = 0.05
    limits: Limits = FAULT_TOLERANT
    weights: Weights = field(default_factory=Weights)
    weights_scale: float = 1.0
    soft_weight: float = 1e5  # quadratic slack penalty on the state constraints
    # Soft bound on each body-rate axis (0 = none): a plan that rights a tilt after a loss
    # must not do it by spinning up yaw on the rotors' reaction torque.
    rate_max_rad_s: float = 0.0
    fault_info: str = "effectiveness"
    # Integral action on top of "effectiveness": a disturbance wrench estimated from the
    # prediction error absorbs what a stale or biased effectiveness estimate misses.
    disturbance_observer: bool = False
    # Nominal joint angles the cost pulls toward: just inside the lower stop, so hover does
    # not sit on a (degenerate) joint-limit constraint.
    posture_ref_rad: float = 0.05
    rk4_substeps: int = 1
    # The ROM predicts body and rotor drag in still air (flightstack.model.drag); off here (the
    # thesis ROM), on in the flight stack (M4_NMPC_DRAG).
    rom_drag: bool = False
    max_qp_iter: int = 12
    # Levenberg-Marquardt proximal weights on the SQP step (x, u): without them the full-step
    # Gauss-Newton iteration can 2-cycle on this non-convex problem; they leave its fixed
    # points (the NLP's KKT points) unchanged.
    prox_x: float = 0.3
    prox_u: float = 0.03
    # An RTI step that moves the planned attitude more than this is redone with a stronger
    # proximal term (the linearisation is not trusted that far).
    max_step_rad: float = 0.8
    dead_rotor_eta: float = 0.05  # below this estimated effectiveness a rotor is planned at 0
    # A solve slower than this (wall clock) is treated as failed; 0 = off (keeps lockstep runs
    # deterministic).
    deadline_us: int = 0

    def __post_init__(self) -> None:
        if self.articulation not in ("full", "sagittal"):
            raise ValueError(f"articulation must be 'full' or 'sagittal', got {self.articulation!r}")
        if self.profile not in PROFILES:
            raise ValueError(f"profile must be one of {PROFILES}, got {self.profile!r}")
        if self.fault_info not in FAULT_INFO:
            raise ValueError(f"fault_info must be one of {FAULT_INFO}, got {self.fault_info!r}")
        if not (self.N >= 1 and self.dt_s > 0 and math.isfinite(self.dt_s)):
            raise ValueError(f"horizon N={self.N}, dt={self.dt_s} is not valid")

    @property
    def horizon_s(self) -> float:
        return self.N * self.dt_s

    @property
    def yaw_free(self) -> bool:
        return self.articulation == "sagittal"

    def with_(self, **kw) -> "NmpcConfig":
        return replace(self, **kw)


def fault_tolerant(articulation: str = "full", **kw) -> NmpcConfig:
    w = Weights()
    if articulation == "sagittal":
        w = replace(w, yaw=0.0, rate_yaw=0.0)  # thesis: no cost or constraint on yaw
    return NmpcConfig(articulation=articulation, profile="fault_tolerant", limits=FAULT_TOLERANT,
                      weights=w, **kw)


def agile(articulation: str = "full", **kw) -> NmpcConfig:
    # Roll/pitch 80 and yaw 120 (SITL agile turns at 27-30 m/s^2 lateral): with roll/pitch 20
    # the body banked and pitched 35-45 deg together, which swung the ZYX heading 8-11 deg;
    # held flatter, the rotors tilt instead and the heading stays within 2-4 deg.
    w = Weights(pos_xy=60.0, pos_z=200.0, roll_pitch=80.0, yaw=120.0, joint_angle=0.5,
                vel_xy=30.0, vel_z=40.0, rate_roll_pitch=4.0, rate_yaw=12.0, joint_rate=0.02,
                thrust=0.005, joint_acc=1e-4, terminal_scale=4.0)
    if articulation == "sagittal":
        w = replace(w, yaw=0.0, rate_yaw=0.0)
    # The reference arrives collocated from the current state (the navigator does it in the
    # agile configuration, M4_TRAJ_COLLOC); the NMPC flies it as given.
    return NmpcConfig(articulation=articulation, profile="agile", limits=AGILE, weights=w, **kw)


def thesis_baseline(articulation: str = "full", **kw) -> NmpcConfig:
    """The thesis' own set-up: horizon 5 x 0.1 s (solved by IPOPT at 10 Hz)."""
    return fault_tolerant(articulation, N=5, dt_s=0.1, **kw)


def make(profile: str = "fault_tolerant", articulation: str = "full", **kw) -> NmpcConfig:
    if profile == "fault_tolerant":
        return fault_tolerant(articulation, **kw)
    if profile == "agile":
        return agile(articulation, **kw)
    raise ValueError(f"profile must be one of {PROFILES}, got {profile!r}")
