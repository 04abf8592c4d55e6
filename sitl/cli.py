"""`m4`: the command line. Each area registers its own subcommands.

Exit statuses are sentences: errors print one line saying what went wrong and exit non-zero.
"""
from __future__ import annotations

import argparse
import json
import sys


def _add_sim_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--articulation", choices=("full", "sagittal"), default=None)
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="set a parameter before start (repeatable)")
    p.add_argument("--truth-state", action="store_true",
                   help="fly on ground truth instead of the EKF (SITL only)")


def _parse_params(items: list[str]) -> dict[str, float]:
    out = {}
    for it in items:
        if "=" not in it:
            raise SystemExit(f"m4: --param {it!r}: expected NAME=VALUE")
        k, v = it.split("=", 1)
        try:
            out[k.strip()] = float(v)
        except ValueError:
            raise SystemExit(f"m4: --param {it!r}: {v!r} is not a number") from None
    return out


def _check_view(a) -> None:
    if a.view:
        from sitl.viewer import require_display
        require_display()


def cmd_sitl(a) -> int:
    from sitl.serve import serve
    _check_view(a)
    return serve(speed=a.speed, duration_s=a.duration, articulation=a.articulation or "full",
                 seed=a.seed or 0, params=_parse_params(a.param), log_dir=a.log_dir,
                 truth_state=a.truth_state, signing_key=a.signing_key, instance=a.instance, view=a.view,
                 storage_dir=a.storage)


def cmd_fly(a) -> int:
    from sitl.scenarios.cli import fly_mission
    return fly_mission(a.mission, faults=a.fault, speed=a.speed, articulation=a.articulation,
                       seed=a.seed, params=_parse_params(a.param), out_root=a.out,
                       truth_state=a.truth_state, json_out=a.json)


def cmd_scenario(a) -> int:
    from sitl.scenarios.cli import run_scenarios_cli
    _check_view(a)
    if a.workers is not None and a.workers < 1:
        print(f"m4 scenario: --workers must be 1 or more, got {a.workers}", file=sys.stderr)
        return 2
    return run_scenarios_cli(a.name, sets=a.set, seed=a.seed, json_out=a.json, out_root=a.out,
                             animate=a.animate, view=a.view, workers=a.workers)


def cmd_demo(a) -> int:
    from sitl.scenarios.cli import run_scenarios_cli
    return run_scenarios_cli("stage2-waypoints", sets=[], seed=None, json_out=False,
                             out_root=a.out, animate=True, demo=True)


def cmd_replay(a) -> int:
    from sitl.replay import replay_cli
    return replay_cli(a.log, out_root=a.out, json_out=a.json)


def cmd_bench(a) -> int:
    from bench import run_benches
    result = run_benches(a.name, profile=a.profile)
    print(json.dumps(result, indent=None if a.json else 2))
    return 0


def cmd_wiring(a) -> int:
    from sitl.wiring import wiring_cli
    return wiring_cli(truth_state=a.truth_state)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="m4", description="M4 flight stack: SITL, scenarios, ground-station tools")
    sub = ap.add_subparsers(dest="cmd", required=True)

    p = sub.add_parser("sitl", help="run the SITL serving MAVLink like PX4 SITL")
    p.add_argument("--speed", type=float, default=1.0, help="x real time; 0 = as fast as possible")
    p.add_argument("--duration", type=float, default=None, help="stop after S simulated seconds")
    p.add_argument("--log-dir", default=None,
                   help="record the session (flight.ulg, flight.tlog, inputs.jsonl) here; also the storage "
                        "folder unless --storage is given")
    p.add_argument("--storage", default=None, metavar="DIR",
                   help="the vehicle's storage folder (parameters, missions, flight logs); "
                        "default ./m4-sitl/INSTANCE")
    p.add_argument("--signing-key", default=None, help="file holding a 32-byte MAVLink 2 signing key (hex)")
    p.add_argument("--instance", type=int, default=0,
                   help="PX4 instance number: every port + N and MAV_SYS_ID default 1 + N")
    p.add_argument("--view", action="store_true",
                   help="live 3-D view in the Rerun viewer (and flight.rrd in --log-dir)")
    _add_sim_options(p)
    p.set_defaults(func=cmd_sitl)

    p = sub.add_parser("fly", help="fly a mission file to the end, headless")
    p.add_argument("mission")
    p.add_argument("--fault", action="append", default=[],
                   help="ROTOR@TIME[:FRACTION], e.g. 4@12 (complete) or 2@8:0.5")
    p.add_argument("--speed", type=float, default=0.0)
    p.add_argument("--out", default="runs")
    p.add_argument("--json", action="store_true")
    _add_sim_options(p)
    p.set_defaults(func=cmd_fly)

    p = sub.add_parser("scenario", help="run a thesis scenario, a scenario file, or 'all'")
    p.add_argument("name")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--json", action="store_true")
    p.add_argument("--out", default="runs")
    p.add_argument("--animate", action="store_true", help="also render an animated GIF")
    p.add_argument("--view", action="store_true",
                   help="watch it fly in the Rerun viewer (flight.rrd is always written)")
    p.add_argument("--workers", type=int, default=None,
                   help="processes flying 'all' side by side (default: one per CPU; 1 = one after another)")
    p.set_defaults(func=cmd_scenario)

    p = sub.add_parser("demo", help="fly stage2-waypoints faster than real time and summarise")
    p.add_argument("--out", default="runs")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("replay", help="re-fly a recorded run (run folder, .ulg or .tlog)")
    p.add_argument("log")
    p.add_argument("--out", default="runs")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser("bench", help="benchmarks, JSON on stdout")
    p.add_argument("name", nargs="?", default="all")
    p.add_argument("--json", action="store_true")
    p.add_argument("--profile", action="store_true", help="stack: write a pyinstrument profile into the run folder")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("wiring", help="print which module reads and writes each topic (declared wiring)")
    p.add_argument("--truth-state", action="store_true", help="the graph without the estimator")
    p.set_defaults(func=cmd_wiring)

    for mod in ("mavlink.cli", "sitl.campaign.cli", "sitl.campaign.envelope_map", "sitl.viewer.cli"):  # each area registers its own commands
        __import__(mod, fromlist=["register"]).register(sub)

    a = ap.parse_args(argv)
    try:
        return int(a.func(a) or 0)
    except KeyboardInterrupt:
        print("m4: interrupted", file=sys.stderr)
        return 130
    except (ValueError, OSError) as e:  # our errors are ValueError subclasses with sentences
        print(f"m4 {a.cmd}: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
