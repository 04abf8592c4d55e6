"""`m4 sitl` as a subprocess with MAVSDK (the `mavsdk` package: its own C++ core through
ctypes, the synchronous API) connected on the API link, as a MAVSDK user connects to PX4
SITL. Each SITL gets its own block of ports ($M4_MAVLINK_PORT_OFFSET from the free-port
helper), so several run side by side.

Waits are on conditions with generous timeouts; speeds and rates are measured in simulated
time (ATTITUDE's time_boot_ms), never in wall time."""
from __future__ import annotations

import math
import os
import subprocess
import sys
import threading
import time

from mavsdk import ComponentType, Configuration, Mavsdk

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BIN = os.path.dirname(sys.executable)  # the venv running the tests has the `m4` script
START_TIMEOUT_S = 120  # start-up builds the NMPC: allow for a loaded machine
WALL_PER_SIM_S = 20  # wall seconds allowed per simulated second before a wait gives up
# Faster than real time, as PX4's MAVSDK tests run their SITL: every wait and rate here is in
# simulated time, and lockstep slows (never skips) when the machine cannot keep the pace.
SITL_SPEED = "4"


def _die_with_parent() -> None:
    """Linux: SIGTERM the SITL if the test process dies without tearing its fixture down."""
    try:
        import ctypes
        import signal
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def wait_for(pred, timeout_s: float, poll_s: float = 0.05):
    """pred()'s first truthy value within timeout_s (wall), else None."""
    end = time.monotonic() + timeout_s
    while True:
        v = pred()
        if v:
            return v
        if time.monotonic() > end:
            return None
        time.sleep(poll_s)


class SimClock:
    """Simulated time as MAVSDK sees it: ATTITUDE's timestamp, kept by a subscription."""

    def __init__(self, telemetry):
        self.t_us = 0
        self._lock = threading.Lock()
        self._euler = None
        telemetry.subscribe_attitude_euler(self._on_euler)

    def _on_euler(self, e, *_):
        with self._lock:
            self.t_us = max(self.t_us, int(e.timestamp_us))
            self._euler = e

    @property
    def now_s(self) -> float:
        return self.t_us * 1e-6

    @property
    def euler(self):
        return self._euler

    def wait_sim(self, seconds: float) -> bool:
        """Block until `seconds` of simulated time have passed."""
        end = self.t_us + seconds * 1e6
        return wait_for(lambda: self.t_us >= end, WALL_PER_SIM_S * seconds + 60) is not None

    def until(self, pred, sim_s: float):
        """pred()'s first truthy value within `sim_s` of simulated time, else None. A loaded
        machine slows the SITL, not the verdict (the wall-clock cap only stops a hung one)."""
        end, got = self.t_us + sim_s * 1e6, []

        def check():
            v = pred()
            if v:
                got.append(v)
            return bool(v) or self.t_us > end
        wait_for(check, WALL_PER_SIM_S * sim_s + 60)
        return got[0] if got else None


class MavsdkSitl:
    """One `m4 sitl` and one MAVSDK instance connected to its API link."""

    def __init__(self, log_dir: str, params: dict | None = None, salt: int = 0):
        from mavlink.link import free_port_offset
        self.offset = free_port_offset(1000, salt=os.getpid() + salt)
        self.log_dir = log_dir
        env = dict(os.environ, M4_MAVLINK_PORT_OFFSET=str(self.offset))
        cmd = [os.path.join(BIN, "m4"), "sitl", "--speed", SITL_SPEED, "--duration", "900", "--log-dir", log_dir]
        for k, v in (params or {}).items():
            cmd += ["--param", f"{k}={v}"]
        self.proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                                     stderr=open(os.path.join(log_dir, "sitl.err"), "w"),
                                     preexec_fn=_die_with_parent)
        self.mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        try:
            self.mavsdk.add_any_connection(f"udpin://127.0.0.1:{14540 + self.offset}")
            self.system = self.mavsdk.first_autopilot(START_TIMEOUT_S)
            assert self.system is not None, "no autopilot on the API link"
        except BaseException:
            self.close()
            raise

    def close(self) -> int | None:
        """Stop MAVSDK, then the SITL (SIGTERM: it flushes its logs). The SITL's exit status."""
        if self.proc.returncode is not None:
            return self.proc.returncode
        try:
            self.mavsdk.destroy()
        finally:
            self.proc.terminate()
        try:
            return self.proc.wait(30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            return None


def wait_healthy(telemetry, timeout_s: float = 300) -> bool:
    """MAVSDK's examples: global position and home OK before arming."""
    def ok():
        h = telemetry.health()
        return h.is_global_position_ok and h.is_home_position_ok and h.is_armable
    return wait_for(ok, timeout_s) is not None


def ned_of(position, home) -> tuple[float, float, float]:
    """North, east, down (m) of a MAVSDK Position from a MAVSDK home Position."""
    r = 6378137.0
    n = math.radians(position.latitude_deg - home.latitude_deg) * r
    e = math.radians(position.longitude_deg - home.longitude_deg) * r * math.cos(math.radians(home.latitude_deg))
    return n, e, -(position.absolute_altitude_m - home.absolute_altitude_m)


def read_ulog(log_dir: str, topic: str):
    """(t_s, {field: array}) of one topic in the SITL's flight.ulg (after close())."""
    import numpy as np
    from pyulog import ULog
    ulog = ULog(os.path.join(log_dir, "flight.ulg"), [topic])
    d = ulog.data_list[0].data
    return np.asarray(d["timestamp"]) * 1e-6, d
