"""`m4 replay LOG`: re-fly a recorded run and report how far the replay strays from it.

A run folder (or its flight.ulg / inputs.jsonl) is re-flown from its seed and options
(sim.json) with every journalled input injected at the same simulated time; the lockstep
makes the replay identical to the last bit, and the report says so (largest difference in
position, velocity, attitude and body rates). A scenario run is scored and plotted again.

A .tlog recorded by a ground station (e.g. MAVProxy) is replayed from the ground station's
messages in it: its mission upload, and its commands at the same times relative to the
first message.
"""
from __future__ import annotations

import json
import os
import sys

import numpy as np

from sitl import journal


class ReplayError(ValueError):
    pass


class JournalInjector:
    """Edge hook publishing each journalled input when the simulation reaches its time."""

    def __init__(self, sim, entries: list[dict]):
        self.sim = sim
        self.entries = entries
        self.k = 0

    def __call__(self, now_us: int) -> None:
        e = self.entries
        while self.k < len(e) and e[self.k]["t_us"] <= now_us:
            rec = e[self.k]
            self.k += 1
            if "topic" in rec:
                self.sim.bus.publish(rec["msg"])
            else:
                self.sim.params.set(rec["param"], rec["value"])


def _run_folder(path: str) -> str:
    path = os.path.realpath(path)  # runs/latest moves once the replay folder exists
    folder = path if os.path.isdir(path) else os.path.dirname(path)
    if not os.path.exists(os.path.join(folder, "sim.json")):
        raise ReplayError(f"{path}: not a run folder (no sim.json beside it); "
                          "give a run folder, its flight.ulg, or a .tlog")
    return folder


def replay_folder(folder: str, out_dir: str | None) -> dict:
    from sitl.scenarios.recorder import FlightRecorder
    from sitl.scenarios.run_folder import read_truth, write_trace
    from sitl.sim import SimOptions, Simulation

    if out_dir:
        os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(folder, "sim.json")) as f:
        meta = json.load(f)
    o = dict(meta["options"])
    o["wind_N"] = tuple(o.get("wind_N", (0, 0, 0)))
    o.setdefault("aero", False)  # run folders from before the plant had aerodynamics
    o.setdefault("battery_thrust_limit", True)  # ... and from when aero always had the battery limit
    if o.get("drag_coeff") is None:
        o["drag_coeff"] = 0.02 if any(o["wind_N"]) else 0.0
    o["journal_path"] = os.path.join(out_dir, "inputs.jsonl") if out_dir else None
    # As fast as possible, but the flight's SIM_SPEED kept: timeouts scale with it.
    o["params"] = {"SIM_SPEED": o.get("speed", 0.0), **o.get("params", {})}
    o["speed"] = 0.0
    opts = SimOptions(**o)
    entries = list(journal.read(os.path.join(folder, "inputs.jsonl")))
    sim = Simulation(opts)
    rec = FlightRecorder()
    sim.bus.taps.append(rec)
    from sitl.viewer import attach as attach_view
    view_rec = attach_view(sim, out_dir, name=f"replay of {os.path.basename(folder.rstrip('/'))}")
    sim.runner.edge = JournalInjector(sim, entries)
    sim.runner.edge_period_us = 1  # every tick: inputs land at their exact microsecond
    sim.run_for((meta["end_us"] - sim.now_us) * 1e-6)
    if view_rec is not None:
        view_rec.close()
    sim.close()
    if out_dir:
        write_trace(out_dir, sim, rec)
    t_old, X_old = read_truth(folder)
    t_new, X_new = rec.truth.arrays()
    n = min(len(t_old), len(t_new))
    report = {"original": folder, "replay": out_dir, "samples": int(n),
              "inputs_replayed": len(entries)}
    if n == 0:
        raise ReplayError(f"{folder}: the original run recorded no ground truth")
    d = np.abs(X_old[:n] - X_new[:n])
    report["time_match"] = bool(np.array_equal(t_old[:n], t_new[:n]))
    report["max_diff"] = {"position_m": float(d[:, 0:3].max()), "velocity_m_s": float(d[:, 3:6].max()),
                          "euler_rad": float(d[:, 6:9].max()), "body_rate_rad_s": float(d[:, 9:12].max()),
                          "any": float(d.max())}
    report["bit_identical"] = bool(report["time_match"] and d.max() == 0.0 and len(t_old) == len(t_new))
    report["_recorder"] = rec
    return report


