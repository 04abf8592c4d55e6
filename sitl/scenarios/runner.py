"""Flies a scenario through the real stack, the way a ground station would.

The harness only publishes what a GCS could send (a mission, ARM, NAV_TAKEOFF,
INJECT_FAILURE) and reads ground truth for the metrics. Scenario time t = 0 is take-off
complete: the robot holds the take-off altitude.
"""
from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import dataclass

import numpy as np

from flightstack import mav_enums as mav
from flightstack.lib.geo import LocalProjection
from flightstack.lib.rotation import tilt_rad
from flightstack.topics import (MissionItem, MissionResult, VehicleStatus)
from sitl.scenarios import metrics as metrics_mod
from sitl.scenarios.recorder import FlightRecorder
from sitl.scenarios.schema import Scenario, ScenarioError, apply_overrides, load, parse_set_args


@dataclass
class Plan:
    items: tuple[MissionItem, ...]
    path_N: np.ndarray  # reference polyline for cross-track error
    waypoints_N: np.ndarray  # points whose closest approach is scored
    goal_N: np.ndarray | None  # landing goal (x, y), if the plan lands
    corner_N: np.ndarray | None = None
    wp_item_seq: tuple[int, ...] = ()  # mission seq of each scored waypoint
    takeoff_alt_m: float | None = None  # a mission file's own take-off altitude


def _item(seq, command, proj: LocalProjection | None = None, p_N=None, alt_rel=0.0, **params) -> MissionItem:
    x = y = 0
    frame = mav.FRAME_MISSION
    z = 0.0
    if p_N is not None:
        lat, lon, _ = proj.to_geo(p_N[0], p_N[1], 0.0)
        x, y = int(round(lat * 1e7)), int(round(lon * 1e7))
        frame, z = mav.FRAME_GLOBAL_RELATIVE_ALT_INT, float(alt_rel)
    return MissionItem(seq=seq, frame=frame, command=command, x=x, y=y, z=z,
                       current=1 if seq == 0 else 0, **params)


def build_plan(scn: Scenario, proj: LocalProjection) -> Plan:
    alt = scn.takeoff_alt_m
    start = np.array([0.0, 0.0, -alt])
    if scn.kind == "hover":
        return Plan(items=(), path_N=start[None, :], waypoints_N=np.zeros((0, 3)), goal_N=None)
    items: list[MissionItem] = [_item(0, mav.NAV_TAKEOFF, proj, start, alt)]
    if scn.kind == "waypoints":
        w = scn.waypoints
        pts = np.array(w.points_N, dtype=float)
        items.append(_item(1, mav.DO_CHANGE_SPEED, param1=1.0, param2=w.speed_m_s, param3=-1.0))
        seqs = []
        for p in pts:
            seqs.append(len(items))
            items.append(_item(len(items), mav.NAV_WAYPOINT, proj, p, -p[2],
                               param1=w.hold_s, param2=w.acceptance_m))
        goal = None
        path = np.vstack([start, pts])
        if w.land:
            items.append(_item(len(items), mav.NAV_LAND, proj, pts[-1], 0.0))
            goal = pts[-1].copy()
            path = np.vstack([path, [pts[-1][0], pts[-1][1], 0.0]])
        return Plan(tuple(items), path, pts, goal, wp_item_seq=tuple(seqs))
    if scn.kind == "turn":
        tr = scn.turn
        corner = start + np.array([tr.entry_m, 0.0, 0.0])
        th = math.radians(tr.angle_deg)
        end = corner + tr.exit_m * np.array([math.cos(th), math.sin(th), 0.0])
        items.append(_item(1, mav.DO_CHANGE_SPEED, param1=1.0, param2=tr.speed_m_s, param3=-1.0))
        items.append(_item(2, mav.NAV_WAYPOINT, proj, corner, alt, param2=tr.acceptance_m))
        items.append(_item(3, mav.NAV_WAYPOINT, proj, end, alt, param2=1.0))
        return Plan(tuple(items), np.vstack([start, corner, end]), np.zeros((0, 3)), None,
                    corner_N=corner)
    if scn.kind == "mission":
        from flightstack.lib.mission_files import read_mission_file
        plan = read_mission_file(scn.mission_file)
        items = tuple(plan.mission)
        pts = []
        for it in items:
            if it.frame in mav.GLOBAL_FRAMES and it.command in (mav.NAV_WAYPOINT, mav.NAV_TAKEOFF, mav.NAV_LAND):
                x, y, _ = proj.to_ned(it.x * 1e-7, it.y * 1e-7, proj.ref_alt_m)
                z = -it.z if it.frame in mav.RELATIVE_FRAMES else proj.ref_alt_m - it.z
                pts.append([x, y, 0.0 if it.command == mav.NAV_LAND else z])
        wps = np.array([p for p, it in zip(pts, items) if it.command == mav.NAV_WAYPOINT]) if pts else np.zeros((0, 3))
        lands = [it for it in items if it.command == mav.NAV_LAND]
        goal = np.array(pts[-1]) if lands and pts else None
        if items and items[-1].command == mav.NAV_RETURN_TO_LAUNCH:
            goal = np.zeros(3)  # RTL lands at home, where it armed
        tko = next((it for it in items if it.command == mav.NAV_TAKEOFF), None)
        tko_alt = None
        if tko is not None:
            tko_alt = tko.z if tko.frame in mav.RELATIVE_FRAMES else tko.z - proj.ref_alt_m
            start = np.array([0.0, 0.0, -tko_alt])
        return Plan(items, np.vstack([start, np.array(pts)]) if pts else start[None, :],
                    wps.reshape(-1, 3), goal, takeoff_alt_m=tko_alt)
    raise ScenarioError(f"{scn.source}: scenario.kind {scn.kind!r} is not flyable")


