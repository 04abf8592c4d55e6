"""Flies a scenario through the real stack, the way a ground station would (run_scenario),
and one campaign case (run_case).

The harness only publishes what a GCS could send (a mission, ARM, NAV_TAKEOFF,
INJECT_FAILURE) and reads ground truth for the metrics. Scenario time t = 0 is take-off
complete: the robot holds the take-off altitude.
"""
from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import replace

import numpy as np

from flightstack import mav_enums as mav
from flightstack.lib.rotation import tilt_rad
from flightstack.topics import ArmingState, MissionResult, VehicleStatus
from sitl.scenarios import metrics as metrics_mod
from sitl.scenarios.plan import build_plan
from sitl.scenarios.recorder import FlightRecorder
from sitl.scenarios.run_folder import public, write_run_folder, write_trace
from sitl.scenarios.scenario import PROGRESSIVE_STEP_S
from sitl.scenarios.schema import Scenario, apply_overrides, load


def resolve_faults(scn: Scenario, rng: np.random.Generator) -> list:
    out = []
    for f in scn.faults:
        if f.time_window_s is not None:
            t = float(rng.uniform(*f.time_window_s))
        else:
            t = f.time_s
        if f.progressive:  # thirds of the final loss, PROGRESSIVE_STEP_S apart
            out += [(t + k * PROGRESSIVE_STEP_S, replace(f, lost_fraction=f.lost_fraction * (k + 1) / 3))
                    for k in range(3)]
        else:
            out.append((t, f))
    return out


class _Progress:
    def __init__(self, name: str, total_s: float, enabled: bool):
        self.name, self.total, self.enabled = name, total_s, enabled
        self.last = 0.0

    def __call__(self, t_s: float, phase: str) -> None:
        now = time.monotonic()
        if self.enabled and now - self.last > 1.0:
            self.last = now
            print(f"\r  {self.name}: {phase} t = {t_s:6.1f} / {self.total:.0f} s", end="", file=sys.stderr, flush=True)

    def done(self) -> None:
        if self.enabled:
            print("\r" + " " * 60 + "\r", end="", file=sys.stderr, flush=True)


