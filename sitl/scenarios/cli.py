"""`m4 scenario NAME|all` and `m4 fly MISSION`: resolve the scenarios, fly each into a new
run folder, print the summary table; exit status 1 when a run fails its criteria."""
from __future__ import annotations

import json
import os
import sys

from flightstack import mav_enums as mav
from sitl.scenarios.run_folder import json_default, new_run_dir, public, read_truth
from sitl.scenarios.runner import run_scenario
from sitl.scenarios.schema import ScenarioError, apply_overrides, load, parse_set_args
from sitl.scenarios.summary import summary_header, summary_row


def run_scenarios_cli(name: str, sets: list[str], seed: int | None, json_out: bool, out_root: str,
                      animate: bool = False, demo: bool = False, view: bool = False,
                      workers: int | None = 1) -> int:
    """workers: processes flying `all` side by side (None: one per CPU); each flight is the
    one it would be alone (its own seed and plant), so only the wall time changes."""
    from sitl.scenarios.schema import builtin_names
    names = builtin_names() if name == "all" else [name]
    overrides = parse_set_args(sets)
    if seed is not None:
        overrides["seed"] = seed
    scenarios = [apply_overrides(load(n), overrides) for n in names]  # all refused before any flies
    n_workers = max(1, min(workers or os.cpu_count() or 1, len(scenarios)))
    if view:
        n_workers = 1  # one viewer window at a time
    turn_runs = []
    if not json_out:
        print(summary_header())

    def report(m: dict) -> None:
        if not json_out:
            print(summary_row(m), flush=True)
            for why in m.get("failures", []):
                print(f"    fail: {why}")

    if n_workers == 1:
        results = []
        for scn in scenarios:
            out_dir = new_run_dir(out_root, scn.name)
            m = run_scenario(scn, out_dir=out_dir, progress=not json_out, animate=animate, view=view)
            if scn.kind == "turn" and m.get("_plan") is not None:
                turn_runs.append((scn.name, *m["_recorder"].truth.arrays(), m.get("t0_s", 0.0), m["_plan"].path_N))
            results.append(m)
            report(m)
    else:
        results = _fly_in_workers(names, scenarios, overrides, out_root, animate, n_workers, report, turn_runs)
    if len(turn_runs) > 1:
        from sitl.scenarios.plots import turn_overlay
        turn_overlay(turn_runs, os.path.join(out_root, "turns-overlay.png"))
    clean = [public(m) for m in results]
    if json_out:
        print(json.dumps(clean[0] if len(clean) == 1 else clean, default=json_default))
    else:
        for m in results:
            print(f"  {m['scenario']}: {m.get('run_dir')}  (metrics.json, " + ", ".join(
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


def _fly_in_workers(names, scenarios, overrides, out_root, animate, n_workers, report, turn_runs) -> list[dict]:
    """The campaign's local worker pool (a crashing flight is reported, the others go on);
    results in the order of `names`, whatever order they finish in."""
    import numpy as np

    from sitl.campaign.pool import run_local
    from sitl.campaign.sweep import RunSpec
    specs = []
    for i, (n, scn) in enumerate(zip(names, scenarios)):
        o = {**overrides, "scenario": n, "_out_dir": new_run_dir(out_root, scn.name), "_animate": animate}
        specs.append(RunSpec(str(i), i, n, o, scn.seed))
    by_id: dict[str, dict] = {}

    def done(row: dict) -> None:
        spec = specs[int(row["run_id"])]
        if row["status"] == "error":
            m = {"scenario": scenarios[spec.index].name, "passed": False, "run_dir": spec.overrides["_out_dir"],
                 "failures": [f"the flight did not finish: {row['error']}"]}
        else:  # the pipe carried non-finite floats as text
            m = {"passed": row["passed"], **{k: _FLOATS.get(v, v) if isinstance(v, str) else v
                                             for k, v in row["metrics"].items()}}
        by_id[row["run_id"]] = m
        report(m)

    # The longest flights first, so the last to finish is a short one.
    longest_first = sorted(specs, key=lambda sp: -scenarios[sp.index].duration_s)
    run_local("sitl.scenarios.cli:fly_for_pool", longest_first, done, workers=n_workers)
    results = [by_id[s.run_id] for s in specs]
    for m in results:
        path = m.pop("_turn_path_N", None)
        if path is not None:
            turn_runs.append((m["scenario"], *read_truth(m["run_dir"]), m.get("t0_s", 0.0),
                              np.asarray(path, dtype=float)))
    return results


_FLOATS = {"nan": float("nan"), "inf": float("inf"), "-inf": float("-inf")}


def fly_for_pool(overrides: dict, seed: int) -> dict:
    """A pool worker's flight for `m4 scenario all --workers N`: one scenario into its run
    folder (seed: the scenario's own, already in it)."""
    o = dict(overrides)
    name, out_dir, animate = o.pop("scenario"), o.pop("_out_dir"), o.pop("_animate", False)
    scn = apply_overrides(load(name), o)
    m = run_scenario(scn, out_dir=out_dir, progress=False, animate=animate)
    out = public(m)
    if scn.kind == "turn" and m.get("_plan") is not None:
        out["_turn_path_N"] = m["_plan"].path_N.tolist()
    return out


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
    if json_out:
        print(json.dumps(public(m), default=json_default))
    else:
        print(summary_header())
        print(summary_row(m))
        for why in m.get("failures", []):
            print(f"    fail: {why}")
        print("  checked: " + (", ".join(m.get("checked", [])) or "nothing"))
        print(f"  run folder: {out_dir}")
    return 0 if m.get("passed") is not False else 1
