"""Allocator cost per tick on random feasible demands (figures, never assertions).

One tick = what the mixer does per 250 Hz cycle for allocation: the effectiveness matrix at
the measured posture (m4.effectiveness_matrix), its shift to the centre of mass, and the
OSQP allocation with the exact refinement. Postures, thrusts and planned thrusts are random
each tick (a worst case for the warm start). Baseline in the same run: the clipped weighted
pseudo-inverse on the same demands.
"""
from __future__ import annotations

import time

import numpy as np

from flightstack.lib.allocation.allocator import ControlAllocator
from flightstack.lib.allocation.effectiveness import shift_moments
from flightstack.lib.allocation.mass_properties import mass_properties
from flightstack.model.m4 import NOMINAL, effectiveness_matrix

N_TICKS = 5000


def _pct(a, q) -> float:
    return round(float(np.percentile(a, q)), 1)


def run(n: int = N_TICKS, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    md = NOMINAL
    T_max = md.limits.thrust_max_N
    cases = []
    for _ in range(n):
        phi = rng.uniform(0.0, 1.2, 4)
        psi = rng.uniform(0.0, 1.0, 4)
        eta = np.where(rng.random(4) < 0.2, rng.uniform(0.3, 1.0, 4), 1.0)
        t_true = rng.uniform(0.0, 1.0, 4) * eta * T_max
        c = mass_properties(md, phi, psi).com_B
        cases.append((phi, psi, c, eta * T_max, t_true, rng.uniform(0.0, T_max, 4)))
    alloc = ControlAllocator()
    # Warm-up (first OSQP setup, numpy caches).
    for phi, psi, c, t_max, t_true, t_pref in cases[:50]:
        B = shift_moments(effectiveness_matrix(md, phi, psi), c)
        alloc.allocate(B, B @ t_true, t_max, t_pref)
    alloc.fallback_count = 0
    tick_us, qp_us, base_us, errs, iters = [], [], [], [], []
    exact = 0
    sqrt_w = alloc._sqrt_w
    for phi, psi, c, t_max, t_true, t_pref in cases:
        t0 = time.perf_counter()
        B = shift_moments(effectiveness_matrix(md, phi, psi), c)
        wrench = B @ t_true
        t1 = time.perf_counter()
        a = alloc.allocate(B, wrench, t_max, t_pref)
        t2 = time.perf_counter()
        tick_us.append((t2 - t0) * 1e6)
        qp_us.append((t2 - t1) * 1e6)
        errs.append(float(np.abs(a.unallocated).max()))
        iters.append(a.iterations)
        exact += a.exact
        # Baseline: clipped weighted pseudo-inverse.
        t3 = time.perf_counter()
        S = sqrt_w[:, None] * ControlAllocator.row_transform(wrench[3:6])
        np.clip(np.linalg.lstsq(S @ B, S @ wrench, rcond=None)[0], 0.0, t_max)
        base_us.append((time.perf_counter() - t3) * 1e6)
    return {
        "median_us": _pct(tick_us, 50), "p99_us": _pct(tick_us, 99), "n": n,
        "fallback_count": int(alloc.fallback_count),
        "qp_median_us": _pct(qp_us, 50), "qp_p99_us": _pct(qp_us, 99),
        "osqp_iterations_median": float(np.median(iters)), "osqp_iterations_max": int(np.max(iters)),
        "exact_fraction": round(exact / n, 4), "max_wrench_error": float(np.max(errs)),
        "baseline_pinv_median_us": _pct(base_us, 50),
        "goal_median_us": 150.0,
    }


if __name__ == "__main__":
    import json
    print(json.dumps(run(), indent=1))
