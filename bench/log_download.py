"""Flight-log download throughput with MAVSDK's LogFiles plugin (mavsdk 4.1.0, unmodified)
from `m4 sitl` on loopback, for the ULog of a 10-minute flight. On a 1-minute log of the
same flight, in the same run: the baseline (the endpoint alone, log passes only at the 100 Hz
tick, as before the lockstep's idle hook served them) and the download with 10 % of LOG_DATA
dropped on the way (a real UDP relay; MAVSDK re-requests).

    python -m bench.log_download [--minutes 10]

The 10-minute log is a real ULog: the logged topics of a flown stage2-waypoints run,
repeated with shifted timestamps until it covers 10 minutes (flying 10 minutes would take
longer than the bench should). Figures, never assertions.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np

from mavlink.log_client import LossyRelay, mavsdk_download

_RECORDED: dict = {}


def _recorded_flight():
    """Every publication of one flown stage2-waypoints run (recorded once per process)."""
    if not _RECORDED:
        from sitl.scenarios.runner import run_scenario
        from sitl.scenarios.schema import load
        rec = []

        def on_sim(sim):
            _RECORDED["params"] = sim.params
            sim.bus.taps.append(rec.append)
        run_scenario(load("stage2-waypoints"), write_logs=False, on_sim=on_sim)
        _RECORDED["rec"] = rec
    return _RECORDED["rec"], _RECORDED["params"]


def make_flight_log(path: str, minutes: float = 10.0) -> dict:
    """A ULog of `minutes` of flight from the topics of one flown stage2-waypoints run."""
    from flightstack.logger.ulog_logger import UlogLogger
    rec, params = _recorded_flight()
    t0 = rec[0].timestamp_us
    rec = [m for m in rec if m.timestamp_us - t0 <= minutes * 60e6]  # a short log: the start only
    block = rec[-1].timestamp_us - t0 + 1000
    n = int(np.ceil(minutes * 60e6 / block))
    log = UlogLogger(path, params, start_timestamp_us=t0, fsync_on_close=False)
    for k in range(n):
        shift = k * block
        for m in rec:
            if shift == 0:
                log.tap(m)
                continue
            kw = {"timestamp_us": m.timestamp_us + shift}
            if getattr(m, "timestamp_sample_us", None) is not None and dataclasses.is_dataclass(m):
                kw["timestamp_sample_us"] = m.timestamp_sample_us + shift
            try:
                log.tap(dataclasses.replace(m, **kw))
            except (TypeError, ValueError):
                log.tap(m)
        log.flush()
    log.close()
    return {"flight_s": round(n * block * 1e-6, 1), "recorded_block_s": round(block * 1e-6, 1),
            "bytes": os.path.getsize(path)}


def _endpoint_only(storage: str, out: str, index: int) -> dict:
    """Baseline: the endpoint alone, polled every 10 ms of wall time (m4 sitl's edge rate)."""
    from flightstack.bus import Bus
    from flightstack.params import ParamStore
    from mavlink.endpoint import MavlinkEndpoint
    from mavlink.link import LinkConfig
    ports = []
    for _ in range(4):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        ports.append(s)
    g, gr, a, ar = [s.getsockname()[1] for s in ports]
    for s in ports:
        s.close()
    ep = MavlinkEndpoint(Bus(), ParamStore.default(), links=(LinkConfig("gcs", g, gr, link_id=0, mode="normal"),
                                                             LinkConfig("api", a, ar, link_id=1, mode="onboard")),
                         log_storage=storage)
    ep.start()
    stop = threading.Event()

    def loop():
        now = 0
        while not stop.is_set():
            now += 10_000
            ep.poll(now)
            time.sleep(0.01)
    th = threading.Thread(target=loop, daemon=True)
    th.start()
    try:
        return mavsdk_download(ar, out, index)
    finally:
        stop.set()
        th.join(2)
        ep.close()


def _sitl_download(storage: str, out: str, loss: float, index: int) -> dict:
    from mavlink.link import free_port_offset
    off = free_port_offset(4000, salt=os.getpid())
    env = dict(os.environ, M4_MAVLINK_PORT_OFFSET=str(off))
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
    proc = subprocess.Popen([sys.executable, "-m", "sitl.cli", "sitl", "--storage", storage], cwd=storage,
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    relay = None
    try:
        port = 14540 + off
        if loss > 0:
            relay = LossyRelay(port, 14580 + off, loss, seed=1)
            port = relay.client_port
        r = mavsdk_download(port, out, index)
        if relay is not None:
            r["log_data_dropped"] = relay.dropped
        return r
    finally:
        if relay is not None:
            relay.close()
        proc.terminate()
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()


def run(minutes: float = 10.0, lossy_minutes: float = 0.1) -> dict:
    with tempfile.TemporaryDirectory(prefix="m4-logdl-") as d:
        storage = os.path.join(d, "storage")
        day = os.path.join(storage, "log", "2026-01-01")
        os.makedirs(day)
        # ids 0, 1, 2 (oldest first)
        tiny, short, long_ = (os.path.join(day, n) for n in ("10_00_00.ulg", "11_00_00.ulg", "12_00_00.ulg"))
        out = {f"log_{lossy_minutes:g}min": make_flight_log(tiny, lossy_minutes),
               "log_1min": make_flight_log(short, 1.0), f"log_{minutes:g}min": make_flight_log(long_, minutes)}
        print(json.dumps(out), file=sys.stderr, flush=True)
        # MAVSDK re-asks for a lost block only after its last block arrived or a 0.5 s
        # timeout, so the lossy case runs on a short log.
        cases = (("m4_sitl", long_, lambda o: _sitl_download(storage, o, 0.0, 2)),
                 ("m4_sitl_1min", short, lambda o: _sitl_download(storage, o, 0.0, 1)),
                 ("baseline_tick_only_1min", short, lambda o: _endpoint_only(storage, o, 1)),
                 (f"m4_sitl_{lossy_minutes:g}min_10pct_log_data_dropped", tiny,
                  lambda o: _sitl_download(storage, o, 0.10, 0)))
        for name, src, fn in cases:
            dst = os.path.join(d, f"{name}.ulg")
            r = fn(dst)
            r["byte_identical"] = os.path.exists(dst) and open(dst, "rb").read() == open(src, "rb").read()
            r["mb_per_s"] = round(r["size"] / r["wall_s"] / 1e6, 2)
            r["wall_s"] = round(r["wall_s"], 2)
            out[name] = r
            print(json.dumps({name: r}), file=sys.stderr, flush=True)
            if os.path.exists(dst):
                os.unlink(dst)
        out["load_average_1min"] = round(os.getloadavg()[0], 1)
        return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.log_download")
    ap.add_argument("--minutes", type=float, default=10.0)
    a = ap.parse_args(argv)
    print(json.dumps(run(a.minutes)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
