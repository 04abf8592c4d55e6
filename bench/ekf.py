"""EKF cost per IMU sample: predict plus whatever fusion falls due with it (GPS 10 Hz, baro and
mag 50 Hz, encoders 250 Hz), over a recorded SITL sensor stream of a 14.5 m/s 120 deg turn.

Only the estimator's filter work is timed (Estimator.process), not topic building."""
from __future__ import annotations

import time

import numpy as np

from flightstack.lib.ekf import Estimator, EstimatorConfig
from flightstack.lib.ekf.reference_motion import CoordinatedTurnMotion
from flightstack.lib.geo import LocalProjection
from flightstack.topics import SensorGps, SensorImu


def record_stream(motion, seed: int = 0, dt_us: int = 4000) -> list[list]:
    from sitl.sensors import SensorConfig, SensorSuite  # bench only: flightstack never imports sitl

    suite = SensorSuite(SensorConfig(), np.random.default_rng(seed), LocalProjection())
    return [suite.sample(now, motion.truth(now)) for now in range(0, int(motion.duration_s * 1e6), dt_us)]


def run() -> dict:
    stream = record_stream(CoordinatedTurnMotion())
    est = Estimator(EstimatorConfig(), LocalProjection())
    cost_ns, kinds = [], []
    clock = time.perf_counter_ns
    for tick in stream:
        if not est.aligned:
            est.process(tick)
            continue
        t0 = clock()
        est.process(tick)
        cost_ns.append(clock() - t0)
        kinds.append((any(type(s) is SensorGps for s in tick), any(type(s) is SensorImu for s in tick)))
    c = np.array(cost_ns) * 1e-3
    gps = np.array([k[0] for k in kinds])
    return {
        "median_us": round(float(np.median(c)), 2),
        "p99_us": round(float(np.percentile(c, 99)), 2),
        "n": int(len(c)),
        "mean_us": round(float(c.mean()), 2),
        "median_us_gps_ticks": round(float(np.median(c[gps])), 2),
        "median_us_other_ticks": round(float(np.median(c[~gps])), 2),
        "rt_budget_pct_250hz": round(float(c.mean()) / 4000 * 100, 3),
    }


if __name__ == "__main__":
    import json

    print(json.dumps(run()))
