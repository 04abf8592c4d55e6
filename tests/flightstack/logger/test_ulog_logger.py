"""ULog writer: a scripted bus stream -> a file pyulog reads back with the right topics,
fields, values, parameters, strings and message counts."""
import math

import numpy as np
import pytest
from pyulog import ULog

from flightstack import topics as t
from flightstack.bus import Bus
from flightstack.logger import UlogLogger, read_ulog
from flightstack.params import ParamStore

Q = np.array([math.cos(0.25), 0.0, 0.0, math.sin(0.25)])  # yaw 0.5 rad


def _truth(ts):
    s = ts * 1e-6
    return t.GroundTruth(ts, np.array([s, 2 * s, -5.0 + 1e-9 * ts]), np.array([1.0, 2.0, 0.0]), Q,
                         np.array([0.1, 0.2, 0.3]), np.zeros(3), np.full(4, 0.3), np.full(4, 0.1),
                         np.zeros(4), np.zeros(4), np.full(4, 14.7),
                         np.array([1, 1, 1, 0.0]) if s >= 1.5 else np.ones(4))


def fly(path, seconds=2.0):
    """2 s of a scripted flight at the stack's real rates; returns what the test checks."""
    params = ParamStore.default()
    bus = Bus()
    log = UlogLogger(str(path), params, info={"m4_seed": 7, "m4_scenario": "stage2-hover"})
    log.attach(bus)
    mission = t.Mission(0, 0, tuple(t.MissionItem(seq=i, frame=6, command=16, x=473977420 + i,
                                                  y=85455940, z=10.0 + 0.1 * i) for i in range(3)),
                        mission_id=1234)
    cmd = t.VehicleCommand(600_000, 420, 101.0, 1.0, 4.0, source_system=255, source_component=190,
                           confirmation=1)
    for k in range(int(seconds * 1000)):
        ts = k * 1000
        bus.publish(_truth(ts))
        if k % 4 == 0:  # 250 Hz
            bus.publish(t.SensorImu(ts, ts, np.array([0.0, 0.0, -9.81]), np.array([0.01, 0.02, 0.03])))
            bus.publish(t.VehicleState(ts, max(0, ts - 500), np.array([ts * 1e-6, 0.0, -5.0]), np.ones(3), Q,
                                       np.array([0.1, 0.2, 0.3])))
            bus.publish(t.JointEncoders(ts, ts, np.full(4, 0.3), np.full(4, 0.1), np.zeros(4), np.zeros(4)))
            bus.publish(t.ActuatorMotors(ts, np.full(4, 14.7), np.full(4, 0.49), np.full(4, 1490.0)))
        if k % 20 == 0:  # 50 Hz
            bus.publish(t.NmpcPlan(ts, ts, np.full(4, 14.7), np.zeros(4), np.zeros(4), status=0,
                                   solve_time_us=4200 + k, cost=1.5, iterations=3))
            bus.publish(t.VehicleStatus(ts, t.NavState.AUTO_LOITER, t.ArmingState.ARMED))
            bus.publish(t.FailureDetectorStatus(ts, np.array([1, 1, 1, 0.2]) if ts >= 1_600_000 else np.ones(4)))
        if k == 500:
            bus.publish(t.StatusText(ts, "Takeoff detected", 6))
        if k == 600:
            bus.publish(cmd)
            bus.publish(mission)
        if k == 1000:
            params.set("SYS_FAILURE_EN", 1)
            params.set("SIM_SPEED", 0.1)  # not a float32: the exact record must keep it
        if k == 1500:
            bus.publish(t.StatusText(ts, "Motor 4 failure", 2))
    log.close()
    return params, cmd, mission


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    path = tmp_path_factory.mktemp("ulog") / "flight.ulg"
    params, cmd, mission = fly(path)
    return path, params, cmd, mission


