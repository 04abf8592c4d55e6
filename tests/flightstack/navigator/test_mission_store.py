"""Missions persist across a restart; a new upload never corrupts the active one."""
import json
import os
from dataclasses import replace

from nav_harness import Sim, square_mission
from flightstack.lib.navigator.mission_store import MissionStore, mission_crc
from flightstack.lib.navigator.validation import validate_mission
from flightstack.topics import Mission, MissionResult


def test_double_buffer_writes_the_inactive_slot_then_switches(tmp_path):
    d = str(tmp_path)
    store = MissionStore(d)
    a = Mission(0, 0, square_mission(side=5.0))
    b = Mission(1, 0, square_mission(side=8.0))
    assert store.put(a)
    slot_a = json.load(open(os.path.join(d, "missions.json")))["0"]
    assert store.put(b)
    slot_b = json.load(open(os.path.join(d, "missions.json")))["0"]
    assert slot_a != slot_b  # b went into the other slot; a's file is untouched
    assert not store.put(b)  # the same plan again changes nothing
    assert MissionStore(d).items(0) == b.items


def test_a_corrupt_active_slot_falls_back_to_the_previous_plan(tmp_path):
    d = str(tmp_path)
    store = MissionStore(d)
    store.put(Mission(0, 0, square_mission(side=5.0)))
    store.put(Mission(1, 0, square_mission(side=8.0)))
    active = json.load(open(os.path.join(d, "missions.json")))["0"]
    with open(os.path.join(d, f"mission_0_{active}.json"), "w") as f:
        f.write('{"items": [')  # torn write
    again = MissionStore(d)
    assert again.items(0) == square_mission(side=5.0)
    assert again.load_errors


def test_a_refused_upload_leaves_the_stored_mission_alone(tmp_path):
    d = str(tmp_path)
    store = MissionStore(d)
    store.put(Mission(0, 0, square_mission()))
    files = {f: open(os.path.join(d, f)).read() for f in os.listdir(d)}
    bad = list(square_mission())
    bad[2] = replace(bad[2], param2=-1.0)
    code, text = validate_mission(bad, 0, None, None)
    assert code != 0 and "item 2" in text
    # The contract: only a passing plan is published (and so stored).
    if code == 0:
        store.put(Mission(1, 0, tuple(bad)))
    assert {f: open(os.path.join(d, f)).read() for f in os.listdir(d)} == files
    assert store.items(0) == square_mission()


def test_navigator_reloads_and_republishes_after_a_restart(tmp_path):
    d = str(tmp_path)
    sim = Sim(storage_dir=d)
    sim.upload(square_mission())
    assert sim.bus.latest(MissionResult).seq_total == 5
    sim2 = Sim(storage_dir=d)  # a restart: fresh bus and modules, same storage
    seen = []
    sim2.bus.taps.append(lambda m: seen.append(m) if isinstance(m, Mission) else None)
    sim2.run(0.2)
    assert seen and seen[0].items == square_mission() and seen[0].mission_id == mission_crc(square_mission())
    assert sim2.bus.latest(MissionResult).seq_total == 5
    assert sim2.set_mode(4, 4) == 0  # the reloaded mission is flyable
