"""The envelope map: cells per flight phase x lost fraction x onset, the statics' verdict, one PNG."""
from pathlib import Path

import pytest

from sitl.campaign.envelope_map import cells, is_envelope, statics_flyable, thrust_needed, write_map
from sitl.campaign.results import ResultsCsv

PHASES = Path(__file__).parents[3] / "sitl" / "campaign" / "examples" / "envelope"


def test_the_statics_call_one_lost_rotor_flyable_until_the_drag_takes_the_margin():
    assert thrust_needed(0.0, 0.0) == 1.0 and 1.0 < thrust_needed(10.0, 0.0) < 1.01
    assert statics_flyable("fault_tolerant", 4, 1.0, 0.0, 0.0)  # ~5 % margin at 30 N
    assert statics_flyable("fault_tolerant", 1, 0.33, 10.0, 2.0)
    assert not statics_flyable("fault_tolerant", 2, 1.0, 40.0, 0.0)  # 65 N of drag on 59 N of weight
    assert statics_flyable("agile", 3, 1.0, 14.5, 0.0)
    # The plant's battery under the two saturated survivors' load halves the 30 N margin (5 % to
    # 2.5 %): a drag that the rated thrust still carries, the sagging pack does not.
    assert statics_flyable("fault_tolerant", 4, 1.0, 10.0, 0.0, battery=True)
    assert statics_flyable("fault_tolerant", 4, 1.0, 18.0, 0.0) and not statics_flyable(
        "fault_tolerant", 4, 1.0, 18.0, 0.0, battery=True)


def test_map_counts_every_run_in_its_cell_and_writes_one_png(tmp_path):
    res = ResultsCsv(tmp_path / "results.csv", ["fault.lost_fraction", "fault.progressive", "fault.rotor"])
    def row(i, phase, frac, prog, rotor, passed, crashed, tilt, dz):
        res.write({"run_id": f"{i:05d}", "status": "passed" if passed else "failed", "passed": passed, "seed": i,
                   "duration_s": 1.0, "error": "",
                   "overrides": {"scenario": str(PHASES / f"{phase}.toml"), "fault.lost_fraction": frac,
                                 "fault.progressive": prog, "fault.rotor": rotor},
                   "metrics": {"crashed": crashed, "max_tilt_after_fault_deg": tilt, "max_alt_err_after_fault_m": dz}})
    row(0, "hover", 1.0, False, 1, True, False, 4.0, 0.1)
    row(1, "hover", 1.0, False, 3, False, False, 12.0, 0.3)
    row(2, "hover", 1.0, True, 2, True, False, 3.0, 0.05)
    row(3, "cruise-10", 0.33, False, 4, False, True, 80.0, 5.0)
    phases, cols, grid = cells(list(ResultsCsv(tmp_path / "results.csv", []).rows.values()))
    assert len(phases) == 8 and phases[0] == "envelope-hover" and "envelope-cruise-10" in phases  # every phase
    assert cols == [(0.33, False), (0.33, True), (1.0, False), (1.0, True)]
    c = grid[("envelope-hover", 1.0, False)]
    assert (c.runs, c.passed, c.survived, c.worst_tilt_deg, c.worst_alt_err_m, c.flyable) == (2, 1, 2, 12.0, 0.3, True)
    c = grid[("envelope-cruise-10", 0.33, False)]
    assert (c.runs, c.passed, c.survived, c.worst_tilt_deg) == (1, 0, 0, 80.0)
    rows = list(ResultsCsv(tmp_path / "results.csv", []).rows.values())
    assert is_envelope(rows) and not is_envelope([{**rows[0], "overrides": {"scenario": "stage2-hover"}}])
    png = write_map(tmp_path, tmp_path / "map.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_an_empty_results_file_is_refused(tmp_path):
    with pytest.raises(ValueError, match="no runs"):
        write_map(tmp_path)