def test_topics_fields_and_counts(flight):
    path = flight[0]
    u = ULog(str(path))
    assert not u.file_corruption
    counts = {d.name: len(d.data["timestamp"]) for d in u.data_list}
    assert counts["vehicle_local_position"] == 500
    assert counts["vehicle_attitude"] == 500 and counts["vehicle_angular_velocity"] == 500
    assert counts["sensor_combined"] == 500 and counts["actuator_motors"] == 500
    assert counts["nmpc_status"] == 100 and counts["vehicle_status"] == 100
    # ground truth arrives at 1 kHz and is rate-limited to exactly every 4th sample
    for name in ("vehicle_local_position_groundtruth", "vehicle_attitude_groundtruth",
                 "vehicle_angular_velocity_groundtruth", "joint_state_groundtruth"):
        assert counts[name] == 500, name
    gt = u.get_dataset("vehicle_local_position_groundtruth").data
    assert set(np.diff(gt["timestamp"])) == {4000}
    assert counts["vehicle_command"] == 1 and counts["mission_item"] == 3
    fmt = {n: f.fields for n, f in u.message_formats.items()}
    assert ("float", 4, "q") in fmt["vehicle_attitude"]
    assert ("float", 3, "xyz") in fmt["vehicle_angular_velocity"]
    assert ("float", 4, "control") in fmt["actuator_motors"]
    assert {("float", 4, "phi"), ("float", 4, "psi")} <= set(fmt["joint_state"])
    assert {"solve_time_us", "status", "cost", "iterations"} <= {f[2] for f in fmt["nmpc_status"]}
    assert {"nav_state", "arming_state"} <= {f[2] for f in fmt["vehicle_status"]}
    assert u._sync_seq_cnt >= 1


def test_values_round_trip(flight):
    path = flight[0]
    r = read_ulog(path)
    assert r.ok
    lpos = r.dataset("vehicle_local_position")
    i = 100  # t = 0.4 s
    assert lpos["timestamp"][i] == 400_000 and lpos["timestamp_sample"][i] == 399_500
    assert lpos["x"][i] == pytest.approx(0.4, abs=1e-6) and lpos["z"][i] == pytest.approx(-5.0)
    assert lpos["heading"][i] == pytest.approx(0.5, abs=1e-6)
    att = r.dataset("vehicle_attitude")
    assert att["q[0]"][i] == pytest.approx(Q[0], abs=1e-7) and att["q[3]"][i] == pytest.approx(Q[3], abs=1e-7)
    gt = r.dataset("vehicle_local_position_groundtruth")
    # ground truth is double precision: bit exact
    assert gt["z"][i] == -5.0 + 1e-9 * 400_000 and gt["x"][i] == 400_000 * 1e-6
    eff = r.dataset("rotor_effectiveness")
    late = eff["timestamp"] >= 1_700_000
    assert np.all(eff["true[3]"][late] == 0.0) and np.allclose(eff["estimated[3]"][late], 0.2)
    assert np.all(eff["true[3]"][eff["timestamp"] < 1_500_000] == 1.0)
    nmpc = r.dataset("nmpc_status")
    assert nmpc["solve_time_us"][1] == 4220 and nmpc["iterations"][1] == 3
    st = r.dataset("vehicle_status")
    assert st["nav_state"][0] == 4 and st["arming_state"][0] == 2


def test_parameters_info_strings(flight):
    path, params = flight[0], flight[1]
    r = read_ulog(path)
    u = r.ulog
    assert len(u.initial_parameters) == len(params)
    assert u.initial_parameters["SYS_FAILURE_EN"] == 0
    changed = {n: (ts, v) for ts, n, v in u.changed_parameters}
    assert changed["SYS_FAILURE_EN"][1] == 1 and changed["SYS_FAILURE_EN"][0] == pytest.approx(1_000_000, abs=1000)
    assert changed["SIM_SPEED"][1] == pytest.approx(0.1) and changed["SIM_SPEED"][1] != 0.1  # float32
    initial, changes = r.parameters()
    assert initial["SIM_SPEED"] == 1.0
    assert ("SIM_SPEED", 0.1) in [(n, v) for _, n, v in changes]  # exact
    info = r.info()
    assert info["sys_name"] == "M4" and info["m4_seed"] == 7 and info["m4_scenario"] == "stage2-hover"
    assert info["time_ref_utc"] == 0 and len(info["ver_sw"]) >= 7
    assert r.logged_strings() == [(500_000, 6, "Takeoff detected"), (1_500_000, 2, "Motor 4 failure")]
    assert [m.log_level_str() for m in u.logged_messages] == ["INFO", "CRITICAL"]


