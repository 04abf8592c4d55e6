"""Kill -9 / restart cycles of `m4 sitl` with default options, as a user would meet them:
set a parameter and upload mission, fence and rally over MAVLink, arm and fly the mission,
SIGKILL the process at a random moment, start it again in the same folder and check that
parameters, mission, fence and rally are exactly as before, that the vehicle boots disarmed
and that the killed flight's ULog reads to within a second of the kill.

    python -m bench.kill_cycles --cycles 20      # the tally, as JSON
    run_cycles(workdir, cycles=3, seed=1)        # what tests/sitl/test_storage_kill.py runs

Only the port offset ($M4_MAVLINK_PORT_OFFSET) differs from a plain `m4 sitl`, so runs never
talk to another SITL on the machine; the storage is ./m4-sitl/0 under `workdir`.
"""
from __future__ import annotations

import glob
import os
import signal
import subprocess
import sys
import time

import numpy as np

from flightstack import mav_enums as mav
from flightstack.topics import MissionItem, MissionType

LAT, LON = 473977420, 85455940
REL, INT = mav.FRAME_GLOBAL_RELATIVE_ALT_INT, mav.FRAME_GLOBAL_INT
MISSION = [MissionItem(seq=0, frame=REL, command=mav.NAV_TAKEOFF, param4=float("nan"), x=LAT, y=LON, z=5.0,
                       current=1)] + \
    [MissionItem(seq=i, frame=REL, command=mav.NAV_WAYPOINT, param2=0.5, x=LAT + 900 * i, y=LON + 700 * (i % 2),
                 z=5.0) for i in range(1, 5)]
FENCE = [MissionItem(seq=i, frame=INT, command=mav.NAV_FENCE_POLYGON_VERTEX_INCLUSION, param1=4.0, x=LAT + dx,
                     y=LON + dy, mission_type=MissionType.FENCE)
         for i, (dx, dy) in enumerate([(-5000, -5000), (-5000, 5000), (5000, 5000), (5000, -5000)])]
RALLY = [MissionItem(seq=0, frame=REL, command=mav.NAV_RALLY_POINT, x=LAT + 300, y=LON - 200, z=15.0,
                     mission_type=MissionType.RALLY)]
PLANS = {0: MISSION, 1: FENCE, 2: RALLY}


def _fields(it: MissionItem) -> tuple:
    return (it.seq, it.frame, it.command, it.param1, it.param2, it.param3, str(it.param4), it.x, it.y,
            it.z, it.autocontinue)


def m4_command() -> list[str]:
    exe = os.path.join(os.path.dirname(sys.executable), "m4")
    return [exe] if os.path.exists(exe) else [sys.executable, "-m", "sitl.cli"]


class Vehicle:
    """One `m4 sitl` process (default options) and a pymavlink GCS talking to it."""

    def __init__(self, workdir: str, offset: int, connect_timeout_s: float = 120.0):
        from mavlink.gcs import GcsClient
        env = dict(os.environ, M4_MAVLINK_PORT_OFFSET=str(offset))
        root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
        env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
        os.makedirs(workdir, exist_ok=True)
        self.stderr_path = os.path.join(workdir, f"sitl-{time.monotonic_ns()}.err")
        self._err = open(self.stderr_path, "w")
        self.proc = subprocess.Popen(m4_command() + ["sitl"], cwd=workdir, env=env,
                                     stdout=subprocess.DEVNULL, stderr=self._err)
        self.gcs = GcsClient(f"udpin:127.0.0.1:{14550 + offset}", sysid=255, compid=190, timeout_s=1.0)
        try:
            self.gcs.connect(connect_timeout_s)
        except Exception:
            self.kill()
            raise

    def console(self) -> str:
        self._err.flush()
        return open(self.stderr_path).read()

    def sim_time_us(self, timeout_s: float = 5.0) -> int:
        m = self.gcs.recv(lambda m: m.get_type() == "ATTITUDE", timeout_s)
        if m is None:
            raise TimeoutError("no ATTITUDE from the vehicle")
        return int(m.time_boot_ms) * 1000

    def kill(self) -> None:
        if self.proc.poll() is None:
            os.kill(self.proc.pid, signal.SIGKILL)
        self.proc.wait(30)
        self.gcs.close()
        self._err.close()


def _snapshot(v: Vehicle) -> dict:
    return {"params": {k: val[0] for k, val in v.gcs.param_list(30).items()},
            "plans": {mt: [_fields(i) for i in v.gcs.download(mt)] for mt in PLANS}}


def _newest_log(storage: str) -> str | None:
    logs = sorted(glob.glob(os.path.join(storage, "log", "*", "*.ulg")))
    return logs[-1] if logs else None


def run_cycles(workdir: str, cycles: int = 20, seed: int = 0, max_flight_s: float = 25.0,
               offset: int | None = None, progress=None) -> dict:
    """Returns the tally: per cycle whether storage was intact, the vehicle disarmed and
    the killed flight's log readable to within 1 s of the kill."""
    from flightstack.logger import read_ulog
    from mavlink.link import free_port_offset
    rng = np.random.default_rng(seed)
    offset = free_port_offset(2000, salt=os.getpid()) if offset is None else offset
    storage = os.path.join(workdir, "m4-sitl", "0")
    rows = []
    v = Vehicle(workdir, offset)
    try:
        for mt, items in PLANS.items():  # the user's set-up, once
            if v.gcs.upload(items, mt) != 0:
                raise RuntimeError(f"upload of plan type {mt} refused")
        for k in range(cycles):
            cruise = round(float(rng.uniform(3.0, 12.0)), 2)
            v.gcs.param_set("MPC_XY_CRUISE", cruise)  # a fresh value each cycle, confirmed
            before = _snapshot(v)
            if not v.gcs.wait_armable(120):
                raise RuntimeError("vehicle never became armable")
            v.gcs.arm()
            v.gcs.command(300, 0, 0)  # MISSION_START
            t_arm = v.sim_time_us()
            delay_s = float(rng.uniform(0.5, max_flight_s))
            last = t_arm
            while last < t_arm + delay_s * 1e6:
                last = v.sim_time_us()
            v.kill()
            log = _newest_log(storage)
            log_end = read_ulog(log, warn=False).last_timestamp_us() if log else -1
            v = Vehicle(workdir, offset)
            after = _snapshot(v)
            disarmed = not v.gcs.armed() and v.gcs.recv(
                lambda m: m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1 and m.base_mode & 128, 2.0) is None
            row = {"cycle": k, "killed_after_s": round(delay_s, 2), "params_intact": after["params"] == before["params"],
                   "plans_intact": after["plans"] == before["plans"], "disarmed": bool(disarmed),
                   "log": os.path.relpath(log, workdir) if log else None,
                   "log_lag_s": round((last - log_end) * 1e-6, 3) if log else None,
                   "console_errors": [ln for ln in v.console().splitlines() if "damaged" in ln or "Traceback" in ln]}
            row["log_readable"] = bool(log) and log_end >= last - 1_000_000
            row["ok"] = row["params_intact"] and row["plans_intact"] and row["disarmed"] and row["log_readable"] \
                and not row["console_errors"]
            rows.append(row)
            if progress:
                progress(row)
    finally:
        v.kill()
    return {"cycles": len(rows), "ok": sum(r["ok"] for r in rows), "seed": seed, "rows": rows}
