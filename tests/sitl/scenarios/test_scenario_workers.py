"""`m4 scenario all` on worker processes flies each scenario exactly as one after another
does: same metrics to the last digit, results in the order asked, one report per flight."""
import json

import pytest

from sitl.cli import main
from sitl.scenarios.cli import _fly_in_workers
from sitl.scenarios.runner import run_scenario
from sitl.scenarios.schema import load

SCN = """[scenario]
name = "{name}"
kind = "hover"
duration_s = 1.5
seed = {seed}
[initial]
takeoff_alt_m = 2.5
{fault}
[pass]
max_tilt_after_fault_deg = 10.0
"""
SKIP = {"wall_time_s", "rtf", "run_dir", "plots", "nmpc_solve_ms"}  # the wall clock and where it wrote


def test_workers_fly_what_one_process_flies(tmp_path):
    files = []
    for name, seed, fault in (("calm", 3, ""), ("lossy", 4, "[[fault]]\ntime_s = 0.5\nrotor = 2\nlost_fraction = 0.5")):
        f = tmp_path / f"{name}.toml"
        f.write_text(SCN.format(name=name, seed=seed, fault=fault))
        files.append(str(f))
    scenarios = [load(f) for f in files]
    reported, turns = [], []
    par = _fly_in_workers(files, scenarios, {}, str(tmp_path / "par"), False, 2, reported.append, turns)
    assert [m["scenario"] for m in par] == ["calm", "lossy"] and len(reported) == 2 and turns == []
    for scn, m in zip(scenarios, par):
        alone = json.loads(json.dumps(run_scenario(scn, out_dir=str(tmp_path / scn.name), progress=False),
                                      default=str))
        assert m["passed"] is alone["passed"]
        assert [f["rotor"] for f in m.get("faults", [])] == ([2] if scn.name == "lossy" else [])
        for k in set(alone) - SKIP:
            if not k.startswith("_"):
                assert json.dumps(m[k], default=str) == json.dumps(alone[k], default=str), k
        assert (tmp_path / "par").exists()


@pytest.mark.parametrize("n", ["0", "-2"])
def test_no_workers_is_refused_before_anything_flies(tmp_path, capsys, n):
    assert main(["scenario", "all", "--workers", n, "--out", str(tmp_path)]) == 2
    assert "--workers must be 1 or more" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())
