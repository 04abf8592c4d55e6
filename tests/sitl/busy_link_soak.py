"""Soak, by hand (not part of the suite): `m4 sitl --speed 1` hovering for WALL_S wall seconds
with a pymavlink ground station sending its 1 Hz heartbeat, while one busy loop per core
hogs the machine. Prints one JSON line: data-link-loss failsafes seen (want 0), the vehicle's
real-time-factor warnings, vehicle heartbeats received per wall second, sim time flown.

    PYTHONPATH=. python tests/sitl/busy_link_soak.py [WALL_S]     # with the project's venv active
"""
import json
import os
import subprocess
import sys
import tempfile
import time

from mavlink.gcs import GcsClient
from mavlink.link import free_port_offset


def main(wall_s: float = 600.0) -> int:
    offset = free_port_offset(1000, salt=os.getpid())
    tmp = tempfile.mkdtemp(prefix="m4-soak-")
    env = dict(os.environ, M4_MAVLINK_PORT_OFFSET=str(offset))
    sitl = subprocess.Popen([os.path.join(os.path.dirname(sys.executable), "m4"), "sitl", "--speed", "1",
                             "--param", "NAV_DLL_ACT=2", "--param", "COM_DL_LOSS_T=2"],
                            cwd=tmp, env=env, stdout=subprocess.DEVNULL, stderr=open(os.path.join(tmp, "err"), "w"))
    gcs = GcsClient(f"udpin:127.0.0.1:{14550 + offset}", timeout_s=2.0)
    hogs = []
    try:
        gcs.connect(300)
        assert gcs.wait_armable(300)
        gcs.arm()
        gcs.command(22, 0, 0, 0, float("nan"), float("nan"), float("nan"), 3.0)
        hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(os.cpu_count() or 1)]
        since = len(gcs.statustexts)
        t0 = time.monotonic()
        beats, first_ms, last_ms = 0, None, None
        while time.monotonic() - t0 < wall_s:
            m = gcs.recv(lambda m: m.get_type() in ("HEARTBEAT", "ATTITUDE"), 1.0)
            if m is None:
                continue
            if m.get_type() == "HEARTBEAT" and m.get_srcSystem() == gcs.target_system:
                beats += 1
            elif m.get_type() == "ATTITUDE":
                first_ms = m.time_boot_ms if first_ms is None else first_ms
                last_ms = m.time_boot_ms
        wall = time.monotonic() - t0
        texts = list(gcs.statustexts)[since:]
        dl = [t for t in texts if "ground control" in t.lower()]
        rtf = [t for t in texts if t.startswith("Real-time factor")]
        sim = (last_ms - first_ms) / 1000 if first_ms is not None else 0.0
        print(json.dumps({"wall_s": round(wall, 1), "sim_s": round(sim, 1), "rtf": round(sim / wall, 3),
                          "datalink_failsafes": len(dl), "rtf_warnings": len(rtf), "rtf_texts": rtf[:5],
                          "vehicle_heartbeats_per_wall_s": round(beats / wall, 3),
                          "other_texts": [t for t in texts if t not in rtf][:10]}))
        return 0 if not dl else 1
    finally:
        for h in hogs:
            h.kill()
        gcs.close()
        sitl.terminate()
        sitl.wait(60)


if __name__ == "__main__":
    sys.exit(main(float(sys.argv[1]) if len(sys.argv) > 1 else 600.0))
