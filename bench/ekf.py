"""EKF cost per IMU sample: predict plus whatever fusion falls due with it (GPS 10 Hz, baro and
mag 50 Hz, encoders 250 Hz), over a recorded SITL sensor stream of a 14.5 m/s 120 deg turn.

Only the estimator's filter work is timed (Estimator.process), not topic building."""
from __future__ import annotations

import time

import numpy as np

from flightstack.lib.ekf import Estimator, EstimatorConfig
from sitl.reference_motion import CoordinatedTurnMotion
from flightstack.lib.geo import LocalProjection
from flightstack.topics import SensorGps


def record_stream(motion, seed: int = 0, dt_us: int = 4000) -> list[list]:
    from sitl.sensors import SensorConfig, SensorSuite  # bench only: flightstack never imports sitl

    suite = SensorSuite(SensorConfig(), np.random.default_rng(seed), LocalProjection())
    return [suite.sample(now, motion.truth(now)) for now in range(0, int(motion.duration_s * 1e6), dt_us)]


def time_ticks(stream: list[list]) -> tuple[np.ndarray, np.ndarray]:
    """Cost (us) of each tick after alignment, and whether a GPS sample was in it."""
    est = Estimator(EstimatorConfig(), LocalProjection())
    cost_ns, gps = [], []
    clock = time.perf_counter_ns
    for tick in stream:
        if not est.aligned:
            est.process(tick)
            continue
        t0 = clock()
        est.process(tick)
        cost_ns.append(clock() - t0)
        gps.append(any(type(s) is SensorGps for s in tick))
    return np.array(cost_ns) * 1e-3, np.array(gps)


def run(repeats: int = 3) -> dict:
    """The stream is replayed `repeats` times on fresh filters; each tick's cost is the
    minimum over the replays, so other processes preempting this one (2 shared cores) do
    not show up as filter cost. The single-pass figures are reported beside them."""
    stream = record_stream(CoordinatedTurnMotion())
    runs = [time_ticks(stream) for _ in range(repeats)]
    c, gps = np.min([r[0] for r in runs], axis=0), runs[0][1]
    raw = runs[0][0]
    return {
        "median_us": round(float(np.median(c)), 2),
        "p99_us": round(float(np.percentile(c, 99)), 2),
        "n": int(len(c)),
        "mean_us": round(float(c.mean()), 2),
        "median_us_gps_ticks": round(float(np.median(c[gps])), 2),
        "median_us_other_ticks": round(float(np.median(c[~gps])), 2),
        "rt_budget_pct_250hz": round(float(c.mean()) / 4000 * 100, 3),
        "single_pass_median_us": round(float(np.median(raw)), 2),
        "single_pass_p99_us": round(float(np.percentile(raw, 99)), 2),
    }


if __name__ == "__main__":
    import json

    print(json.dumps(run()))
