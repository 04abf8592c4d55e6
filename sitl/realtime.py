"""Watching the achieved real-time factor of a paced SITL (`m4 sitl --speed X`).

Lockstep never skips a step: when the machine is busy, simulated time runs slower than
asked. The vehicle says so: `RealTimeMonitor.update(wall_s, sim_us)` measures the factor
over windows of `window_s` wall seconds and returns a warning when it falls below
`threshold` x the asked factor (then at most once per `repeat_s` wall seconds while it
stays low), and one notice when it is back. Pure: the caller passes both clocks.
"""
from __future__ import annotations

from dataclasses import dataclass

THRESHOLD = 0.9


@dataclass
class RealTimeMonitor:
    asked: float
    window_s: float = 5.0
    repeat_s: float = 30.0
    threshold: float = THRESHOLD
    _w0: float | None = None
    _s0: int = 0
    _last_warn: float | None = None
    _low: bool = False
    factor: float | None = None  # the last window's figure

    def update(self, wall_s: float, sim_us: int) -> tuple[str, bool] | None:
        """(message, is_warning) when there is something to say, else None."""
        if self.asked <= 0.0:
            return None  # as fast as possible: nothing was promised
        if self._w0 is None:
            self._w0, self._s0 = wall_s, sim_us
            return None
        dw = wall_s - self._w0
        if dw < self.window_s:
            return None
        self.factor = (sim_us - self._s0) * 1e-6 / dw
        self._w0, self._s0 = wall_s, sim_us
        if self.factor < self.threshold * self.asked:
            first = not self._low
            self._low = True
            if first or self._last_warn is None or wall_s - self._last_warn >= self.repeat_s:
                self._last_warn = wall_s
                return (f"Real-time factor {self.factor:.2f}x of {self.asked:g}x asked", True)
            return None
        if self._low:
            self._low = False
            return (f"Real-time factor back to {self.factor:.2f}x of {self.asked:g}x", False)
        return None
