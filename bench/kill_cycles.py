"""The crash-safety goal: N kill -9 / restart cycles of `m4 sitl` (default options) at random
moments of a mission; prints the tally as JSON. Not part of `make bench` (it takes minutes).

    python -m bench.kill_cycles --cycles 20 [--seed 0] [--keep DIR]
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.kill_cycles")
    ap.add_argument("--cycles", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--keep", default=None, help="run in this folder (kept) instead of a temporary one")
    a = ap.parse_args(argv)
    from sitl.crash_cycle import run_cycles

    def progress(row):
        print(json.dumps(row), file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    if a.keep:
        out = run_cycles(a.keep, a.cycles, a.seed, progress=progress)
    else:
        with tempfile.TemporaryDirectory(prefix="m4-kill-") as d:
            out = run_cycles(d, a.cycles, a.seed, progress=progress)
    out["wall_s"] = round(time.perf_counter() - t0, 1)
    out["tally"] = f"{out['ok']} of {out['cycles']} cycles with storage intact, disarmed at boot and a readable log"
    print(json.dumps(out))
    return 0 if out["ok"] == out["cycles"] else 1


if __name__ == "__main__":
    sys.exit(main())
