"""A run folder's files: scenario.toml, metrics.json, the plots (and the animation),
sim.json + truth.npz for `m4 replay`; and new run folders under runs/ with `latest`."""
from __future__ import annotations

import json
import os
import time

import numpy as np

from sitl.scenarios.recorder import FlightRecorder


def public(m: dict) -> dict:
    """The metrics without the in-memory extras (`_recorder`, `_plan`) run_scenario adds."""
    return {k: v for k, v in m.items() if not k.startswith("_")}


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


def read_truth(out_dir: str) -> tuple[np.ndarray, np.ndarray]:
    """(t, X) as write_trace saved them."""
    with np.load(os.path.join(out_dir, "truth.npz")) as d:
        return d["t"], d["X"]


def write_run_folder(out_dir, scn, m, rec, plan, resolved, animate) -> None:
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
        json.dump(public(m), f, indent=1, default=json_default)


def json_default(o):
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
