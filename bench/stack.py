"""Whole-stack cost on stage2-waypoints (1 kHz plant with sensors, EKF, NMPC at 100 Hz,
mixer, failure detector, MAVLink telemetry on) against bare pybullet, both in one run.

Every figure is CPU time (this process, or this thread per stage), not wall time, so other
load on a shared machine inflates neither side: the ratio `stack_vs_bare` is CPU seconds of
the whole stack per simulated second over CPU seconds of bare `stepSimulation` per
simulated second (the same URDF and world, measured before and after the flight; the
faster of the two counts). The breakdown gives each stage in us per simulated second.

Building the simulation (the NMPC's problem, the URDF, the first loads of compiled code) is
a fixed cost per process, not per simulated second: it is `startup_cpu_s`, and the
per-second figures and shares are of the flight after it (`stack_vs_bare_with_startup`
charges it to this 36 s flight as well).

profile=True also records the flight with pyinstrument and writes `profile.html` and
`profile.txt` into a run folder (`runs/bench-stack-<time>/`).
"""
from __future__ import annotations

import json
import os
import time

BARE_SIM_S = 3.0


def bare_cpu_per_sim_s(sim_s: float = BARE_SIM_S) -> float:
    """CPU seconds per simulated second of bare stepSimulation (a Plant's world, no Python
    forces or readouts), in 1 s chunks; the fastest chunk counts."""
    from sitl.plant import Plant

    with Plant() as plant:
        plant.reset(p_N=(0, 0, -1000), on_ground=False)
        step = plant.client.stepSimulation
        chunk = int(round(1.0 / plant.dt_s))
        best = float("inf")
        for _ in range(max(1, int(round(sim_s)))):
            t0 = time.process_time()
            for _ in range(chunk):
                step()
            best = min(best, time.process_time() - t0)
    return best / (chunk * plant.dt_s)


def _fly(profile_dir: str | None):
    from sitl.scenarios.runner import run_scenario
    from sitl.scenarios.schema import load

    endpoints, runners, built = [], [], []

    def attach_mavlink(sim):
        built.append(time.process_time())
        from mavlink.endpoint import MavlinkEndpoint
        ep = MavlinkEndpoint(sim.bus, sim.params)
        ep.start()
        sim.runner.edge = ep.poll
        endpoints.append(ep)
        runners.append(sim.runner)

    profiler = None
    if profile_dir is not None:
        try:
            from pyinstrument import Profiler
        except ImportError as e:
            raise ValueError("bench stack --profile needs pyinstrument (pip install pyinstrument)") from e
        profiler = Profiler(interval=0.001)
        profiler.start()
    c0, w0 = time.process_time(), time.perf_counter()
    try:
        m = run_scenario(load("stage2-waypoints"), profile=True, on_sim=attach_mavlink, write_logs=False)
    finally:
        for ep in endpoints:
            ep.close()
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    if profiler is not None:
        profiler.stop()
        with open(os.path.join(profile_dir, "profile.html"), "w") as f:
            f.write(profiler.output_html())
        with open(os.path.join(profile_dir, "profile.txt"), "w") as f:
            f.write(profiler.output_text(unicode=True, color=False))
    startup = built[0] - c0 if built else 0.0
    return m, runners[0].cpu_s if runners else {}, cpu - startup, wall, startup


def run(profile: bool = False, out_root: str = "runs") -> dict:
    profile_dir = None
    if profile:
        from sitl.scenarios.run_folder import new_run_dir
        profile_dir = new_run_dir(out_root, "bench-stack")
    bare0 = bare_cpu_per_sim_s()
    m, stages, cpu, wall, startup = _fly(profile_dir)
    bare = min(bare0, bare_cpu_per_sim_s())
    sim_s = float(m.get("sim_time_s", 0.0))
    per_s = lambda c: round(1e6 * c / sim_s, 1) if sim_s > 0 else None  # noqa: E731
    bd = m.get("breakdown", {})
    modules_cpu = sum(v["cpu_s"] for v in bd.values())
    staged = sum(stages.values())
    breakdown = {k: {"us_per_sim_s": per_s(v["cpu_s"]), "share": round(v["cpu_s"] / cpu, 3), "runs": v["runs"],
                     "us_per_run": round(1e6 * v["cpu_s"] / max(v["runs"], 1), 1)} for k, v in bd.items()}
    for k, v in stages.items():
        breakdown[k] = {"us_per_sim_s": per_s(v), "share": round(v / cpu, 3)}
    other = cpu - modules_cpu - staged  # harness, receive threads, recorder (after start-up)
    breakdown["other"] = {"us_per_sim_s": per_s(other), "share": round(other / cpu, 3)}
    chain = sum(bd.get(k, {}).get("cpu_s", 0.0) for k in ("mixer", "failure_detector"))
    stack_per_s = cpu / sim_s if sim_s > 0 else float("nan")
    out = {
        "scenario": "stage2-waypoints, MAVLink telemetry on, CPU time",
        "sim_time_s": sim_s, "passed": m.get("passed"),
        "cpu_s": round(cpu, 2), "startup_cpu_s": round(startup, 2), "wall_s": round(wall, 2),
        "rtf_cpu": round(sim_s / (cpu + startup), 2) if cpu > 0 else None,
        "rtf_wall": round(sim_s / wall, 2) if wall > 0 else None,
        "bare_us_per_sim_s": round(1e6 * bare, 1),
        "stack_us_per_sim_s": round(1e6 * stack_per_s, 1),
        "stack_vs_bare": round(stack_per_s / bare, 2),
        "stack_vs_bare_with_startup": round((cpu + startup) / sim_s / bare, 2) if sim_s > 0 else None,
        "plant_sensors_vs_bare": round((stages.get("plant", 0.0) + stages.get("sensors", 0.0)) / sim_s / bare, 2)
        if sim_s > 0 else None,
        "chain_250hz_share": round(chain / cpu, 3),
        "breakdown": breakdown,
        "goals": {"stack_le_10x_bare": stack_per_s / bare <= 10.0, "chain_250hz_le_15pct": chain / cpu <= 0.15},
    }
    if profile_dir is not None:
        out["profile"] = os.path.join(profile_dir, "profile.html")
        with open(os.path.join(profile_dir, "bench.json"), "w") as f:
            json.dump(out, f, indent=1)
    return out


if __name__ == "__main__":
    print(json.dumps(run(), indent=1))
