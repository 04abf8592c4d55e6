"""Campaign throughput: the same small fixed campaign at 1 and at 2 local workers, in one
run (reported as runs_per_min_1, runs_per_min_2). Each run is a real
rotor-loss-hover scenario through the whole stack (take-off, then `duration_s` of hover with
a complete rotor loss). Wall time includes starting the worker processes, as a real
campaign pays it."""
from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

RUNS = 6
SIM_S = 3.0
RUNNER = "sitl.scenarios.runner:run_case"

CAMPAIGN = f"""
[campaign]
name = "bench"
scenario = "rotor-loss-hover"
runner = "{RUNNER}"
runs = {RUNS}
seed = 1
[sweep]
"fault.rotor" = [1, 2, 3, 4]
"fault.time_s" = {{min = 0.5, max = 1.5}}
"duration_s" = [{SIM_S}]
"""


def _one(workers: int, tmp: Path) -> dict:
    from sitl.campaign.campaign import run_campaign

    f = tmp / "bench.toml"
    f.write_text(CAMPAIGN)
    t0 = time.perf_counter()
    s = run_campaign(str(f), out_dir=tmp / f"w{workers}", workers=workers, progress=False, plots=False)
    wall = time.perf_counter() - t0
    if s["runs_completed"] != RUNS or s["errors"]:
        raise RuntimeError(f"bench campaign at {workers} workers: {s['errors']} errors, "
                           f"{s['runs_completed']}/{RUNS} runs")
    return {"wall_s": round(wall, 2), "runs_per_min": round(RUNS / wall * 60, 1), "mean_run_s": s["mean_run_s"]}


def run() -> dict:
    with tempfile.TemporaryDirectory(prefix="m4-bench-campaign-") as d:
        one = _one(1, Path(d))
        two = _one(2, Path(d))
    return {
        "runs_per_min_1": one["runs_per_min"],
        "runs_per_min_2": two["runs_per_min"],
        "speedup": round(two["runs_per_min"] / one["runs_per_min"], 2),
        "runs": RUNS, "sim_s_per_run": SIM_S, "runner": RUNNER,
        "wall_s_1": one["wall_s"], "wall_s_2": two["wall_s"],
        "mean_run_s_1": one["mean_run_s"], "mean_run_s_2": two["mean_run_s"],
        # ~1.0: the second worker had a core to itself; ~2.0: other load took it (shared machine)
        "per_run_slowdown_2": round(two["mean_run_s"] / one["mean_run_s"], 2),
        "cpu_count": os.cpu_count(),
    }


if __name__ == "__main__":
    import json
    print(json.dumps(run()))
