"""A process killed with SIGKILL mid-flight leaves a log pyulog reads up to ~its last second."""
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest
from pyulog import ULog

from flightstack.logger import read_ulog

CHILD = textwrap.dedent("""
    import sys, time
    import numpy as np
    from flightstack import topics as t
    from flightstack.bus import Bus
    from flightstack.logger import UlogLogger
    from flightstack.params import ParamStore
    bus = Bus()
    log = UlogLogger(sys.argv[1], ParamStore.default())
    log.attach(bus)
    q = np.array([1.0, 0, 0, 0])
    start = time.monotonic()
    k = 0
    while True:  # paced at real time: 1 ms of sim per 1 ms of wall time
        ts = k * 1000
        bus.publish(t.VehicleState(ts, ts, np.array([ts * 1e-6, 0, -5.0]), np.zeros(3), q, np.zeros(3)))
        if k % 100 == 0:
            print(ts, flush=True)
        k += 1
        lag = start + k * 1e-3 - time.monotonic()
        if lag > 0:
            time.sleep(lag)
""")


def test_sigkill_leaves_a_readable_log(tmp_path):
    path = tmp_path / "killed.ulg"
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(path)], stdout=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        last = 0
        while last < 2_500_000 and time.monotonic() < deadline:
            line = proc.stdout.readline()
            assert line, "child died early"
            last = int(line)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait()
        proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL
    u = ULog(str(path))  # pyulog itself copes
    lpos = u.get_dataset("vehicle_local_position").data
    assert lpos["timestamp"][-1] >= last - 1_000_000  # lost at most ~the last second
    assert lpos["x"][-1] == pytest.approx(lpos["timestamp"][-1] * 1e-6, rel=1e-6)
    assert len(u.initial_parameters) > 0
    r = read_ulog(path, warn=False)  # ours agrees and says whether the tail was cut
    assert r.last_timestamp_us() == lpos["timestamp"][-1]
    assert r.scan.good_bytes <= r.scan.file_bytes
