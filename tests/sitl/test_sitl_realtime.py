"""`m4 sitl --speed 1` on a machine a CPU hog keeps busy: lockstep slows simulated time, the
vehicle says so (STATUSTEXT and console, with the figure), and the ground station's 1 Hz
wall-clock heartbeat is not mistaken for a lost data link. Plus the monitor's own rules."""
import os
import re
import subprocess
import sys

import pytest

from mavlink.gcs import GcsClient
from sitl.realtime import RealTimeMonitor

BIN = os.path.dirname(sys.executable)  # the venv that runs the tests has `m4`
WARNING = re.compile(r"Real-time factor (\d+\.\d+)x of 1x asked")


def test_monitor_warns_below_nine_tenths_rate_limited_and_says_when_back():
    m = RealTimeMonitor(1.0, window_s=5.0, repeat_s=30.0)
    assert m.update(0.0, 0) is None
    assert m.update(5.0, int(4.6e6)) is None  # 0.92x: fine
    said = m.update(10.0, int(4.6e6 + 4.0e6))  # 0.80x
    assert said == ("Real-time factor 0.80x of 1x asked", True)
    times = [15.0 + 5 * k for k in range(10)]  # stays at 0.5x for 50 s
    sim = 8.6e6
    out = []
    for t in times:
        sim += 2.5e6
        out.append(m.update(t, int(sim)))
    assert [t for t, o in zip(times, out) if o] == [40.0]  # again 30 s after the first warning only
    sim += 5e6
    assert m.update(times[-1] + 5, int(sim)) == ("Real-time factor back to 1.00x of 1x", False)
    assert RealTimeMonitor(0.0).update(0.0, 0) is None and RealTimeMonitor(0.0).update(99.0, 1) is None


@pytest.mark.machine_exclusive  # its hogs would starve the other worker's tests too
def test_busy_machine_warns_and_keeps_the_data_link(tmp_path):
    from mavlink.link import free_port_offset
    offset = free_port_offset(1000, salt=os.getpid() + 17)
    env = dict(os.environ, M4_MAVLINK_PORT_OFFSET=str(offset))
    cmd = [os.path.join(BIN, "m4"), "sitl", "--speed", "1", "--duration", "3600",
           "--param", "NAV_DLL_ACT=2", "--param", "COM_DL_LOSS_T=1"]
    proc = subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.DEVNULL,
                            stderr=open(tmp_path / "sitl.err", "w"))
    gcs = GcsClient(f"udpin:127.0.0.1:{14550 + offset}", sysid=255, compid=190, timeout_s=2.0)
    hogs = []
    try:
        gcs.connect(120)
        assert gcs.wait_armable(120)
        gcs.arm()
        assert gcs.command(22, 0, 0, 0, float("nan"), float("nan"), float("nan"), 3.0) == 0  # takeoff
        # The hog: a busy loop per core and more, the vehicle below them in priority.
        for _ in range(2 * (os.cpu_count() or 1)):
            hogs.append(subprocess.Popen([sys.executable, "-c", "while True: pass"]))
        nice0 = os.getpriority(os.PRIO_PROCESS, proc.pid)
        os.setpriority(os.PRIO_PROCESS, proc.pid, min(19, nice0 + 5))
        since = len(gcs.statustexts)
        warn = gcs.recv(lambda m: m.get_type() == "STATUSTEXT" and WARNING.search(m.text), 300)
        assert warn is not None, list(gcs.statustexts)
        assert float(WARNING.search(warn.text).group(1)) < 0.9
        try:  # still hogged, but sharing fairly again (an unprivileged user may not lower nice)
            os.setpriority(os.PRIO_PROCESS, proc.pid, nice0)
        except PermissionError:
            pass
        # ... then 1.5 s of simulated time hovering under the hog with a 1 s data-link timeout
        t0 = gcs.recv(lambda m: m.get_type() == "ATTITUDE", 60).time_boot_ms
        assert gcs.recv(lambda m: m.get_type() == "ATTITUDE" and m.time_boot_ms > t0 + 1500, 600) is not None
        texts = list(gcs.statustexts)[since:]
        assert not any("ground control" in t.lower() or "failsafe" in t.lower() for t in texts), texts
        hb = gcs.recv(lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == gcs.target_system, 30)
        assert hb.system_status != 5 and gcs.armed() and gcs.mode() != "RTL"  # not MAV_STATE_CRITICAL
    finally:
        for h in hogs:
            h.kill()
            h.wait()
        gcs.close()
        proc.terminate()
        try:
            proc.wait(60)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    err = (tmp_path / "sitl.err").read_text()
    assert re.search(r"m4 sitl: Real-time factor \d+\.\d+x of 1x asked \(the machine is busy", err), err