def run_scenario(scn: Scenario, out_dir: str | None = None, progress: bool = False,
                 animate: bool = False, write_logs: bool = True, profile: bool = False,
                 on_sim=None, view: bool = False, record_view: bool = True) -> dict:
    """Fly one scenario; returns its metrics (and writes the run folder if out_dir).

    profile=True adds the per-module CPU breakdown; on_sim(sim) is called once the
    simulation exists (the stack bench attaches a MAVLink endpoint there). The 3-D view:
    flight.rrd in the run folder unless record_view=False; view=True also streams it live."""
    from sitl.sim import SimOptions, Simulation

    if out_dir:
        os.makedirs(out_dir, exist_ok=True)
    # As MAVSDK flies PX4: take-off altitude through MIS_TAKEOFF_ALT, NAV_TAKEOFF without p7.
    params = {"SYS_FAILURE_EN": 1, "MIS_TAKEOFF_ALT": scn.takeoff_alt_m, **scn.params}
    opts = SimOptions(articulation=scn.articulation, config=scn.config, seed=scn.seed,
                      truth_state=scn.truth_state, noise_scale=scn.sensor_noise_scale,
                      wind_N=scn.wind_N, gust_std_m_s=scn.gust_std_m_s, aero=scn.aero,
                      battery_thrust_limit=scn.battery_limit, params=params, profile=profile,
                      journal_path=os.path.join(out_dir, "inputs.jsonl") if out_dir else None)
    sim = Simulation(opts)
    if on_sim is not None:
        on_sim(sim)
    rec = FlightRecorder()
    sim.bus.taps.append(rec)
    from sitl.viewer import attach as attach_view
    view_rec = attach_view(sim, out_dir if write_logs and record_view else None, live=view, name=scn.name)
    ulog = None
    if out_dir and write_logs:
        ulog = _start_ulog(sim, os.path.join(out_dir, "flight.ulg"), scn)
    prog = _Progress(scn.name, scn.duration_s, progress and sys.stderr.isatty())
    wall0 = time.perf_counter()
    try:
        plan = build_plan(scn, sim.projection)
        faults = resolve_faults(scn, sim.harness_rng)
        status = lambda: sim.bus.latest(VehicleStatus)  # noqa: E731
        if not sim.run_until(lambda: (s := status()) is not None and s.prearm_ok, 40.0):
            raise RuntimeError("the vehicle never became ready to arm (preflight checks failing)")
        if plan.items:
            sim.upload(plan.items)
            sim.run_for(0.1)
            sim.command(mav.DO_SET_MODE, mav.MODE_FLAG_CUSTOM_MODE_ENABLED, mav.MAIN_AUTO, mav.SUB_AUTO_MISSION)
            sim.run_for(0.1)
            sim.command(mav.COMPONENT_ARM_DISARM, 1.0)
        else:
            sim.command(mav.COMPONENT_ARM_DISARM, 1.0)
            sim.run_for(0.1)
            sim.command(mav.NAV_TAKEOFF)

        alt = plan.takeoff_alt_m if plan.takeoff_alt_m is not None else scn.takeoff_alt_m

        g = 0.5 * scn.gust_std_m_s  # in turbulence the vehicle never sits that still

        def airborne_at_alt():
            gt = rec.last_truth
            return gt is not None and abs(-gt.p_N[2] - alt) < 0.25 + g and abs(gt.v_N[2]) < 0.3 + g
        if not sim.run_until(airborne_at_alt, 30.0):
            raise RuntimeError(f"take-off to {alt} m did not complete within 30 s")
        t0_us = sim.now_us
        pending = sorted([(t, f) for t, f in faults if f.at_waypoint is None], key=lambda e: e[0])
        by_wp = {f.at_waypoint: f for _, f in faults if f.at_waypoint is not None}
        resolved: list[metrics_mod.ResolvedFault] = []
        end_us = t0_us + int(scn.duration_s * 1e6)
        landed_since = None
        while sim.now_us < end_us:
            t_s = (sim.now_us - t0_us) * 1e-6
            while pending and pending[0][0] <= t_s + 1e-9:
                tf, f = pending.pop(0)
                _inject(sim, f.rotor, f.lost_fraction)
                resolved.append(metrics_mod.ResolvedFault(t_s, f.rotor, f.lost_fraction))
            if by_wp:
                mr = sim.bus.latest(MissionResult)
                for wp_index, f in list(by_wp.items()):
                    seq = plan.wp_item_seq[wp_index - 1] if wp_index - 1 < len(plan.wp_item_seq) else None
                    if mr is not None and seq is not None and mr.seq_reached >= seq:
                        _inject(sim, f.rotor, f.lost_fraction)
                        resolved.append(metrics_mod.ResolvedFault(t_s, f.rotor, f.lost_fraction))
                        del by_wp[wp_index]
            sim.run_for(0.01)
            prog(t_s, "flying")
            gt = rec.last_truth
            if gt is not None and tilt_rad(gt.q_NB) > 2.5:
                sim.run_for(0.5)
                break  # upside down: the run is lost, stop wasting time
            if plan.goal_N is None and rec.mission_complete_t is not None and \
                    sim.now_us * 1e-6 - rec.mission_complete_t > 3.0:
                break  # a mission that does not land is over once it completes
            s = status()
            if plan.goal_N is not None and s is not None and s.arming_state == ArmingState.DISARMED and t_s > 1.0:
                landed_since = landed_since or sim.now_us
                if sim.now_us - landed_since > 1_000_000:
                    break
        prog.done()
        resolved.sort(key=lambda f: f.t_s)
        m = metrics_mod.compute(rec, scn, t0_us * 1e-6, resolved, plan.path_N, plan.goal_N,
                                plan.waypoints_N, metrics_mod.thrust_to_weight(sim.model),
                                plan.corner_N)
        m["t0_s"] = t0_us * 1e-6
        m["sim_time_s"] = sim.now_us * 1e-6
        m["wall_time_s"] = time.perf_counter() - wall0
        m["rtf"] = m["sim_time_s"] / max(m["wall_time_s"], 1e-9)
        if profile:
            m["breakdown"] = sim.stack.scheduler.breakdown()
    except RuntimeError as e:
        prog.done()
        m = {"scenario": scn.name, "seed": scn.seed, "passed": False, "crashed": False,
             "failures": [str(e)], "error": str(e)}
        resolved, plan = [], None
    finally:
        if ulog is not None:
            ulog.close()
        if view_rec is not None:
            view_rec.close()
    sim.close()
    if out_dir:
        m["run_dir"] = out_dir
        write_trace(out_dir, sim, rec)
        write_run_folder(out_dir, scn, m, rec, plan, resolved, animate)
    m["_recorder"] = rec
    m["_plan"] = plan
    return m


def _inject(sim, rotor: int, fraction: float) -> None:
    if fraction >= 0.999:
        sim.command(mav.INJECT_FAILURE, mav.FAILURE_UNIT_SYSTEM_MOTOR, mav.FAILURE_TYPE_OFF, rotor)
    elif fraction <= 0.0:
        sim.command(mav.INJECT_FAILURE, mav.FAILURE_UNIT_SYSTEM_MOTOR, mav.FAILURE_TYPE_OK, rotor)
    else:
        sim.command(mav.INJECT_FAILURE, mav.FAILURE_UNIT_SYSTEM_MOTOR, mav.FAILURE_TYPE_SLOW, rotor,
                    math.nan, fraction)


def _start_ulog(sim, path: str, scn: Scenario):
    from flightstack.logger.ulog_logger import UlogLogger
    lg = UlogLogger(path, sim.params, info={"sys_name": "M4", "scenario": scn.name, "seed": str(scn.seed)})
    lg.attach(sim.bus)
    return lg


def run_case(overrides: dict, seed: int) -> dict:
    """Campaign entry point: one scenario with overrides; 'scenario' names the base."""
    o = dict(overrides)
    base = o.pop("scenario", "stage2-hover")
    scn = apply_overrides(load(base), {**o, "seed": seed})
    m = run_scenario(scn, out_dir=None)
    return {k: v for k, v in public(m).items() if not isinstance(v, (list, dict))
            } | {"failures": "; ".join(m.get("failures", []))}


