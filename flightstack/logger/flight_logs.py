"""Flight logs on the vehicle, as PX4's logger keeps them: one ULog per flight in
<storage>/log/YYYY-MM-DD/HH_MM_SS.ulg (UTC wall time at the start), started and stopped by
arming as SDLOG_MODE says:

    -1 off | 0 arm..disarm (default) | 1 boot..disarm, then per arming | 2 boot..shutdown
    3 as 0 | 4 first arm..shutdown

    logs = FlightLogs(storage_dir, params)
    bus.taps.append(logs.tap)      # one permanent tap; it forwards to the open log
    ...
    logs.close()

Each file is a UlogLogger: its writer thread flushes every half second, so a vehicle killed
with SIGKILL leaves a file that reads to about its last second.
"""
from __future__ import annotations

import os
import time
from typing import Any, Callable

from flightstack.logger.ulog_logger import UlogLogger
from flightstack.topics import ArmingState, VehicleStatus

LOG_SUBDIR = "log"
MODE_OFF, MODE_ARMED, MODE_BOOT_TO_DISARM, MODE_BOOT_TO_SHUTDOWN, MODE_AUX1, MODE_FIRST_ARM = -1, 0, 1, 2, 3, 4


def log_root(storage_dir: str) -> str:
    return os.path.join(storage_dir, LOG_SUBDIR)


def list_logs(storage_dir: str | None) -> list[str]:
    """Every .ulg under <storage>/log/<date>/, oldest first (the names sort by time)."""
    if not storage_dir:
        return []
    root = log_root(storage_dir)
    out = []
    try:
        days = sorted(os.listdir(root))
    except OSError:
        return []
    for day in days:
        d = os.path.join(root, day)
        if not os.path.isdir(d):
            continue
        try:
            names = sorted(n for n in os.listdir(d) if n.endswith(".ulg"))
        except OSError:
            continue
        out.extend(os.path.join(d, n) for n in names)
    return out


class FlightLogs:
    def __init__(self, storage_dir: str, params, info: dict[str, Any] | None = None,
                 clock: Callable[[], float] = time.time, **logger_opts):
        self.dir = log_root(storage_dir)
        self.params = params
        self.info = dict(info or {})
        self.clock = clock
        self.logger_opts = logger_opts
        self.mode = int(params.get("SDLOG_MODE"))  # read once, as PX4's logger does at start
        self.current: UlogLogger | None = None
        self.paths: list[str] = []  # files this run wrote
        self._armed = False
        self._ever_armed = False
        self._booted = False

    def _path_now(self) -> str:
        t = self.clock()
        day = time.strftime("%Y-%m-%d", time.gmtime(t))
        base = os.path.join(self.dir, day, time.strftime("%H_%M_%S", time.gmtime(t)))
        path, k = base + ".ulg", 1
        while os.path.exists(path) or path in self.paths:  # two flights in one second
            path, k = f"{base}_{k}.ulg", k + 1
        return path

    def _start(self, now_us: int) -> None:
        if self.current is not None:
            return
        path = self._path_now()
        self.current = UlogLogger(path, self.params, info=self.info, start_timestamp_us=now_us,
                                  utc_start_us=int(self.clock() * 1e6), **self.logger_opts)
        self.paths.append(path)

    def _stop(self) -> None:
        if self.current is not None:
            self.current.close()
            self.current = None

    def tap(self, msg) -> None:
        if not self._booted:
            self._booted = True
            if self.mode in (MODE_BOOT_TO_DISARM, MODE_BOOT_TO_SHUTDOWN):
                self._start(msg.timestamp_us)
        if msg.__class__ is VehicleStatus:
            armed = msg.arming_state == ArmingState.ARMED
            if armed != self._armed:
                self._armed = armed
                self._on_arming(armed, msg.timestamp_us)
        cur = self.current
        if cur is not None:
            cur.tap(msg)

    def _on_arming(self, armed: bool, now_us: int) -> None:
        m = self.mode
        if armed:
            first = not self._ever_armed
            self._ever_armed = True
            if m in (MODE_ARMED, MODE_AUX1, MODE_BOOT_TO_DISARM) or (m == MODE_FIRST_ARM and first):
                self._start(now_us)
        elif m in (MODE_ARMED, MODE_AUX1, MODE_BOOT_TO_DISARM):
            self._stop()

    def close(self) -> None:
        self._stop()
