"""`m4 sitl` as a subprocess, driven over real UDP: pymavlink (our GcsClient) for the
mission round trip, every command's ACK, parameters and INJECT_FAILURE; then MAVProxy,
unmodified, loads a waypoint file, arms, starts the mission and the mission completes.

The SITL runs with $M4_MAVLINK_PORT_OFFSET so it never talks to another SITL on this
machine; otherwise it is exactly what a user starts."""
import os
import subprocess
import sys
import threading
import time

import pytest

from flightstack.topics import MissionItem
from mavlink.gcs import GcsClient, GcsRefused

from mav_harness import FENCE, RALLY, square

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BIN = os.path.dirname(sys.executable)  # the environment running the tests (MAVProxy's script)
M4 = [sys.executable, "-m", "sitl.cli"]  # the m4 command of the code under test


def _free_offset() -> int:
    from mavlink.link import free_port_offset
    return free_port_offset(1000, salt=os.getpid())


OFFSET = _free_offset()
GCS_REMOTE, OBSERVER = 14550 + OFFSET, 14560 + OFFSET


def _fields(it):
    return (it.seq, it.frame, it.command, it.param1, it.param2, it.param3, str(it.param4), it.x, it.y, it.z,
            it.autocontinue)


@pytest.fixture(scope="module")
def sitl(tmp_path_factory):
    logs = tmp_path_factory.mktemp("sitl")
    # Build (and cache) the compiled NMPC here, with no clock running: on a clean clone the
    # SITL's start-up would otherwise compile it inside connect()'s wall-clock wait.
    from sitl.sim import SimOptions, Simulation
    Simulation(SimOptions()).close()
    env = dict(os.environ, M4_MAVLINK_PORT_OFFSET=str(OFFSET))
    cmd = [*M4, "sitl", "--speed", "1", "--duration", "600", "--log-dir", str(logs)]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    gcs = GcsClient(f"udpin:127.0.0.1:{GCS_REMOTE}", sysid=255, compid=190, timeout_s=1.0)
    try:
        gcs.connect(90)  # start-up builds the NMPC: allow for a loaded machine
    except Exception:
        proc.kill()
        raise
    yield proc, gcs, logs
    gcs.close()
    proc.terminate()
    try:
        proc.wait(20)
    except subprocess.TimeoutExpired:
        proc.kill()


def test_mission_round_trip(sitl):
    _, gcs, _ = sitl
    plans = {0: square(4, alt=5.0), 1: FENCE, 2: RALLY}
    for mt, items in plans.items():
        assert gcs.upload(items, mt) == 0
    for mt, items in plans.items():
        assert [_fields(i) for i in gcs.download(mt)] == [_fields(i) for i in items]


def test_invalid_mission_refused_and_old_kept(sitl):
    _, gcs, _ = sitl
    bad = square(2) + [MissionItem(seq=3, frame=6, command=31337, x=473977420, y=85455940, z=5.0)]
    with pytest.raises(GcsRefused) as e:
        gcs.upload(bad, 0)
    assert e.value.result != 0
    assert len(gcs.download(0)) == 5  # the square from before is still there


def test_every_command_is_acked(sitl):
    _, gcs, _ = sitl
    nan = float("nan")
    commands = [
        (176, 1, 4, 3), (176, 1, 3, 0), (176, 1, 4, 2), (176, 1, 4, 5), (176, 1, 4, 6), (176, 1, 6, 0),
        (176, 1, 4, 3), (178, 1, 5.0, -1), (179, 1), (192, -1, 1, 0, nan, 47.3978, 8.5456, 500.0),
        (22,), (21,), (20,), (300, 0, 0), (400, 0), (31337,),
    ]
    results = {}
    for cmd, *params in commands:
        results[cmd] = gcs.command(cmd, *params, timeout_s=1.5)
        assert results[cmd] in (0, 1, 2, 3, 4), (cmd, results[cmd])
    assert results[31337] == 3  # unknown -> UNSUPPORTED
    assert gcs.set_mode("HOLD") == 0
    assert gcs.wait_armable(120), "SYS_STATUS never reported PREARM_CHECK healthy"
    assert gcs.arm() == 0 and gcs.disarm() == 0


def test_params_round_trip(sitl):
    _, gcs, _ = sitl
    names = gcs.param_list(timeout_s=15)
    assert "MIS_TAKEOFF_ALT" in names and [v[1] for v in names.values()] == list(range(len(names)))
    old = gcs.param_get("MIS_TAKEOFF_ALT")
    assert gcs.param_set("MIS_TAKEOFF_ALT", 3.5) == 3.5 and gcs.param_get("MIS_TAKEOFF_ALT") == 3.5
    with pytest.raises(GcsRefused, match="refused"):
        gcs.param_set("MIS_TAKEOFF_ALT", -5.0)
    assert gcs.param_get("MIS_TAKEOFF_ALT") == 3.5
    gcs.param_set("MIS_TAKEOFF_ALT", old)