def resolve_faults(scn: Scenario, rng: np.random.Generator) -> list:
    out = []
    for f in scn.faults:
        if f.time_window_s is not None:
            t = float(rng.uniform(*f.time_window_s))
        else:
            t = f.time_s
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
                      wind_N=scn.wind_N, gust_std_m_s=scn.gust_std_m_s, aero=scn.aero, params=params, profile=profile,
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

        def airborne_at_alt():
            gt = rec.last_truth
            return gt is not None and abs(-gt.p_N[2] - alt) < 0.25 and abs(gt.v_N[2]) < 0.3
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
            if plan.goal_N is not None and s is not None and int(s.arming_state) == 1 and t_s > 1.0:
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
        write_trace(out_dir, sim, rec)
        _write_run_folder(out_dir, scn, m, rec, plan, resolved, animate)
    m["_recorder"] = rec
    m["_plan"] = plan
    return m


def write_trace(out_dir: str, sim, rec: FlightRecorder) -> None:
    """sim.json (how to rebuild the simulation) and truth.npz (float64 ground truth at the
    recorder's rate) beside the logs: what `m4 replay` needs to re-fly and compare. The
    parameters are the ones the run started with; later changes are in the journal."""
    o = sim.opts.to_dict()
    o.update(params=sim.start_params, param_file=None, storage_dir=None, journal_path=None)
    with open(os.path.join(out_dir, "sim.json"), "w") as f:
        json.dump({"options": o, "end_us": sim.now_us}, f, indent=1)
    t, X = rec.truth.arrays()
    np.savez(os.path.join(out_dir, "truth.npz"), t=t, X=X)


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


def _write_run_folder(out_dir, scn, m, rec, plan, resolved, animate) -> None:
    import tomli_w

    from sitl.scenarios.schema import to_toml_dict
    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, "scenario.toml"), "wb") as f:
        tomli_w.dump(to_toml_dict(scn), f)
    plots = []
    if plan is not None and rec.truth.rows:
        from sitl.scenarios.plots import render
        plots = render(rec, m.get("t0_s", 0.0), plan.path_N, resolved, out_dir, scn.name)
        if animate:
            try:
                from sitl.scenarios.animation import render_gif
                plots.append(render_gif(rec, os.path.join(out_dir, "animation.gif"), scn.articulation))
            except Exception as e:  # an animation is a nicety; never fail the run for it
                m.setdefault("warnings", []).append(f"animation skipped: {e}")
    m["plots"] = plots
    with open(os.path.join(out_dir, "metrics.json"), "w") as f:
        json.dump({k: v for k, v in m.items() if not k.startswith("_")}, f, indent=1, default=_json_default)


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def new_run_dir(root: str, name: str) -> str:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = os.path.join(root, f"{name}-{stamp}")
    path, k = base, 1
    while os.path.exists(path):
        k += 1
        path = f"{base}-{k}"
    os.makedirs(path)
    latest = os.path.join(root, "latest")
    try:
        if os.path.islink(latest) or os.path.exists(latest):
            os.remove(latest)
        os.symlink(os.path.basename(path), latest)
    except OSError:
        pass
    return path


