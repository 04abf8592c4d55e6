"""Whole-stack real-time factor on stage 2 case 2 (1 kHz plant with sensors, EKF, NMPC at
100 Hz, allocator, MAVLink telemetry on), with the per-module share of the CPU time."""
from __future__ import annotations

import time


def run() -> dict:
    from sitl.scenarios.runner import run_scenario
    from sitl.scenarios.schema import load

    endpoints = []

    def attach_mavlink(sim):
        from mavlink.endpoint import MavlinkEndpoint
        ep = MavlinkEndpoint(sim.bus, sim.params)
        ep.start()
        sim.runner.edge = ep.poll
        endpoints.append(ep)

    t0 = time.perf_counter()
    try:
        m = run_scenario(load("stage2-waypoints"), profile=True, on_sim=attach_mavlink)
    finally:
        for ep in endpoints:
            ep.close()
    wall = time.perf_counter() - t0
    bd = m.get("breakdown", {})
    modules_cpu = sum(v["cpu_s"] for v in bd.values())
    return {"rtf": round(m.get("sim_time_s", 0.0) / wall, 2), "sim_time_s": m.get("sim_time_s"),
            "wall_s": round(wall, 2), "passed": m.get("passed"),
            "breakdown": {k: {"cpu_s": round(v["cpu_s"], 3), "share": round(v["cpu_s"] / wall, 3),
                              "runs": v["runs"]} for k, v in bd.items()}
            | {"plant_sensors_edge_other": {"cpu_s": round(wall - modules_cpu, 3),
                                            "share": round((wall - modules_cpu) / wall, 3)}}}
