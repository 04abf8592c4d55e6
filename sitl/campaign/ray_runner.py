"""Running a campaign on a Ray cluster (`m4 campaign FILE --ray ADDRESS`).

One Ray task per case, at most ~2 tasks per cluster CPU in flight so an interrupt loses
little; the per-run timeout counts from submission (a task may wait in that short queue).

A case that crashes its own worker is reported, not silently re-run (Ray's automatic
retries are off). A case whose node is lost under it (NodeDiedError, its result object
lost, or its worker crashed while a node it could have run on left the cluster) is the
cluster's failure, not the case's: it is submitted again, up to MAX_NODE_LOSSES times, and
Ray places it on a live node. Each run id is handed to on_result exactly once.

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
MAX_NODE_LOSSES = 3  # a case that keeps losing its node (it takes the node down?) is reported


def _task(runner: str, run_id: str, overrides: dict, seed: int) -> dict:
    return execute(runner, run_id, overrides, seed)


def _alive_nodes(ray) -> frozenset | None:
    try:
        return frozenset(n["NodeID"] for n in ray.nodes() if n.get("Alive"))
    except Exception:  # the GCS briefly unreachable: unknown
        return None


def _first_line(e: BaseException) -> str:
    msg = str(e).strip().splitlines()
    return f"{type(e).__name__}: {msg[0] if msg else ''}"[:500]


def run_ray(address: str, runner: str, specs: Iterable[RunSpec], on_result: Callable[[dict], None],
            timeout_s: float | None = None, runtime_env: dict | None = None,
            on_resubmit: Callable[[RunSpec, str], None] | None = None) -> None:
    try:
        import ray
        from ray.exceptions import (
            GetTimeoutError,
            NodeDiedError,
            ObjectLostError,
            RayError,
            WorkerCrashedError,
        )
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
    losses: dict[str, int] = {}  # run_id -> times its node was lost under it
    recorded: set[str] = set()
    in_flight: dict = {}  # ObjectRef -> (spec, submitted, nodes alive at submission)

    def lost_node(e: BaseException, nodes_then: frozenset | None) -> bool:
        if isinstance(e, (NodeDiedError, ObjectLostError)):
            return True
        if not isinstance(e, WorkerCrashedError) or nodes_then is None:
            return False
        nodes_now = _alive_nodes(ray)
        return nodes_now is not None and bool(nodes_then - nodes_now)

    def report(row: dict) -> None:
        if row["run_id"] not in recorded:
            recorded.add(row["run_id"])
            on_result(row)

    try:
        while todo or in_flight:
            cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))
            while todo and len(in_flight) < 2 * cpus:
                spec = todo.pop()
                ref = remote.remote(runner, spec.run_id, spec.overrides, spec.seed)
                in_flight[ref] = (spec, time.monotonic(), _alive_nodes(ray))
            ready, _ = ray.wait(list(in_flight), num_returns=1, timeout=1.0)
            for ref in ready:
                spec, t0, nodes_then = in_flight.pop(ref)
                try:
                    row = ray.get(ref, timeout=60)
                except (RayError, GetTimeoutError) as e:  # worker died, node lost, task error
                    if lost_node(e, nodes_then) and losses.get(spec.run_id, 0) < MAX_NODE_LOSSES:
                        losses[spec.run_id] = losses.get(spec.run_id, 0) + 1
                        if on_resubmit is not None:
                            on_resubmit(spec, _first_line(e))
                        todo.append(spec)  # next in line; Ray schedules it on a live node
                        continue
                    why = _first_line(e)
                    if spec.run_id in losses:
                        why = f"lost {losses[spec.run_id] + 1} nodes under it; last: {why}"[:500]
                    row = error_row(spec.run_id, spec.overrides, spec.seed, why, time.monotonic() - t0)
                report(row)
            if timeout_s:
                now = time.monotonic()
                for ref, (spec, t0, _) in list(in_flight.items()):
                    if now - t0 > timeout_s:
                        ray.cancel(ref, force=True)
                        in_flight.pop(ref)
                        report(error_row(spec.run_id, spec.overrides, spec.seed,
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