# ---- command line -----------------------------------------------------------------------
_COLUMNS = (  # header, width, metric key or function, format
    ("scenario", 22, "scenario", "{}"),
    ("result", 10, lambda m: {True: "PASS", False: "FAIL"}.get(m.get("passed"), "UNCHECKED"), "{}"),
    ("tilt deg", 9, lambda m: m.get("max_tilt_after_fault_deg") if m.get("faults") else m.get("max_tilt_deg"), "{:.1f}"),
    ("xtrack m", 9, "cross_track_peak_m", "{:.2f}"),
    ("wp m", 6, lambda m: max(m["waypoint_errors_m"]) if m.get("waypoint_errors_m") else None, "{:.2f}"),
    ("land m", 7, "final_pos_err_m", "{:.2f}"),
    ("yaw-rec s", 10, "yaw_rate_recovery_s", "{:.2f}"),
    ("detect ms", 10, lambda m: _detections_ms(m.get("faults") or []), "{}"),
    ("turn v_min", 11, "turn_min_speed_m_s", "{:.1f}"),
    ("nmpc ms med/p99", 16, lambda m: (m.get("nmpc_solve_ms") or {}).get("median") and
     "{:.2f}/{:.2f}".format(m["nmpc_solve_ms"]["median"], m["nmpc_solve_ms"]["p99"]), "{}"),
    ("ekf pos m", 10, lambda m: (m.get("estimator") or {}).get("pos_rms_m"), "{:.3f}"),
    ("rtf", 5, "rtf", "{:.1f}"),
)


def _detections_ms(faults: list[dict]) -> str | None:
    """Each fault's detection time in ms ('-' never detected), e.g. '8/130/6'."""
    if not faults:
        return None
    return "/".join("-" if f.get("detection_s") is None else f"{1000 * f['detection_s']:.0f}" for f in faults)


def summary_header() -> str:
    return "".join(h.ljust(w) for h, w, _, _ in _COLUMNS)


def _summary_row(m: dict) -> str:
    cells = []
    for _, w, key, fmt in _COLUMNS:
        v = key(m) if callable(key) else m.get(key)
        cells.append(("-" if v is None else fmt.format(v)).ljust(w))
    return "".join(cells)


def run_scenarios_cli(name: str, sets: list[str], seed: int | None, json_out: bool, out_root: str,
                      animate: bool = False, demo: bool = False, view: bool = False) -> int:
    from sitl.scenarios.schema import builtin_names
    names = builtin_names() if name == "all" else [name]
    overrides = parse_set_args(sets)
    if seed is not None:
        overrides["seed"] = seed
    scenarios = [apply_overrides(load(n), overrides) for n in names]  # all refused before any flies
    results = []
    turn_runs = []
    if not json_out:
        print(summary_header())
    for scn in scenarios:
        out_dir = new_run_dir(out_root, scn.name)
        m = run_scenario(scn, out_dir=out_dir, progress=not json_out, animate=animate, view=view)
        m["run_dir"] = out_dir
        with open(os.path.join(out_dir, "metrics.json"), "w") as f:
            json.dump({k: v for k, v in m.items() if not k.startswith("_")}, f, indent=1, default=_json_default)
        if scn.kind == "turn" and m.get("_plan") is not None:
            turn_runs.append((scn.name, m["_recorder"], m.get("t0_s", 0.0), m["_plan"].path_N))
        results.append(m)
        if not json_out:
            print(_summary_row(m))
            for why in m.get("failures", []):
                print(f"    fail: {why}")
    if len(turn_runs) > 1:
        from sitl.scenarios.plots import turn_overlay
        turn_overlay(turn_runs, os.path.join(out_root, "turns-overlay.png"))
    clean = [{k: v for k, v in m.items() if not k.startswith("_")} for m in results]
    if json_out:
        print(json.dumps(clean[0] if len(clean) == 1 else clean, default=_json_default))
    else:
        for m in results:
            print(f"  {m['scenario']}: {m['run_dir']}  (metrics.json, " + ", ".join(
                os.path.basename(p) for p in m.get("plots", [])) + ")")
        if demo:
            print("demo: stage2-waypoints flown on the EKF estimate with sensor noise; "
                  "rotor 4 lost 33 % at 12 s, 66 % at 16 s, 100 % at 18 s.")
    failed = [m["scenario"] for m in results if not m.get("passed")]
    if failed:
        print(f"m4 scenario: {len(failed)} of {len(results)} failed their pass criteria: {', '.join(failed)}",
              file=sys.stderr)
        return 1
    return 0


