"""One simulated clock; modules run at their declared rates, in data order, each tick.

A module is anything with `name`, `rate_hz` and `update(now_us)`; it reads and writes the
bus it was built with. The scheduler never sleeps and never reads a wall clock: the SITL
runner calls `run_until(now_us)` after each plant step (lockstep), and real-time pacing, if
any, lives in the runner.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Protocol


class Module(Protocol):
    name: str
    rate_hz: float

    def update(self, now_us: int) -> None: ...


@dataclass
class _Slot:
    module: Module
    period_us: int
    next_us: int
    cpu_s: float = 0.0
    runs: int = 0


@dataclass
class Scheduler:
    """Runs every due module once per `run_until(now_us)` call, in registration order."""

    profile: bool = False
    _slots: list[_Slot] = field(default_factory=list)

    def add(self, module: Module, start_us: int = 0) -> Module:
        if not module.rate_hz > 0:
            raise ValueError(f"module {module.name}: rate_hz {module.rate_hz} is not positive")
        period = int(round(1e6 / module.rate_hz))
        if period <= 0:
            raise ValueError(f"module {module.name}: rate_hz {module.rate_hz} is not positive")
        self._slots.append(_Slot(module, period, start_us))
        return module

    def run_until(self, now_us: int) -> None:
        for slot in self._slots:
            if now_us >= slot.next_us:
                if self.profile:
                    # This thread's CPU time: other processes on a shared machine do not count.
                    t0 = time.thread_time()
                    slot.module.update(now_us)
                    slot.cpu_s += time.thread_time() - t0
                else:
                    slot.module.update(now_us)
                slot.runs += 1
                # Catch up without bursts: the next run is one period after this one.
                slot.next_us += slot.period_us
                if slot.next_us <= now_us:
                    slot.next_us = now_us + slot.period_us

    def breakdown(self) -> dict[str, dict[str, float]]:
        """CPU seconds and run counts per module (only when profile=True)."""
        return {s.module.name: {"cpu_s": s.cpu_s, "runs": s.runs, "rate_hz": s.module.rate_hz}
                for s in self._slots}

    @property
    def modules(self) -> list[Module]:
        return [s.module for s in self._slots]