def replay_cli(log: str, out_root: str = "runs", json_out: bool = False) -> int:
    from sitl.scenarios.run_folder import new_run_dir, public
    if log.endswith(".tlog"):
        from sitl.tlog_replay import replay_tlog
        report = replay_tlog(log, out_root)
    else:
        folder = _run_folder(log)
        out_dir = new_run_dir(out_root, os.path.basename(folder.rstrip("/")) + "-replay")
        report = replay_folder(folder, out_dir)
        _rescore(folder, out_dir, report)
    clean = public(report)
    if json_out:
        print(json.dumps(clean))
    elif log.endswith(".tlog"):
        print(f"replay of {log}: {clean['inputs_replayed']} ground-station messages re-sent; mission "
              f"{'completed' if clean['mission_complete'] else 'did NOT complete'}, items reached "
              f"{clean['reached']} (original: {clean['original_reached']})")
        print(f"  replay folder: {clean['replay']}")
    else:
        md = clean.get("max_diff", {})
        print(f"replay of {clean.get('original')}: {clean.get('inputs_replayed', 0)} inputs re-injected; "
              f"{'bit-identical' if clean.get('bit_identical') else 'DIFFERS'} "
              f"(largest difference: position {md.get('position_m', float('nan')):.3g} m, "
              f"attitude {md.get('euler_rad', float('nan')):.3g} rad)")
        if clean.get("replay"):
            print(f"  replay folder: {clean['replay']}")
    return 0 if clean.get("bit_identical", clean.get("ok", False)) else 1


def _rescore(folder: str, out_dir: str, report: dict) -> None:
    """A scenario run: the same metrics and plots as the original, from the replay."""
    scn_path = os.path.join(folder, "scenario.toml")
    met_path = os.path.join(folder, "metrics.json")
    if not (os.path.exists(scn_path) and os.path.exists(met_path)):
        return
    from sitl.scenarios import metrics as M
    from sitl.scenarios.plots import render
    from sitl.scenarios.plan import build_plan
    from sitl.scenarios.schema import load
    from flightstack.lib.geo import LocalProjection

    scn = load(scn_path)
    with open(met_path) as f:
        orig = json.load(f)
    plan = build_plan(scn, LocalProjection())
    faults = [M.ResolvedFault(f["t_s"], f["rotor"], f["lost_fraction"]) for f in orig.get("faults", [])]
    rec = report["_recorder"]
    from flightstack.model.m4 import AGILE, FAULT_TOLERANT, NOMINAL
    model = NOMINAL.with_limits(AGILE if scn.config == "agile" else FAULT_TOLERANT)
    m = M.compute(rec, scn, orig.get("t0_s", 0.0), faults, plan.path_N, plan.goal_N, plan.waypoints_N,
                  M.thrust_to_weight(model), plan.corner_N)
    m["plots"] = render(rec, orig.get("t0_s", 0.0), plan.path_N, faults, out_dir, scn.name + " (replay)")
    with open(os.path.join(out_dir, "metrics.json"), "w") as f:
        json.dump(m, f, indent=1, default=str)
    report["passed"] = m.get("passed")
    report["metrics_equal"] = all(m.get(k) == orig.get(k) for k in ("cross_track_peak_m", "max_tilt_deg"))
    import shutil
    shutil.copy(scn_path, os.path.join(out_dir, "scenario.toml"))
    print(f"  metrics: {'PASS' if m.get('passed') else 'FAIL'} (same as original: {report['metrics_equal']})",
          file=sys.stderr)
