"""Running a campaign on a Ray cluster (`m4 campaign FILE --ray ADDRESS`).

One Ray task per case, no automatic retries (a case that kills its worker is reported, not
silently re-run), at most ~2 tasks per cluster CPU in flight so an interrupt loses little;
the per-run timeout counts from submission (a task may wait in that short queue).
Workers import the runner the same way local workers do; on a multi-machine cluster the
flight stack must be installed on every node (or pass a runtime_env with a working_dir).
"""
from __future__ import annotations

import os
import time
from typing import Callable, Iterable

from sitl.campaign.execute import error_row, execute
from sitl.campaign.sweep import CampaignError, RunSpec

_REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _task(runner: str, run_id: str, overrides: dict, seed: int) -> dict:
    return execute(runner, run_id, overrides, seed)


def run_ray(address: str, runner: str, specs: Iterable[RunSpec], on_result: Callable[[dict], None],
            timeout_s: float | None = None, runtime_env: dict | None = None) -> None:
    try:
        import ray
        from ray.exceptions import GetTimeoutError, RayError
    except ImportError:
        raise CampaignError("--ray needs the 'ray' package (pip install 'm4-flightstack[ray]')") from None
    todo = list(specs)[::-1]
    if not todo:
        return
    env = runtime_env if runtime_env is not None else {
        "env_vars": {"PYTHONPATH": os.pathsep.join(p for p in (_REPO, os.environ.get("PYTHONPATH")) if p)}}
    try:
        ray.init(address=address, runtime_env=env, log_to_driver=False, include_dashboard=False,
                 logging_level="ERROR", ignore_reinit_error=True)
    except Exception as e:
        hint = ("" if os.environ.get("RAY_AUTH_MODE") else
                " (a cluster with token authentication needs RAY_AUTH_MODE=token and its token)")
        raise CampaignError(f"cannot connect to the Ray cluster at {address!r}: "
                            f"{type(e).__name__}: {e}{hint}") from None
    remote = ray.remote(num_cpus=1, max_retries=0)(_task)
    try:
        cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))
        in_flight: dict = {}  # ObjectRef -> (spec, submitted)
        while todo or in_flight:
            while todo and len(in_flight) < 2 * cpus:
                spec = todo.pop()
                ref = remote.remote(runner, spec.run_id, spec.overrides, spec.seed)
                in_flight[ref] = (spec, time.monotonic())
            ready, _ = ray.wait(list(in_flight), num_returns=1, timeout=1.0)
            for ref in ready:
                spec, t0 = in_flight.pop(ref)
                try:
                    row = ray.get(ref, timeout=60)
                except (RayError, GetTimeoutError) as e:  # worker died, node lost, task error
                    msg = str(e).strip().splitlines()
                    row = error_row(spec.run_id, spec.overrides, spec.seed,
                                    f"{type(e).__name__}: {msg[0] if msg else ''}"[:500],
                                    time.monotonic() - t0)
                on_result(row)
            if timeout_s:
                now = time.monotonic()
                for ref, (spec, t0) in list(in_flight.items()):
                    if now - t0 > timeout_s:
                        ray.cancel(ref, force=True)
                        in_flight.pop(ref)
                        on_result(error_row(spec.run_id, spec.overrides, spec.seed,
                                            f"timed out after {timeout_s:g} s (task cancelled)", now - t0))
    except BaseException:
        for ref in list(in_flight):
            try:
                ray.cancel(ref, force=True)
            except Exception:
                pass
        raise
    finally:
        ray.shutdown()  # disconnects this driver; the cluster keeps running
