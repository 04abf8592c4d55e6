"""Benchmarks: each bench/<name>.py has `run() -> dict`. Figures, never assertions."""
from __future__ import annotations

import importlib
import platform
import time

NAMES = ("plant", "nmpc", "ekf", "allocator", "stack", "campaign", "view")


def run_benches(name: str = "all", profile: bool = False) -> dict:
    """profile=True: `stack` also writes a pyinstrument profile into a run folder."""
    names = NAMES if name == "all" else (name,)
    if any(n not in NAMES for n in names):
        raise ValueError(f"unknown bench {name!r}; choose from all, {', '.join(NAMES)}")
    if profile and name != "stack":
        raise ValueError("--profile applies to the stack bench only: m4 bench stack --profile")
    if name != "all":
        mod = importlib.import_module(f"bench.{name}")
        return mod.run(profile=True) if profile else mod.run()
    out: dict = {"machine": {"python": platform.python_version(), "cpu": platform.processor() or platform.machine()}}
    for n in names:
        t0 = time.perf_counter()
        try:
            out[n] = importlib.import_module(f"bench.{n}").run()
        except Exception as e:  # one broken bench must not hide the others' figures
            out[n] = {"error": f"{type(e).__name__}: {e}"}
        out[n]["bench_wall_s"] = round(time.perf_counter() - t0, 2)
    return out
