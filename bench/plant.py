"""Plant speed: real-time factor of bare pybullet stepping vs the full Plant + sensors.

bare: a Plant's pybullet world (same URDF, ground, joint motors), stepSimulation only
(no Python forces, no readouts).
full: Plant.step() + Plant.truth() + SensorSuite.sample() every 1 kHz tick (hover thrust,
joints moving), as the
lockstep runner does. Both in the same run, 5 s of simulated time each.

bare is the easy case for pybullet itself: falling freely, the servo joints carry no load
and Bullet's constraint solver stops after 1 iteration; with the rotors' thrust on the legs
it takes ~14, so stepSimulation alone costs ~1.3-1.5x bare inside the full loop. That
physics, plus the seven pybullet reads and writes a step needs, is most of `ratio`.
"""
from __future__ import annotations

import json
import time

import numpy as np
from flightstack.lib.geo import LocalProjection
from flightstack.model.m4 import NOMINAL
from sitl.plant import Plant
from sitl.sensors import SensorConfig, SensorSuite

SIM_S = 5.0


def _bare(plant: Plant, steps: int) -> float:
    """The same pybullet world (URDF, ground, joint motors) stepped with no Python work."""
    step = plant.client.stepSimulation
    t0 = time.perf_counter()
    for _ in range(steps):
        step()
    return time.perf_counter() - t0


def _full(plant: Plant, sensors: SensorSuite, steps: int) -> float:
    t0 = time.perf_counter()
    n = 0
    for _ in range(steps):
        plant.step()
        n += len(sensors.sample(plant.time_us, plant.truth()))
    return time.perf_counter() - t0


def run() -> dict:
    """Interleaved 1 s chunks of bare and full stepping (5 s each); the fastest chunk of
    each kind counts, so other load on the machine distorts the ratio least."""
    H = NOMINAL.hover_thrust_N
    bare, full = Plant(), Plant()
    try:
        bare.reset(p_N=(0, 0, -1000), on_ground=False)
        full.reset(p_N=(0, 0, -1000), on_ground=False, T_N=[H] * 4)
        full.set_motor_thrusts(np.full(4, H))
        full.set_joint_accelerations(np.full(4, 0.05), np.full(4, 0.05))  # joints keep moving
        sensors = SensorSuite(SensorConfig(), np.random.default_rng(0), LocalProjection())
        chunk = int(round(1.0 / full.dt_s))
        t_bare, t_full = [], []
        for _ in range(int(SIM_S)):
            t_bare.append(_bare(bare, chunk))
            t_full.append(_full(full, sensors, chunk))
        rtf_bare = chunk * bare.dt_s / min(t_bare)
        rtf_full = chunk * full.dt_s / min(t_full)
        rtf_full_mean = SIM_S / sum(t_full)
    finally:
        bare.close()
        full.close()
    return {"rtf_bare": round(rtf_bare, 1), "rtf_with_sensors": round(rtf_full, 1),
            "ratio": round(rtf_bare / rtf_full, 2), "rtf_with_sensors_mean": round(rtf_full_mean, 1),
            "us_per_step_bare": round(1e6 * min(t_bare) / chunk, 1),
            "us_per_step_with_sensors": round(1e6 * min(t_full) / chunk, 1), "sim_s": SIM_S}


if __name__ == "__main__":
    print(json.dumps(run()))