def test_inbound_commands_and_missions_exact(flight):
    path, _, cmd, mission = flight
    r = read_ulog(path)
    (got,) = r.vehicle_commands()
    assert got.command == 420 and got.param1 == 101.0 and got.param3 == 4.0
    assert math.isnan(got.param5) and (got.source_system, got.source_component, got.confirmation) == (255, 190, 1)
    assert got.timestamp_us == cmd.timestamp_us
    assert r.missions() == [mission]


def test_bad_values_never_reach_the_control_path(tmp_path):
    bus = Bus()
    log = UlogLogger(str(tmp_path / "bad.ulg"), None)
    log.attach(bus)
    bus.publish(t.VehicleState(1000, 1000, np.array([1e300, 0, 0]), np.zeros(3), Q, np.zeros(3)))
    bus.publish(t.VehicleState(2000, 2000, np.zeros(2), np.zeros(3), Q, np.zeros(3)))  # wrong shape
    bus.publish(t.StatusText(2000, "still logging", 4))
    log.close()
    assert log.dropped == 1  # the position row of the malformed state; its attitude is fine
    r = read_ulog(tmp_path / "bad.ulg")
    lpos = r.dataset("vehicle_local_position")
    assert len(lpos["x"]) == 1 and lpos["x"][0] == np.inf
    assert len(r.dataset("vehicle_attitude")["timestamp"]) == 2
    assert r.logged_strings()[0][2] == "still logging"
    assert bus.taps == []  # close detached the tap


def test_every_mapped_topic_packs(tmp_path):
    """One message of every topic in the map: nothing dropped, every ULog name present."""
    from flightstack.logger.topic_map import TOPICS
    z3, z4 = np.zeros(3), np.zeros(4)
    ts = 1000
    msgs = [
        _truth(ts), t.SensorImu(ts, ts, z3, z3), t.SensorGps(ts, ts, 47.39, 8.54, 488.0, z3),
        t.SensorBaro(ts, ts, 488.0), t.SensorMag(ts, ts, np.array([0.2, 0.0, 0.4])),
        t.JointEncoders(ts, ts, z4, z4, z4, z4), t.VehicleState(ts, ts, z3, z3, Q, z3), t.EstimatorStatus(ts),
        t.EstimatorStates(ts, ts), t.Wind(ts, ts, 3.0, -1.0, 0.2, 0.3),
        t.ReferenceTrajectory(ts, np.array([ts]), np.zeros((1, 3)), np.zeros((1, 3)), np.array([np.nan])),
        t.NmpcPlan(ts, ts, z4, z4, z4), t.JointCommand(ts, z4, z4), t.ActuatorMotors(ts, z4, z4),
        t.ControlAllocatorStatus(ts), t.FailureDetectorStatus(ts), t.VehicleStatus(ts),
        t.VehicleCommand(ts, 22), t.VehicleCommandAck(ts, 22, 0), t.HomePosition(ts, 47.39, 8.54, 488.0),
        t.VehicleLandDetected(ts), t.MissionResult(ts), t.ManualControl(ts), t.OffboardSetpoint(ts),
        t.BatteryStatus(ts, 24.0, 10.0, 0.9), t.GcsHeartbeat(ts),
        t.Mission(ts, 0, (t.MissionItem(0, 6, 16),)), t.FailureInjection(ts, 101, 1, 4),
        t.NavigatorStatus(ts), t.NavigatorCommand(ts, 22), t.FlightEnvelope(ts, 1.05),
    ]
    bus = Bus()
    log = UlogLogger(str(tmp_path / "all.ulg"), None)
    log.attach(bus)
    for m in msgs:
        bus.publish(m)
    log.close()
    assert log.dropped == 0
    r = read_ulog(tmp_path / "all.ulg")
    assert set(r.topics()) == {row.name for row in TOPICS}
    traj = r.dataset("trajectory_setpoint")
    assert np.isnan(traj["acceleration[0]"][0]) and traj["position[2]"][0] == 0.0  # no feed-forward given
