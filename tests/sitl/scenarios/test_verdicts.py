"""Verdicts: a criterion applies only where it means something, and no flight is PASS by default."""
from pathlib import Path

from sitl.scenarios import schema
from sitl.scenarios.metrics import judge
from sitl.scenarios.cli import FLY_DEFAULT_CRITERIA, fly_criteria


def _scn(criteria: dict, faults=()):
    return schema.parse({"scenario": {"name": "v", "kind": "hover"}, "fault": list(faults), "pass": criteria})


_HOVER_PASS = {"max_tilt_after_fault_deg": 10.0, "max_pos_err_m": 0.5, "yaw_rate_recover_dps": 10.0,
               "yaw_rate_recover_within_s": 3.0, "no_crash": True}


def test_partial_loss_is_not_failed_by_the_complete_loss_yaw_criterion():
    scn = _scn(_HOVER_PASS, [{"time_s": 2.0, "rotor": 4, "lost_fraction": 0.5}])
    m = {"crashed": False, "max_tilt_after_fault_deg": 4.0, "max_pos_err_m": 0.1, "yaw_rate_recovery_s": None,
         "faults": [{"t_s": 2.0, "rotor": 4, "lost_fraction": 0.5}]}
    passed, fails = judge(m, scn)
    assert passed is True and fails == []
    assert m["not_applicable"] == ["yaw_rate_recover_within_s"]
    assert "max_pos_err_m" in m["checked"]


def test_complete_loss_without_yaw_recovery_fails():
    scn = _scn(_HOVER_PASS, [{"time_s": 2.0, "rotor": 4, "lost_fraction": 1.0}])
    m = {"crashed": False, "max_tilt_after_fault_deg": 4.0, "max_pos_err_m": 0.1, "yaw_rate_recovery_s": None,
         "faults": [{"t_s": 2.0, "rotor": 4, "lost_fraction": 1.0}]}
    passed, fails = judge(m, scn)
    assert passed is False and "complete loss" in fails[0]


def test_nothing_checked_is_not_a_pass():
    scn = _scn({"no_crash": False})
    m = {"crashed": False, "faults": []}
    assert judge(m, scn) == (None, [])
    assert m["checked"] == []


def test_fly_defaults_catch_a_tumbling_flight_and_a_missed_landing():
    crit = fly_criteria(str(Path(__file__).resolve().parents[3] / "missions" / "square_10m.plan"))  # ends in RTL: it aims to land at home
    assert crit == {**FLY_DEFAULT_CRITERIA, "land_tol_m": 1.0}
    scn = _scn(crit, [{"time_s": 8.0, "rotor": 4, "lost_fraction": 1.0}])
    m = {"crashed": False, "max_tilt_after_fault_deg": 49.8, "max_body_rate_after_fault_dps": 700.0,
         "final_pos_err_m": 3.0, "landed": True, "faults": [{"t_s": 8.0, "rotor": 4, "lost_fraction": 1.0}]}
    passed, fails = judge(m, scn)
    assert passed is False
    assert any("roll/pitch" in f for f in fails) and any("body rate" in f for f in fails)
    assert any("landing error" in f for f in fails)
    m["final_pos_err_m"], m["landed"] = 0.4, False
    assert "did not land" in judge(m, scn)[1]


def test_fly_defaults_do_not_ask_a_loitering_mission_to_land(tmp_path):
    p = tmp_path / "loiter.waypoints"
    p.write_text("QGC WPL 110\n0\t1\t3\t22\t0\t0\t0\t0\t47.397742\t8.545594\t5\t1\n"
                 "1\t0\t3\t16\t0\t0\t0\t0\t47.3978\t8.545594\t5\t1\n")
    assert fly_criteria(str(p)) == FLY_DEFAULT_CRITERIA


def test_a_flag_on_an_intact_rotor_fails_the_flight():
    scn = _scn({"no_crash": True})
    m = {"crashed": False, "faults": [], "false_alarms": [{"t_s": 3.2, "rotor": 2}]}
    passed, fails = judge(m, scn)
    assert passed is False and fails == ["false alarm: rotor 2 flagged at 3.20 s with the rotor intact"]
    m["false_alarms"] = []
    assert judge(m, scn) == (True, [])
