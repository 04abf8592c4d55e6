"""The thesis matrix, flown closed-loop on the EKF estimate with sensor noise.

Each scenario's own pass criteria (missions/scenarios/*.toml) are the thesis goals we must
beat; the test asserts them and a few headline numbers directly.
"""
import numpy as np
import pytest

from sitl.scenarios.runner import run_scenario
from sitl.scenarios.schema import load


def _fly(name, tmp_path=None, **over):
    from sitl.scenarios.schema import apply_overrides
    scn = apply_overrides(load(name), over) if over else load(name)
    m = run_scenario(scn, out_dir=str(tmp_path) if tmp_path else None)
    return m


def _airborne_tilt_error_rms_deg(ulg):
    """Angle between the estimated and the true body z axis, RMS over the flight (while the
    land detector says airborne), from the run's ULog."""
    from flightstack.lib.rotation import quat_to_dcm
    from flightstack.logger.reader import read_ulog
    r = read_ulog(str(ulg))
    est, gt, ld = (r.dataset(n) for n in ("vehicle_attitude", "vehicle_attitude_groundtruth", "vehicle_land_detected"))
    i = np.searchsorted(gt["timestamp"], est["timestamp"]).clip(0, len(gt["timestamp"]) - 1)
    k = np.searchsorted(ld["timestamp"], est["timestamp"], side="right") - 1
    air = (k >= 0) & ~ld["landed"][k.clip(0)].astype(bool)
    q_e = np.stack([est[f"q[{j}]"] for j in range(4)], 1)[air]
    q_t = np.stack([gt[f"q[{j}]"] for j in range(4)], 1)[i[air]]
    cos = [quat_to_dcm(a)[:, 2] @ quat_to_dcm(b)[:, 2] for a, b in zip(q_e, q_t)]
    return float(np.sqrt(np.mean(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))) ** 2)))


def test_stage2_hover_rides_through_complete_loss_of_rotor_4(tmp_path):
    m = _fly("stage2-hover", tmp_path)
    assert not m["crashed"], m.get("failures")
    assert m["max_pos_err_m"] <= 0.5
    assert m["max_tilt_after_fault_deg"] <= 10.0
    assert m["yaw_rate_recovery_s"] is not None and m["yaw_rate_recovery_s"] <= 3.0
    assert m["passed"], m["failures"]
    # Every step detected by the stack (never told): 33 % and 66 % within 0.3 s, the complete
    # loss within 50 ms, each estimate within 0.05 a second later; no false alarm.
    det = [f["detection_s"] for f in m["faults"]]
    assert all(d is not None and d <= 0.3 for d in det) and det[2] <= 0.05, det
    assert all(f["estimate_err_1s"] <= 0.05 for f in m["faults"]), m["faults"]
    assert m["false_alarms"] == []
    # the run folder holds what the output contract promises
    for f in ("flight.ulg", "metrics.json", "scenario.toml", "states.png", "inputs.jsonl", "truth.npz"):
        assert (tmp_path / f).exists(), f


def test_stage2_waypoints_reaches_every_waypoint_lands_and_replays_bit_for_bit(tmp_path):
    run = tmp_path / "run"
    m = _fly("stage2-waypoints", run)
    assert m["passed"], m["failures"]
    assert max(m["waypoint_errors_m"]) <= 0.5
    assert m["landed"] and m["final_pos_err_m"] <= 0.5
    # the estimate stays put through the touchdown; tilt is not confused with accel bias
    assert m["estimator"]["pos_rms_m"] <= 0.10
    assert _airborne_tilt_error_rms_deg(run / "flight.ulg") <= 0.3
    # m4 replay: the journalled inputs re-injected at the same simulated time fly the same
    # flight to the last bit.
    from sitl.replay import replay_folder
    rep = replay_folder(str(run), str(tmp_path / "replay"))
    assert rep["inputs_replayed"] >= 4  # mission, mode, arm, three faults
    assert rep["bit_identical"], rep["max_diff"]


@pytest.mark.parametrize("name", ["stage1-forward", "stage1-waypoints"])
def test_stage1_sagittal_only_survives_with_yaw_spinning(name):
    m = _fly(name)
    assert m["passed"], m["failures"]
    assert m["max_tilt_after_fault_deg"] <= 20.0
    assert m["estimator"]["pos_rms_m"] <= 0.10  # stage1-waypoints lands: the estimate stays put


@pytest.mark.parametrize("name", ["agile-30", "agile-60", "agile-90", "agile-120"])
def test_agile_turns_beat_the_thesis_within_the_kinematic_floor(name):
    m = _fly(name)
    assert m["turn_entry_speed_m_s"] >= 13.5
    assert m["passed"], m["failures"]
