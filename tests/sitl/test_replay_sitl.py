"""An `m4 sitl` session driven over real UDP replays bit for bit from its log folder: the
journal holds every inbound command and parameter change at its simulated time."""
import os
import subprocess
import sys

from mavlink.gcs import GcsClient
from sitl.replay import replay_folder

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _free_offset() -> int:
    from mavlink.link import free_port_offset
    return free_port_offset(4000, salt=os.getpid())


def test_sitl_session_replays_bit_for_bit(tmp_path):
    off = _free_offset()
    logs = tmp_path / "session"
    # Build (and cache) the compiled NMPC here, with no clock running: on a clean clone the
    # SITL's start-up would otherwise compile it inside connect()'s wall-clock wait.
    from sitl.sim import SimOptions, Simulation
    Simulation(SimOptions()).close()
    proc = subprocess.Popen([sys.executable, "-m", "sitl.cli", "sitl", "--speed", "1", "--duration", "10",
                             "--log-dir", str(logs)], cwd=ROOT, env=dict(os.environ, M4_MAVLINK_PORT_OFFSET=str(off)),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    gcs = GcsClient(f"udpin:127.0.0.1:{14550 + off}", sysid=255, compid=190, timeout_s=1.0)
    try:
        gcs.connect(120)  # start-up: allow for a loaded machine
        gcs.param_set("MIS_TAKEOFF_ALT", 3.0)
        assert gcs.wait_armable(120)
        gcs.arm()
        gcs.set_mode("TAKEOFF")
    finally:
        gcs.close()
        _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    rep = replay_folder(str(logs), str(tmp_path / "replay"))
    assert rep["inputs_replayed"] >= 3  # the parameter, ARM, the mode change (+ GCS heartbeats)
    assert rep["bit_identical"], rep["max_diff"]
    assert rep["max_diff"]["position_m"] == 0.0
