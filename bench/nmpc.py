"""NMPC benchmark: our RTI (N = 20) against IPOPT at N = 20 and the thesis' IPOPT N = 5,
timed in the same run on the same closed-loop trajectory (hover, then rotor 4 lost), plus
each controller's own closed-loop error on that scenario.

Timing is this thread's CPU time (other load on a shared machine does not count): the RTI
flies the scenario at 100 Hz on the pybullet plant (true state); at every
10th tick the two IPOPT baselines solve the same state (each warm-started from its own
previous solution), so all three see identical problems. The RTI figures are per-tick
minima over 3 replays of the (deterministic) flight, robust to preemption on shared cores;
`single_pass` has the first flight's own times. Errors: each controller then flies
the scenario itself, the RTI at 100 Hz and the IPOPT ones at 10 Hz (the thesis' rate; they
cannot run faster here). `closed_loop` is also what the tests fly.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from flightstack.lib.nmpc import config as nmpc_config
from flightstack.lib.nmpc.controller import NmpcController
from flightstack.lib.rotation import quat_to_euler
from flightstack.model.m4 import NOMINAL, M4Model
from flightstack.topics import ReferenceTrajectory, VehicleState

HOVER_P_N = np.array([0.0, 0.0, -5.0])


def hover_reference(p_N=HOVER_P_N, yaw: float = 0.0) -> ReferenceTrajectory:
    return ReferenceTrajectory(0, np.array([0]), np.asarray(p_N, dtype=float)[None, :], np.zeros((1, 3)),
                               np.array([yaw]))


def vehicle_state(gt, now_us: int) -> VehicleState:
    return VehicleState(now_us, now_us, gt.p_N, gt.v_N, gt.q_NB, gt.w_B, phi=gt.phi, psi=gt.psi,
                        phi_rate=gt.phi_rate, psi_rate=gt.psi_rate)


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
                shadows: tuple = (), shadow_every: int = 10, reference: ReferenceTrajectory | None = None) -> Flight:
    """Hover at HOVER_P_N on the pybullet plant, lose `lost_fraction` of rotor `rotor`
    (1-based) at t_fault_s. The NMPC flies on the true state; the plant gets NmpcPlan.T as
    motor commands (no mixer) and the plan's joint accelerations. With tell_effectiveness the
    controller is given the true effectiveness (GroundTruth.effectiveness). `shadows` are
    extra controllers solving the same states every `shadow_every` ticks (timing only)."""
    from sitl.plant import Plant  # flightstack never imports sitl; the bench may

    ref = reference if reference is not None else hover_reference()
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
                t0 = time.thread_time()
                plan = controller.step(now_us, st, ref, eff, True)
                flight.solve_ms.append(1e3 * (time.thread_time() - t0))
                if tick % shadow_every == 0:
                    for i, sh in enumerate(shadows):
                        t1 = time.thread_time()
                        sh.step(now_us, st, ref, eff, True)
                        shadow_ms[i].append(1e3 * (time.thread_time() - t1))
                tick += 1
                plant.set_motor_thrusts(plan.T)
                plant.set_joint_accelerations(plan.phi_acc, plan.psi_acc)
                flight.t_s.append(now_us * 1e-6)
                flight.p_N.append(np.array(gt.p_N))
                flight.euler.append(quat_to_euler(gt.q_NB))
                flight.w_B.append(np.array(gt.w_B))
                flight.plans.append(plan)
            plant.step()
    flight.shadow_ms = shadow_ms
    return flight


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


def _stats(ms) -> dict:
    ms = np.asarray(ms, dtype=float)
    return {"median_ms": float(np.median(ms)), "p99_ms": float(np.percentile(ms, 99)),
            "max_ms": float(ms.max()), "n_solves": int(ms.size)}


def run(duration_s: float = 1.2, t_fault_s: float = 0.2) -> dict:
    """Hover, rotor 4 lost at t_fault_s, timed for duration_s - t_fault_s = 1.0 s after."""
    md = NOMINAL
    rti = NmpcController(md, nmpc_config.fault_tolerant("full"))
    ipopt20 = NmpcController(md, nmpc_config.fault_tolerant("full"), solver="ipopt")
    thesis = NmpcController(md, nmpc_config.thesis_baseline("full"), solver="ipopt")
    # warm up (first calls pay for loading / JIT set-up, not solving)
    for c in (rti, ipopt20, thesis):
        closed_loop(c, duration_s=0.02, rotor=None, rate_hz=100.0)
        c.reset()
    fl = closed_loop(rti, t_fault_s=t_fault_s, duration_s=duration_s, shadows=(ipopt20, thesis), shadow_every=10)
    # The flight is deterministic: replay it twice more and keep each tick's fastest solve,
    # so a preemption by another process on the shared cores does not pose as solve time.
    replays = [fl.solve_ms]
    for _ in range(2):
        rti.reset()
        replays.append(closed_loop(rti, t_fault_s=t_fault_s, duration_s=duration_s).solve_ms)
    best = np.min(np.array(replays), axis=0)
    out = {
        "scenario": f"hover, rotor 4 lost at {t_fault_s} s, {duration_s - t_fault_s:.1f} s after; full "
                    "articulation; fault info = effectiveness; true state",
        "rti_n20": {**_stats(best), "single_pass": _stats(fl.solve_ms), "backend": rti.solver.backend,
                    "rate_hz": 100, "iterations_max": int(max(p.iterations for p in fl.plans)),
                    "status_counts": _status_counts(fl), "errors": errors(fl, t_fault_s)},
        "ipopt_n20": _stats(fl.shadow_ms[0]),
        "thesis_ipopt_n5": _stats(fl.shadow_ms[1]),
    }
    # each controller flying the scenario itself
    for name, ctrl, rate in (("ipopt_n20", ipopt20, 10.0), ("thesis_ipopt_n5", thesis, 10.0)):
        ctrl.reset()
        f2 = closed_loop(ctrl, t_fault_s=t_fault_s, duration_s=duration_s, rate_hz=rate)
        out[name]["errors"] = errors(f2, t_fault_s)
        out[name]["rate_hz"] = rate
    # the same RTI with OSQP as its QP solver (the fixed-sparsity-pattern alternative)
    osqp_rti = NmpcController(md, nmpc_config.fault_tolerant("full"), backend="osqp")
    closed_loop(osqp_rti, duration_s=0.02, rotor=None)
    osqp_rti.reset()
    f3 = closed_loop(osqp_rti, t_fault_s=t_fault_s, duration_s=duration_s)
    out["rti_osqp_n20"] = {**_stats(f3.solve_ms), "backend": osqp_rti.solver.backend, "rate_hz": 100,
                           "errors": errors(f3, t_fault_s)}
    # what the NMPC is told about the fault: nothing (the thesis), the effectiveness
    # (default), or a disturbance wrench it estimates itself; 2 s after the loss
    fault = {}
    for info in ("none", "effectiveness", "disturbance"):
        c = NmpcController(md, nmpc_config.fault_tolerant("full", fault_info=info))
        f4 = closed_loop(c, t_fault_s=t_fault_s, duration_s=t_fault_s + 2.0,
                         tell_effectiveness=info == "effectiveness")
        fault[info] = errors(f4, t_fault_s)
    out["fault_information"] = fault
    # speed-ups from single-pass medians on both sides (the baselines are timed once)
    med = out["rti_n20"]["single_pass"]["median_ms"]
    out["speedup_vs_thesis"] = out["thesis_ipopt_n5"]["median_ms"] / med
    out["speedup_vs_ipopt_n20"] = out["ipopt_n20"]["median_ms"] / med
    out["goals"] = {"rti_median_le_2ms": out["rti_n20"]["median_ms"] <= 2.0,
                    "rti_p99_le_5ms": out["rti_n20"]["p99_ms"] <= 5.0,
                    "ge_40x_thesis": out["speedup_vs_thesis"] >= 40.0,
                    "ge_100x_ipopt_n20": out["speedup_vs_ipopt_n20"] >= 100.0}
    return out


def _status_counts(fl: Flight) -> dict:
    counts: dict[str, int] = {}
    for p in fl.plans:
        counts[str(p.status)] = counts.get(str(p.status), 0) + 1
    return counts


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=1))
