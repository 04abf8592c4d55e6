"""What the 3-D view's recording (flight.rrd) costs `m4 scenario`: the same scenario flown
with and without the recording in this process, in the order with, without, without, with
(a first flight's warm-up and a drifting machine load both count against the recording),
compared by wall time and by process CPU time (which includes Rerun's own threads).
Importing Rerun, paid once per process, is measured apart."""
from __future__ import annotations

import os
import tempfile
import time


def _fly(scn, record: bool) -> tuple[float, float, float, int]:
    from sitl.scenarios.runner import run_scenario
    with tempfile.TemporaryDirectory() as d:
        w0, c0 = time.perf_counter(), time.process_time()
        m = run_scenario(scn, out_dir=d, record_view=record)
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        rrd = os.path.join(d, "flight.rrd")
        return wall, cpu, m.get("sim_time_s", 0.0), os.path.getsize(rrd) if os.path.exists(rrd) else 0


def run(scenario: str = "stage2-hover") -> dict:
    from sitl.scenarios.schema import load
    w0, c0 = time.perf_counter(), time.process_time()
    import rerun  # noqa: F401
    import rerun.blueprint  # noqa: F401
    imp_wall, imp_cpu = time.perf_counter() - w0, time.process_time() - c0
    scn = load(scenario)
    runs = [(rec, _fly(scn, rec)) for rec in (True, False, False, True)]
    tot = {r: [sum(x[1][i] for x in runs if x[0] == r) for i in (0, 1)] for r in (True, False)}
    sim_s, size = runs[0][1][2], runs[0][1][3]
    return {"scenario": scenario, "sim_time_s": round(sim_s, 2), "flights_each": 2,
            "wall_s_without": round(tot[False][0], 2), "wall_s_with": round(tot[True][0], 2),
            "ratio_wall": round(tot[True][0] / tot[False][0], 3),
            "cpu_s_without": round(tot[False][1], 2), "cpu_s_with": round(tot[True][1], 2),
            "ratio_cpu": round(tot[True][1] / tot[False][1], 3),
            "import_rerun_wall_s": round(imp_wall, 2), "import_rerun_cpu_s": round(imp_cpu, 2),
            "rrd_bytes": size, "rrd_bytes_per_sim_s": round(size / max(sim_s, 1e-9))}
