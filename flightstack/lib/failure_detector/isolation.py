"""Isolation: turn per-rotor effectiveness estimates into failure flags and STATUSTEXTs.

A rotor is flagged when its estimate stays below `threshold` for `trigger_s`, with
confidence (estimate + `confidence_k` std below it); the flag
clears after `clear_s` above threshold + `clear_margin`. The operator message waits for the
estimate to settle (or `announce_max_s`) so it names the loss, e.g.
"Motor 4 failure detected (66 % loss)", and is repeated when the loss grows by
`reannounce_step` (a progressive failure).
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

SEVERITY_CRITICAL = 2
SEVERITY_INFO = 6


@dataclass(frozen=True)
class IsolationConfig:
    threshold: float = 0.8
    trigger_s: float = 0.1
    clear_s: float = 1.0
    clear_margin: float = 0.1
    settle_band: float = 0.04
    settle_s: float = 0.1
    announce_max_s: float = 0.3
    reannounce_step: float = 0.15
    confidence_k: float = 2.0  # flag only when estimate + k std is below threshold (a rotor
    # carrying next to no thrust tells nothing about itself: its estimate wanders, its std grows)


@dataclass(frozen=True)
class IsolationEvent:
    rotor: int  # 0-based
    text: str
    severity: int


class RotorFailureIsolator:
    def __init__(self, n_rotors: int = 4, config: IsolationConfig = IsolationConfig()):
        self.n = n_rotors
        self.config = config
        self.reset()

    def reset(self) -> None:
        n = self.n
        self.flagged = np.zeros(n, dtype=bool)
        self.flag_time_us = np.full(n, -1, dtype=np.int64)
        self._below_since = [None] * n
        self._above_since = [None] * n
        self._announced_loss = [None] * n
        self._history: list[deque] = [deque() for _ in range(n)]

    @property
    def mask(self) -> int:
        return sum(1 << i for i, f in enumerate(self.flagged.tolist()) if f)

    def flag(self, i: int, now_us: int) -> None:
        """Flag rotor i now (a sudden loss proven by the fast path needs no trigger time)."""
        if not self.flagged[i]:
            self.flagged[i] = True
            self.flag_time_us[i] = now_us
            self._announced_loss[i] = None
            self._above_since[i] = None

    def _settled(self, i: int, now_us: int) -> bool:
        h = self._history[i]
        c = self.config
        if not h or (now_us - h[0][0]) < c.settle_s * 1e6 * 0.999:
            return False
        vals = [v for _, v in h]
        return max(vals) - min(vals) < c.settle_band

    def step(self, now_us: int, eta: np.ndarray, enabled: bool = True,
             std: np.ndarray | None = None, observable: np.ndarray | None = None) -> list[IsolationEvent]:
        """std: the estimate's standard deviation per rotor (None: taken as exact);
        observable: rotors carrying enough thrust to be judged (None: all)."""
        c = self.config
        events: list[IsolationEvent] = []
        # Plain floats and bools: four rotors a tick, where numpy scalar indexing dominated.
        etas = eta.tolist() if isinstance(eta, np.ndarray) else [float(x) for x in eta]
        stds = None if std is None else (std.tolist() if isinstance(std, np.ndarray) else [float(x) for x in std])
        obs = None if observable is None else (observable.tolist() if isinstance(observable, np.ndarray)
                                               else list(observable))
        flagged = self.flagged.tolist()
        settle_us = c.settle_s * 1e6
        for i in range(self.n):
            e = float(etas[i])
            e_hi = e + (c.confidence_k * float(stds[i]) if stds is not None else 0.0)
            if obs is not None and not obs[i] and not flagged[i]:
                e_hi = max(e_hi, c.threshold)  # asked for next to no thrust: nothing to judge
            h = self._history[i]
            h.append((now_us, e))
            while h and now_us - h[0][0] > settle_us:
                h.popleft()
            if not enabled:
                self._below_since[i] = self._above_since[i] = None
                continue
            if not flagged[i]:
                if e_hi < c.threshold:
                    if self._below_since[i] is None:
                        self._below_since[i] = now_us
                    if now_us - self._below_since[i] >= c.trigger_s * 1e6:
                        flagged[i] = self.flagged[i] = True
                        self.flag_time_us[i] = now_us
                        self._announced_loss[i] = None
                        self._above_since[i] = None
                else:
                    self._below_since[i] = None
            else:
                if e > c.threshold + c.clear_margin:
                    if self._above_since[i] is None:
                        self._above_since[i] = now_us
                    if now_us - self._above_since[i] >= c.clear_s * 1e6:
                        flagged[i] = self.flagged[i] = False
                        self._below_since[i] = None
                        if self._announced_loss[i] is not None:
                            events.append(IsolationEvent(i, f"Motor {i + 1} effectiveness restored", SEVERITY_INFO))
                        self._announced_loss[i] = None
                        continue
                else:
                    self._above_since[i] = None
            if flagged[i]:
                loss = min(max(1.0 - e, 0.0), 1.0)
                settled = self._settled(i, now_us)
                if self._announced_loss[i] is None:
                    # Name the loss once it has settled (or after announce_max_s), and only
                    # while the estimate still says failed.
                    due = settled or now_us - self.flag_time_us[i] >= c.announce_max_s * 1e6
                    if due and e < c.threshold:
                        events.append(self._event(i, loss))
                elif settled and loss >= self._announced_loss[i] + c.reannounce_step:
                    events.append(self._event(i, loss))
        return events

    def _event(self, i: int, loss: float) -> IsolationEvent:
        self._announced_loss[i] = loss
        return IsolationEvent(i, f"Motor {i + 1} failure detected ({round(100 * loss):d} % loss)", SEVERITY_CRITICAL)
