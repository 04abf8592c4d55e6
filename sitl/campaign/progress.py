"""A progress bar with ETA on stderr (a redrawn line on a terminal, a line every ~10 % or
30 s otherwise, so CI logs stay short)."""
from __future__ import annotations

import sys
import time


def _hms(s: float) -> str:
    s = int(max(0, s))
    return f"{s // 3600:d}:{s // 60 % 60:02d}:{s % 60:02d}"


class Progress:
    def __init__(self, total: int, done_before: int = 0, label: str = "", stream=None, enabled: bool = True):
        self.total, self.done = total, done_before
        self.start_done = done_before
        self.ok = self.bad = self.err = 0
        self.label = label
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = time.monotonic()
        self._last_line = 0.0
        self._last_pct = -1
        self._last_done = -1

    def update(self, row: dict) -> None:
        self.done += 1
        status = row.get("status")
        self.ok += status == "passed"
        self.bad += status == "failed"
        self.err += status == "error"
        self.draw()

    def line(self) -> str:
        elapsed = time.monotonic() - self.t0
        new = self.done - self.start_done
        rate = new / elapsed * 60 if elapsed > 0 and new else 0.0
        eta = (self.total - self.done) / (rate / 60) if rate else float("nan")
        width = 30
        filled = int(width * self.done / self.total) if self.total else width
        bar = "#" * filled + "-" * (width - filled)
        eta_s = _hms(eta) if eta == eta else "--:--:--"
        return (f"{self.label} [{bar}] {self.done}/{self.total}  pass {self.ok} fail {self.bad} "
                f"err {self.err}  {rate:.1f} runs/min  elapsed {_hms(elapsed)}  ETA {eta_s}")

    def draw(self, final: bool = False) -> None:
        if not self.enabled:
            return
        if self.tty:
            self.stream.write("\r" + self.line() + ("\n" if final else ""))
            self.stream.flush()
            return
        now = time.monotonic()
        pct = int(10 * self.done / self.total) if self.total else 10
        if (final and self._last_done != self.done) or pct != self._last_pct or now - self._last_line > 30:
            self._last_pct, self._last_line, self._last_done = pct, now, self.done
            self.stream.write(self.line() + "\n")
            self.stream.flush()