def run_case(overrides: dict, seed: int) -> dict:
    """Campaign entry point: one scenario with overrides; 'scenario' names the base."""
    o = dict(overrides)
    base = o.pop("scenario", "stage2-hover")
    scn = apply_overrides(load(base), {**o, "seed": seed})
    m = run_scenario(scn, out_dir=None)
    return {k: v for k, v in m.items() if not k.startswith("_") and not isinstance(v, (list, dict))
            } | {"failures": "; ".join(m.get("failures", []))}


# What a user expects of any flight when they gave no criteria: it did not crash, it stayed
# upright and did not tumble (after a fault, if there was one), and, if it aims to land (a
# LAND item or a final RTL), it landed within 1 m of where it aimed.
FLY_DEFAULT_CRITERIA = {"no_crash": True, "max_tilt_after_fault_deg": 20.0, "max_body_rate_dps": 200.0}
FLY_LAND_TOL_M = 1.0


def fly_criteria(mission_file: str) -> dict:
    from flightstack.lib.mission_files import read_mission_file
    items = read_mission_file(mission_file).mission
    lands = any(it.command == mav.NAV_LAND for it in items) or \
        (items and items[-1].command == mav.NAV_RETURN_TO_LAUNCH)
    return {**FLY_DEFAULT_CRITERIA, **({"land_tol_m": FLY_LAND_TOL_M} if lands else {})}


def fly_mission(mission: str, faults: list[str], speed: float, articulation: str | None, seed: int | None,
                params: dict, out_root: str, truth_state: bool, json_out: bool) -> int:
    """`m4 fly MISSION`: a mission file flown to its end, faults as ROTOR@TIME[:FRACTION]."""
    from sitl.scenarios.schema import parse
    fl = []
    for spec in faults:
        try:
            rotor_s, rest = spec.split("@", 1)
            t_s, _, frac = rest.partition(":")
            fl.append({"rotor": int(rotor_s), "time_s": float(t_s), "lost_fraction": float(frac or 1.0)})
        except ValueError:
            raise ScenarioError(f"--fault {spec!r}: expected ROTOR@TIME[:FRACTION], e.g. 4@12 or 2@8:0.5") from None
    name = os.path.splitext(os.path.basename(mission))[0]
    data = {"scenario": {"name": name, "kind": "mission", "duration_s": 600.0,
                         "articulation": articulation or "full", "seed": seed or 0,
                         "truth_state": truth_state},
            "mission": {"file": os.path.abspath(mission)}, "fault": fl,
            "params": params, "pass": fly_criteria(mission)}
    scn = parse(data, f"m4 fly {mission}")
    out_dir = new_run_dir(out_root, name)
    m = run_scenario(scn, out_dir=out_dir, progress=not json_out)
    m["run_dir"] = out_dir
    if json_out:
        print(json.dumps({k: v for k, v in m.items() if not k.startswith("_")}, default=_json_default))
    else:
        print(summary_header())
        print(_summary_row(m))
        for why in m.get("failures", []):
            print(f"    fail: {why}")
        print("  checked: " + (", ".join(m.get("checked", [])) or "nothing"))
        print(f"  run folder: {out_dir}")
    return 0 if m.get("passed") is not False else 1
