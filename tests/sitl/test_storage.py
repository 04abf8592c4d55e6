"""The vehicle's storage: two copies of everything, damage detected and said in one
sentence, the previous good copy used; flight logs per armed flight as SDLOG_MODE says; and
`m4 sitl` keeping it all per instance by default (run with cwd in a temporary folder)."""
import json
import os
import subprocess
import sys

import pytest

from flightstack.bus import Bus
from flightstack.lib.navigator.mission_store import MissionStore
from flightstack.logger import read_ulog
from flightstack.logger.flight_logs import FlightLogs, list_logs
from flightstack.params import ParamStore
from flightstack.topics import ArmingState, Mission, VehicleState, VehicleStatus
from sitl.crash_cycle import FENCE, MISSION, RALLY, _fields

DAMAGE = {"truncated": lambda b: b[:len(b) // 2], "garbage": lambda b: bytes(range(256)) * 3,
          "empty": lambda b: b"", "refused value": lambda b: json.dumps({"MPC_XY_CRUISE": 1e9}).encode()}


def _two_saves(tmp_path):
    path = str(tmp_path / "params.json")
    p = ParamStore.default(path)
    p.set("MPC_XY_CRUISE", 7.5)  # the previous copy
    p.set("MPC_XY_CRUISE", 9.25)  # the current one
    return path


@pytest.mark.parametrize("how", sorted(DAMAGE))
def test_damaged_param_file_uses_the_previous_copy_and_says_so(tmp_path, how):
    path = _two_saves(tmp_path)
    raw = open(path, "rb").read()
    open(path, "wb").write(DAMAGE[how](raw))
    p = ParamStore.default(path)
    assert p.get("MPC_XY_CRUISE") == 7.5
    assert len(p.load_errors) == 1 and p.load_errors[0].count(". ") == 0  # one sentence
    assert "params.json" in p.load_errors[0] and "previous copy" in p.load_errors[0]
    assert os.path.exists(path + ".corrupt")  # kept aside, not overwritten
    assert ParamStore.default(path).get("MPC_XY_CRUISE") == 7.5  # the main copy was restored
    assert ParamStore.default(path).load_errors == []


def test_both_param_copies_damaged_is_said_not_silent(tmp_path):
    path = _two_saves(tmp_path)
    for f in (path, path + ".bak"):
        open(f, "wb").write(b"\x00garbage")
    p = ParamStore.default(path)
    assert p.get("MPC_XY_CRUISE") == 5.0  # the default ...
    assert any("default" in e for e in p.load_errors)  # ... and it says so


def test_param_save_always_leaves_a_loadable_file(tmp_path):
    path = _two_saves(tmp_path)
    assert json.load(open(path)) == {"MPC_XY_CRUISE": 9.25}
    assert json.load(open(path + ".bak")) == {"MPC_XY_CRUISE": 7.5}
    assert [f for f in os.listdir(tmp_path) if f.startswith(".params-")] == []


def _f(items):
    return [_fields(i) for i in items]


def _plans(d):
    s = MissionStore(d)
    s.put(Mission(0, 0, tuple(MISSION[:3])))  # previous plan
    s.put(Mission(1, 0, tuple(MISSION)))  # current plan
    s.put(Mission(2, 1, tuple(FENCE)))
    s.put(Mission(3, 2, tuple(RALLY)))
    return json.load(open(os.path.join(d, "missions.json")))


@pytest.mark.parametrize("how", ["truncated", "garbage", "empty"])
def test_damaged_mission_slot_uses_the_previous_plan_and_says_so(tmp_path, how):
    d = str(tmp_path)
    index = _plans(d)
    slot = os.path.join(d, f"mission_0_{index['0']}.json")
    open(slot, "wb").write(DAMAGE[how](open(slot, "rb").read()))
    s = MissionStore(d)
    assert _f(s.items(0)) == _f(MISSION[:3]) and _f(s.items(1)) == _f(FENCE) and _f(s.items(2)) == _f(RALLY)
    assert len(s.load_errors) == 1 and "previous plan" in s.load_errors[0]
    assert s.load_errors[0].startswith("Mission storage mission_0_")


def test_damaged_mission_index_still_finds_the_newest_slot(tmp_path):
    d = str(tmp_path)
    _plans(d)
    open(os.path.join(d, "missions.json"), "wb").write(b"\xff\xfe{")
    s = MissionStore(d)
    assert _f(s.items(0)) == _f(MISSION) and _f(s.items(1)) == _f(FENCE)
    assert len(s.load_errors) == 1 and "index" in s.load_errors[0]


# ---- flight logs -------------------------------------------------------------------------
class Clock:
    def __init__(self):
        self.t = 1_773_000_000.0  # 2026-03-08 20:00:00 UTC

    def __call__(self):
        return self.t


def _fly(mode, tmp_path, arms=((1, 3), (5, 6))):
    """Publish 8 s of state with the given arm..disarm intervals (s) under SDLOG_MODE=mode."""
    import numpy as np
    params = ParamStore.default()
    params.set("SDLOG_MODE", mode)
    clock, bus = Clock(), Bus()
    logs = FlightLogs(str(tmp_path), params, clock=clock, flush_interval_s=0.05)
    bus.taps.append(logs.tap)
    for k in range(0, 8000, 10):
        t_us = k * 1000
        clock.t = 1_773_000_000.0 + k * 1e-3
        armed = any(a * 1000 <= k < b * 1000 for a, b in arms)
        bus.publish(VehicleStatus(t_us, arming_state=ArmingState.ARMED if armed else ArmingState.DISARMED))
        bus.publish(VehicleState(t_us, t_us, np.array([k * 1e-3, 0, -1.0]), np.zeros(3), np.array([1.0, 0, 0, 0]),
                                 np.zeros(3)))
    logs.close()
    out = []
    for p in list_logs(str(tmp_path)):
        r = read_ulog(p, warn=False)
        out.append((os.path.relpath(p, tmp_path), int(r.ulog.start_timestamp), r.last_timestamp_us()))
    return out


def test_sdlog_mode_0_logs_each_armed_flight_named_by_date(tmp_path):
    logs = _fly(0, tmp_path)
    assert [p for p, _, _ in logs] == ["log/2026-03-08/20_00_01.ulg", "log/2026-03-08/20_00_05.ulg"]
    assert [round(end / 1e6) for _, _, end in logs] == [3, 6]  # each stops at its disarm


@pytest.mark.parametrize("mode, files, last_end_s", [(-1, 0, None), (1, 2, 6), (2, 1, 8), (4, 1, 8)])
def test_sdlog_modes_as_px4(tmp_path, mode, files, last_end_s):
    logs = _fly(mode, tmp_path)
    assert len(logs) == files
    if files:
        assert abs(logs[-1][2] / 1e6 - last_end_s) < 0.05
    if mode in (1, 2):
        assert logs[0][0] == "log/2026-03-08/20_00_00.ulg"  # from boot


# ---- m4 sitl -----------------------------------------------------------------------------
def _sitl(cwd, *args, duration="1"):
    from mavlink.link import free_port_offset
    env = dict(os.environ, M4_MAVLINK_PORT_OFFSET=str(free_port_offset(3000, salt=os.getpid())))
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run([sys.executable, "-m", "sitl.cli", "sitl", "--speed", "0", "--duration", duration, *args],
                          cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def test_sitl_keeps_storage_per_instance_and_reports_damage(tmp_path):
    r = _sitl(tmp_path, "--param", "MPC_XY_CRUISE=6.5")
    storage = tmp_path / "m4-sitl" / "0"
    assert r.returncode == 0, r.stderr
    assert f"storage {storage}" in r.stderr, r.stderr
    assert json.load(open(storage / "params.json"))["MPC_XY_CRUISE"] == 6.5
    _plans(str(storage))  # plans as an upload would have stored them
    ParamStore.default(str(storage / "params.json")).set("MPC_XY_CRUISE", 8.0)  # a second good copy
    open(storage / "params.json", "w").write('{"MPC_XY_CRU')  # torn
    slot = storage / f"mission_0_{json.load(open(storage / 'missions.json'))['0']}.json"
    slot.write_bytes(b"\x00" * 50)
    r = _sitl(tmp_path)
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if "damaged" in ln]
    assert len(lines) == 2, r.stderr  # one sentence each
    assert json.load(open(storage / "params.json"))["MPC_XY_CRUISE"] == 6.5  # the previous good copy
    s = MissionStore(str(storage))
    assert [_fields(i) for i in s.items(0)] == [_fields(i) for i in MISSION[:3]]
    other = tmp_path / "elsewhere"
    r = _sitl(tmp_path, "--storage", str(other))
    assert r.returncode == 0 and (other / "params.json").exists() and f"storage {other}" in r.stderr, r.stderr
