"""Declared wiring: every topic read in a SITL flight has a writer, and what each participant
really reads and writes on the bus during a flight is what it declares."""
from __future__ import annotations

import sys


from flightstack import mav_enums as mav
from flightstack.bus import Bus
from flightstack.topics import (FailureInjection, GcsHeartbeat, GroundTruth, NmpcPlan, VehicleCommand,
                                VehicleState, VehicleStatus)
from flightstack.wiring import edges, render, unwritten
from sitl.wiring import participants


def test_every_topic_read_has_a_writer():
    assert unwritten(participants()) == []


def test_truth_state_lacks_only_the_estimator_status():
    # Without the estimator the commander takes the GPS fix instead, the MAVLink layer sends
    # no ESTIMATOR_STATUS: the one input that goes unwritten, by design.
    assert unwritten(participants(truth_state=True)) == ["EstimatorStatus (read by commander, mavlink)"]


def test_unwritten_names_a_topic_nobody_writes():
    class Reader:
        name, reads, writes = "reader", (GroundTruth, FailureInjection), ()

    class Writer:
        name, reads, writes = "writer", (), (GroundTruth,)

    assert unwritten([Reader, Writer]) == ["FailureInjection (read by reader)"]
    assert edges([Reader, Writer])[GroundTruth] == (["writer"], ["reader"])


def test_fault_injection_reaches_the_plant_only_through_the_commander():
    e = edges(participants())
    assert e[FailureInjection] == (["commander"], ["sitl"])


def test_render_lists_each_participant_and_topic():
    text = render(participants())
    for p in participants():
        assert f"  {p.name} [" in text
    assert "  FailureInjection" in text and "commander -> sitl" in text


class _Recorder:
    """Attributes each bus call to the nearest participant on the call stack."""

    def __init__(self, classes):
        self.classes = tuple(classes)
        self.reads: dict[str, set] = {}
        self.writes: dict[str, set] = {}

    def owner(self):
        f = sys._getframe(2)
        while f is not None:
            obj = f.f_locals.get("self")
            if isinstance(obj, self.classes):
                return obj.name
            f = f.f_back
        return None  # the test harness itself (a ground station's stand-in)

    def note(self, table, topic):
        name = self.owner()
        if name is not None:
            table.setdefault(name, set()).add(topic)


def test_a_flight_uses_only_the_declared_topics(monkeypatch):
    from mavlink.dialect import MAV
    from mavlink.endpoint import MavlinkEndpoint
    from mavlink.link import default_link_config, free_port_offset
    from sitl.sim import SimOptions, Simulation

    rec = _Recorder(participants())
    orig_publish, orig_latest, orig_subscribe = Bus.publish, Bus.latest, Bus.subscribe

    def publish(self, msg):
        rec.note(rec.writes, type(msg))
        return orig_publish(self, msg)

    def latest(self, topic):
        rec.note(rec.reads, topic)
        return orig_latest(self, topic)

    def subscribe(self, topic, maxlen=64):
        rec.note(rec.reads, topic)
        return orig_subscribe(self, topic, maxlen)

    monkeypatch.setattr(Bus, "publish", publish)
    monkeypatch.setattr(Bus, "latest", latest)
    monkeypatch.setattr(Bus, "subscribe", subscribe)

    sim = Simulation(SimOptions(seed=3))
    off = free_port_offset(1000, salt=7)
    ep = MavlinkEndpoint(sim.bus, sim.params, links=tuple(default_link_config(n, port_offset=off)
                                                          for n in ("gcs", "api")))
    ep.start()
    sim.runner.edge = ep.poll
    gcs = MAV.MAVLink(None, srcSystem=255, srcComponent=190)

    def from_gcs(msg):
        msg.pack(gcs)
        ep.inject(msg, sim.now_us)

    try:
        assert sim.run_until(lambda: (s := sim.bus.latest(VehicleStatus)) is not None and s.prearm_ok, 30.0)
        from_gcs(gcs.heartbeat_encode(mav.TYPE_GCS, 8, 0, 0, 0))
        from_gcs(gcs.command_long_encode(1, 1, mav.COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
        sim.run_for(0.1)
        sim.command(mav.NAV_TAKEOFF)
        sim.run_for(2.0)
    finally:
        ep.close()
        sim.plant.close()
    declared = {p.name: p for p in participants()}
    assert set(rec.writes) == set(declared)  # everyone took part
    assert {GcsHeartbeat, VehicleCommand} <= rec.writes["mavlink"]
    assert {NmpcPlan, VehicleState} <= rec.reads["mixer"]
    for name, topics in rec.writes.items():
        extra = topics - set(declared[name].writes)
        assert not extra, f"{name} writes undeclared {sorted(t.__name__ for t in extra)}"
    for name, topics in rec.reads.items():
        extra = topics - set(declared[name].reads)
        assert not extra, f"{name} reads undeclared {sorted(t.__name__ for t in extra)}"


def test_the_architecture_doc_shows_the_current_graph():
    from pathlib import Path
    doc = (Path(__file__).resolve().parents[2] / "docs" / "architecture.md").read_text()
    topics = render(participants()).split("topics (writers -> readers):\n", 1)[1]
    missing = [line for line in topics.splitlines() if line not in doc]
    assert not missing, f"docs/architecture.md: re-paste `m4 wiring`; stale or missing: {missing}"
