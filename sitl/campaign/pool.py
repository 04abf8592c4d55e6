"""Local worker processes that survive their cases crashing.

Each worker is a long-lived process (forkserver on Linux, spawn elsewhere) that imports the
runner once and then takes one case at a time over a pipe. The parent always knows which
case each worker holds, so when a worker dies (segfault, SIGKILL, os._exit) or overruns the
per-run timeout, exactly that case is reported as an error, a fresh worker replaces it, and
the campaign carries on. (concurrent.futures' pool cannot do this: one dead worker breaks
every pending future.)
"""
from __future__ import annotations

import multiprocessing as mp
import os
import signal
import sys
import time
from multiprocessing.connection import wait
from typing import Callable, Iterable

from sitl.campaign.execute import error_row, execute
from sitl.campaign.sweep import RunSpec


def _worker_main(conn, runner: str) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's business
    os.dup2(2, 1)  # runner chatter (pybullet prints at C level) must not mix into the parent's stdout
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        run_id, overrides, seed = task
        row = execute(runner, run_id, overrides, seed)
        try:
            conn.send(row)
        except (BrokenPipeError, OSError):
            return


def _context():
    method = "forkserver" if sys.platform.startswith("linux") else "spawn"
    return mp.get_context(method)


def _death_reason(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            return f"worker process died (signal {signal.Signals(-code).name})"
        except ValueError:
            return f"worker process died (signal {-code})"
    return f"worker process died (exit code {code})"


class _Worker:
    def __init__(self, ctx, runner: str):
        self.conn, child = ctx.Pipe(duplex=True)
        self.proc = ctx.Process(target=_worker_main, args=(child, runner), daemon=True,
                                name="m4-campaign-worker")
        self.proc.start()
        child.close()
        self.spec: RunSpec | None = None
        self.started = 0.0
        self.stopped = False

    def give(self, spec: RunSpec) -> None:
        self.spec, self.started = spec, time.monotonic()
        self.conn.send((spec.run_id, spec.overrides, spec.seed))

    def stop(self, kill: bool = False) -> None:
        if self.stopped:
            return
        self.stopped = True
        if kill and self.proc.is_alive():
            self.proc.kill()
        else:
            try:
                self.conn.send(None)
            except (BrokenPipeError, OSError):
                pass
        self.proc.join(timeout=5)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join()
        self.conn.close()


def run_local(runner: str, specs: Iterable[RunSpec], on_result: Callable[[dict], None],
              workers: int | None = None, timeout_s: float | None = None) -> None:
    """Run every spec on `workers` processes, calling on_result(row) in the parent as each
    finishes. KeyboardInterrupt kills the workers and propagates; finished rows were
    already handed over."""
    todo = list(specs)[::-1]  # pop() from the end = original order
    n = max(1, min(workers or os.cpu_count() or 1, len(todo)))
    if not todo:
        return
    ctx = _context()
    pool: list[_Worker] = []

    def give(i: int) -> None:
        spec = todo.pop()
        try:
            pool[i].give(spec)
        except (BrokenPipeError, OSError):  # it died idle: replace it and try once more
            pool[i].stop(kill=True)
            pool[i] = _Worker(ctx, runner)
            pool[i].give(spec)

    def replace_dead(i: int) -> None:
        pool[i].spec = None
        pool[i].stop(kill=True)
        if todo:
            pool[i] = _Worker(ctx, runner)

    try:
        for i in range(n):
            pool.append(_Worker(ctx, runner))
            give(i)
        while any(w.spec is not None for w in pool):
            busy = [w for w in pool if w.spec is not None]
            wait_s = 1.0
            if timeout_s:
                wait_s = max(0.01, min(wait_s, min(w.started + timeout_s for w in busy) - time.monotonic()))
            wait([w.conn for w in busy] + [w.proc.sentinel for w in busy], timeout=wait_s)
            for i, w in enumerate(pool):
                if w.spec is None:
                    continue
                row = None
                if w.conn.poll():
                    try:
                        row = w.conn.recv()
                    except (EOFError, OSError):
                        row = None
                if row is None and not w.proc.is_alive():
                    w.proc.join()
                    row = error_row(w.spec.run_id, w.spec.overrides, w.spec.seed,
                                    _death_reason(w.proc.exitcode), time.monotonic() - w.started)
                    replace_dead(i)
                elif row is None and timeout_s and time.monotonic() - w.started > timeout_s:
                    row = error_row(w.spec.run_id, w.spec.overrides, w.spec.seed,
                                    f"timed out after {timeout_s:g} s (worker killed)", timeout_s)
                    replace_dead(i)
                if row is None:
                    continue
                pool[i].spec = None
                on_result(row)
                if todo:
                    give(i)
    except BaseException:
        for w in pool:
            w.stop(kill=True)
        raise
    for w in pool:
        w.stop()
