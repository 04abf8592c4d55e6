"""The NMPC alone in closed loop on the pybullet plant: hover, optionally lose a rotor, record
per-tick states and solve times. What the NMPC tests fly and `m4 bench nmpc` times.

The NMPC flies on the true state; the plant gets NmpcPlan.T as motor commands (no mixer)
and the plan's joint accelerations.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from flightstack.lib.nmpc.controller import NmpcController, sample_reference
from flightstack.lib.rotation import quat_to_euler
from flightstack.lib.trajectory.collocation import collocate
from flightstack.model.m4 import NOMINAL, M4Model
from flightstack.topics import ReferenceTrajectory, VehicleState
from sitl.plant import Plant

HOVER_P_N = np.array([0.0, 0.0, -5.0])


def hover_reference(p_N=HOVER_P_N, yaw: float = 0.0) -> ReferenceTrajectory:
    return ReferenceTrajectory(0, np.array([0]), np.asarray(p_N, dtype=float)[None, :], np.zeros((1, 3)),
                               np.array([yaw]))


def vehicle_state(gt, now_us: int) -> VehicleState:
    return VehicleState(now_us, now_us, gt.p_N, gt.v_N, gt.q_NB, gt.w_B, phi=gt.phi, psi=gt.psi,
                        phi_rate=gt.phi_rate, psi_rate=gt.psi_rate)


def _commands(T_delivered: np.ndarray, eff: np.ndarray | None, dead_eta: float) -> np.ndarray:
    """Commands that deliver T on rotors of effectiveness eff (below dead_eta, the NMPC's dead
    rotor, it is asked for 0)."""
    if eff is None:
        return T_delivered
    e = np.clip(np.asarray(eff, dtype=float), 0.0, 1.0)
    return np.where(e >= dead_eta, T_delivered / np.where(e >= dead_eta, e, 1.0), 0.0)


@dataclass
class Flight:
    """Per-NMPC-tick records of one closed-loop flight."""

    t_s: list = field(default_factory=list)
    p_N: list = field(default_factory=list)
    euler: list = field(default_factory=list)
    w_B: list = field(default_factory=list)
    plans: list = field(default_factory=list)
    solve_ms: list = field(default_factory=list)

    def arrays(self) -> dict:
        return {"t_s": np.array(self.t_s), "p_N": np.array(self.p_N), "euler": np.array(self.euler),
                "w_B": np.array(self.w_B), "solve_ms": np.array(self.solve_ms)}


def closed_loop(controller: NmpcController, articulation: str = "full", rotor: int | None = 4,
                t_fault_s: float = 0.5, duration_s: float = 4.0, rate_hz: float = 100.0,
                lost_fraction: float = 1.0, tell_effectiveness: bool = True, model: M4Model = NOMINAL,
                shadows: tuple = (), shadow_every: int = 10, reference: ReferenceTrajectory | None = None,
                collocate_s: float | None = None, believed=None) -> Flight:
    """Hover at HOVER_P_N on the pybullet plant, lose `lost_fraction` of rotor `rotor`
    (1-based) at t_fault_s. The NMPC flies on the true state; the plant gets NmpcPlan.T (the
    delivered thrust planned) as motor commands, divided by the true effectiveness when the
    controller is told it (the rig's whole mixer), and the plan's joint accelerations. With tell_effectiveness the
    controller is given the true effectiveness (GroundTruth.effectiveness). `shadows` are
    extra controllers solving the same states every `shadow_every` ticks (timing only).
    collocate_s: hand the NMPC the reference collocated from the current state over that
    many seconds, every tick, as the navigator does in the agile configuration. believed(eff):
    the estimate the flight software holds instead of the truth (a stale one, say); the NMPC
    plans with it and the rig's commands divide by it, as the mixer does with its estimate."""
    ref = reference if reference is not None else hover_reference()
    dead_eta = controller.cfg.dead_rotor_eta
    flight = Flight()
    shadow_ms: list[list[float]] = [[] for _ in shadows]
    period = int(round(1000 / rate_hz))
    with Plant(model, articulation=articulation, dt_s=0.001) as plant:
        th = model.hover_thrust_N
        plant.reset(p_N=HOVER_P_N, on_ground=False, T_N=[th] * 4)
        plant.set_motor_thrusts([th] * 4)
        tick = 0
        for step in range(int(round(duration_s * 1000))):
            now_us = step * 1000
            if rotor is not None and step == int(round(t_fault_s * 1000)):
                eff = np.ones(4)
                eff[rotor - 1] = 1.0 - lost_fraction
                plant.set_effectiveness(eff)
            if step % period == 0:
                gt = plant.truth()
                st = vehicle_state(gt, now_us)
                eff = gt.effectiveness if tell_effectiveness else None
                if eff is not None and believed is not None:
                    eff = believed(eff)
                t0 = time.thread_time()
                tick_ref = ref if collocate_s is None else _collocated(ref, controller, gt, now_us, collocate_s)
                plan = controller.step(now_us, st, tick_ref, eff, True)
                flight.solve_ms.append(1e3 * (time.thread_time() - t0))
                if tick % shadow_every == 0:
                    for i, sh in enumerate(shadows):
                        t1 = time.thread_time()
                        sh.step(now_us, st, ref, eff, True)
                        shadow_ms[i].append(1e3 * (time.thread_time() - t1))
                tick += 1
                # the plan is delivered thrust; told an effectiveness, the rig commands by it
                plant.set_motor_thrusts(_commands(plan.T, eff, dead_eta))
                plant.set_joint_accelerations(plan.phi_acc, plan.psi_acc)
                flight.t_s.append(now_us * 1e-6)
                flight.p_N.append(np.array(gt.p_N))
                flight.euler.append(quat_to_euler(gt.q_NB))
                flight.w_B.append(np.array(gt.w_B))
                flight.plans.append(plan)
            plant.step()
    flight.shadow_ms = shadow_ms
    return flight


def _collocated(ref: ReferenceTrajectory, controller: NmpcController, gt, now_us: int,
                blend_s: float) -> ReferenceTrajectory:
    t_rel = controller.ocp.t_nodes
    t_us = now_us + np.round(1e6 * t_rel).astype(np.int64)
    h = sample_reference(ref, t_us)
    P, V, A = collocate(t_rel, h.p_N, h.v_N, np.zeros_like(h.p_N), gt.p_N, gt.v_N, blend_s=min(blend_s, t_rel[-1]))
    return ReferenceTrajectory(now_us, t_us, P, V, h.yaw, A)


def errors(flight: Flight, t_fault_s: float, p_ref=HOVER_P_N) -> dict:
    a = flight.arrays()
    after = a["t_s"] >= t_fault_s
    p, eul, w = a["p_N"][after], a["euler"][after], a["w_B"][after]
    return {
        "altitude_loss_m": float(max(0.0, (p[:, 2] - p_ref[2]).max())),
        "max_tilt_deg": float(np.degrees(np.abs(eul[:, :2]).max())),
        "max_pos_err_m": float(np.linalg.norm(p - p_ref, axis=1).max()),
        "rms_pos_err_m": float(np.sqrt(np.mean(np.sum((p - p_ref) ** 2, axis=1)))),
        "final_yaw_rate_rad_s": float(abs(w[-1, 2])),
    }