def test_inject_failure_gated_and_ungated(sitl):
    _, gcs, _ = sitl
    gcs.param_set("SYS_FAILURE_EN", 0)
    with pytest.raises(GcsRefused, match="DENIED"):
        gcs.inject_failure(101, 1, 1)
    gcs.param_set("SYS_FAILURE_EN", 1)
    assert gcs.inject_failure(101, 1, 1) == 0  # motor 1 off
    assert gcs.inject_failure(101, 5, 2, 0.5) == 0  # motor 2 loses half its thrust
    assert gcs.inject_failure(101, 0, 0) == 0  # all restored
    gcs.param_set("SYS_FAILURE_EN", 0)


def test_mavproxy_flies_a_waypoint_file(sitl, tmp_path):
    proc, gcs, logs = sitl
    gcs.close()  # MAVProxy takes over the GCS port
    wp = tmp_path / "hop.waypoints"
    wp.write_text("QGC WPL 110\r\n"
                  "0\t1\t3\t22\t0\t0\t0\t0\t47.397742\t8.545594\t3\t1\r\n"
                  "1\t0\t3\t16\t0\t0\t0\t0\t47.397770\t8.545594\t3\t1\r\n"
                  "2\t0\t3\t21\t0\t0\t0\t0\t47.397770\t8.545594\t0\t1\r\n")
    mp = subprocess.Popen([os.path.join(BIN, "mavproxy.py"), f"--master=udpin:127.0.0.1:{GCS_REMOTE}",
                           f"--out=udp:127.0.0.1:{OBSERVER}", f"--state-basedir={tmp_path}",
                           "--default-modules=wp,arm,mode,param,cmdlong,misc"],
                          cwd=tmp_path, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          text=True)
    out: list[str] = []
    threading.Thread(target=lambda: [out.append(line) for line in mp.stdout], daemon=True).start()

    def wait_for(text, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if any(text in line for line in out):
                return True
            time.sleep(0.1)
        return False

    def send(line):
        mp.stdin.write(line + "\n")
        mp.stdin.flush()

    observer = GcsClient(f"udpin:127.0.0.1:{OBSERVER}", sysid=254)
    try:
        assert wait_for("online system 1", 120), "".join(out)
        send(f"wp load {wp}")
        assert wait_for("Got MISSION_ACK: TYPE_MISSION: ACCEPTED", 60), "".join(out)
        assert observer.wait_armable(120)
        send("arm throttle")
        assert wait_for("COMPONENT_ARM_DISARM: ACCEPTED", 60), "".join(out)
        # (MAVProxy's `mode MISSION` is broken for PX4 in pymavlink 2.4.50; MISSION_START is
        # what `auto` does and what other GCSs send)
        send("long MISSION_START 0 0")
        reached, complete = set(), None
        end = time.monotonic() + 600  # a ~20 s flight at 1x; a loaded machine slows the SITL
        while time.monotonic() < end and complete is None:
            m = observer.recv(lambda m: m.get_type() in ("MISSION_ITEM_REACHED", "MISSION_CURRENT"), 1.0)
            if m is None:
                continue
            if m.get_type() == "MISSION_ITEM_REACHED":
                reached.add(m.seq)
            elif m.mission_state == 5:
                complete = m
        assert complete is not None, "".join(out[-30:])
        assert {0, 1} <= reached and complete.total == 3
        assert wait_for("Mission finished", 30)
    finally:
        observer.close()
        mp.terminate()
        try:
            mp.wait(10)
        except subprocess.TimeoutExpired:
            mp.kill()
    assert proc.poll() is None  # the SITL is still serving
    # The tlog MAVProxy recorded re-flies the same mission (m4 replay takes the GCS's
    # messages from it).
    tlogs = sorted(tmp_path.rglob("*.tlog"))
    assert tlogs, "MAVProxy wrote no tlog"
    rep = subprocess.run([*M4, "replay", str(tlogs[0]), "--json",
                          "--out", str(tmp_path / "runs")], cwd=ROOT, capture_output=True, text=True, timeout=300)
    import json
    report = json.loads(rep.stdout.strip().splitlines()[-1])
    assert report["mission_complete"] and {0, 1} <= set(report["reached"]), rep.stderr[-2000:]
    assert rep.returncode == 0


def test_tlog_records_both_directions(sitl):
    _, _, logs = sitl
    from mavlink.tlog import read_tlog
    want = {"HEARTBEAT", "COMMAND_LONG", "COMMAND_ACK", "MISSION_ITEM_INT", "PARAM_VALUE"}

    def types():
        seen = set()
        try:
            for _, m in read_tlog(str(logs / "flight.tlog")):
                seen.add(m.get_type())
        except Exception:
            pass  # a record cut at the end of a growing file
        return seen
    end = time.monotonic() + 60  # the tlog flushes every 0.5 s, later on a loaded machine
    while not want <= (seen := types()) and time.monotonic() < end:
        time.sleep(0.2)
    assert want <= seen
