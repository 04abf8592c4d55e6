"""kill -9 at random moments of a mission, `m4 sitl` with default options (cwd in a
temporary folder): after each restart parameters, mission, fence and rally are exactly as
before, the vehicle is disarmed and the killed flight's ULog reads to within a second of the
kill. The 20-cycle goal runs as `python -m bench.kill_cycles --cycles 20`."""
from sitl.crash_cycle import run_cycles


def test_two_kill_cycles_keep_storage_and_a_readable_log(tmp_path):
    out = run_cycles(str(tmp_path), cycles=2, seed=11, max_flight_s=8.0)
    for row in out["rows"]:
        assert row["params_intact"] and row["plans_intact"], row
        assert row["disarmed"], row
        assert row["log_readable"] and row["log_lag_s"] < 1.0, row
        assert row["console_errors"] == [], row
    assert out["ok"] == 2
    logs = {r["log"] for r in out["rows"]}
    assert len(logs) == 2  # one log per killed flight
