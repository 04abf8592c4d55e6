"""`m4 campaign FILE [--workers N] [--ray ADDRESS] [--out DIR]` (also `python -m sitl.campaign`)."""
from __future__ import annotations

import argparse
import json
import signal
import sys


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="campaign TOML file ([campaign] + [sweep])")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: CPU count)")
    p.add_argument("--ray", metavar="ADDRESS", default=None,
                   help="run on a Ray cluster (e.g. 10.0.0.5:6379, or 'auto')")
    p.add_argument("--out", default=None, help="output folder (default runs/campaign-<name>; same folder = resume)")
    p.add_argument("--runner", default=None, help="override the run function, 'module:function' or 'file.py:function'")
    p.add_argument("--retry-errors", action="store_true", help="on resume, re-run the runs that crashed")
    p.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--limit", type=int, default=None, metavar="N",
                   help="fly only the plan's first N runs (a seeded sample; the same command with a larger N "
                        "or none resumes)")


def _on_sigterm(signum, frame):
    raise KeyboardInterrupt


def cmd_campaign(a) -> int:
    from sitl.campaign.campaign import run_campaign

    if a.workers is not None and a.workers < 1:
        raise ValueError("--workers must be at least 1")
    if a.limit is not None and a.limit < 1:
        raise ValueError("--limit must be at least 1")
    old = signal.signal(signal.SIGTERM, _on_sigterm)
    # Ctrl-C stops the campaign and keeps the finished rows, even when started from a shell
    # that hands its background jobs SIGINT ignored (Python then installs no handler).
    old_int = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        s = run_campaign(a.file, out_dir=a.out, workers=a.workers, ray_address=a.ray,
                         retry_errors=a.retry_errors, progress=not a.quiet, runner=a.runner, limit=a.limit)
    finally:
        signal.signal(signal.SIGTERM, old)
        signal.signal(signal.SIGINT, old_int)
    if a.json:
        print(json.dumps(s, indent=1))
        return 0
    rate = s["success_rate"]
    print(f"campaign {s['campaign']}: {s['passed']}/{s['runs_completed']} passed "
          f"({100 * rate:.1f} %), {s['failed']} failed, {s['errors']} errors"
          + ("" if s["complete"] else f" ({s['runs_planned'] - s['runs_completed']} runs not done)")
          + (f", a sample of {s['runs_planned']} of the {s['sample_of']} planned" if s.get("sample_of") else "")
          if rate is not None else f"campaign {s['campaign']}: no runs completed")
    for key, groups in s["by"].items():
        print(f"  by {key}: " + ", ".join(f"{k} {100 * g['success_rate']:.0f} % ({g['runs']})"
                                          for k, g in groups.items()))
    for c in s["worst_cases"][:5]:
        why = c.get("error") or c["status"]
        print(f"  worst {c['run_id']} ({why}): {c['replay']}")
    print(f"  results: {s['out_dir']}/results.csv, summary.json")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("campaign", help="Monte Carlo sweep over scenario parameters (local workers or Ray)")
    add_arguments(p)
    p.set_defaults(func=cmd_campaign)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sitl.campaign")
    add_arguments(ap)
    a = ap.parse_args(argv)
    try:
        return cmd_campaign(a)
    except KeyboardInterrupt:
        print("campaign interrupted; finished runs are kept, run again to resume", file=sys.stderr)
        return 130
    except ValueError as e:
        print(f"campaign: {e}", file=sys.stderr)
        return 2
