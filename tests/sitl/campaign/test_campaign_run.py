"""Campaign runs on local worker processes: crashing cases, timeouts, CSV + summary + plots,
interrupt and resume, the CLI."""
import argparse
import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from sitl.campaign import run_campaign
from sitl.campaign.cli import register

RUNNERS = Path(__file__).with_name("fake_runners.py")


def write(tmp_path, runner, sweep, **c):
    lines = ["[campaign]", 'name = "t"', 'scenario = "stage2-hover"', f'runner = "{RUNNERS}:{runner}"']
    lines += [f"{k} = {json.dumps(v)}" for k, v in c.items()]
    lines += ["[sweep]"] + [f'"{k}" = {v}' for k, v in sweep.items()]
    f = tmp_path / "c.toml"
    f.write_text("\n".join(lines) + "\n")
    return f


def rows(out):
    with open(out / "results.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_crashing_workers_mark_their_row_and_the_campaign_carries_on(tmp_path):
    f = write(tmp_path, "crashy", {"fault.rotor": "[1, 2, 3, 4]", "fault.lost_fraction": "[1.0]"},
              runs=8, worst_metric="score")
    out = tmp_path / "out"
    s = run_campaign(str(f), out_dir=out, workers=2, progress=False)
    r = rows(out)
    assert [x["run_id"] for x in sorted(r, key=lambda x: x["run_id"])] == [f"{i:05d}" for i in range(8)]
    by_rotor = {}
    for x in r:
        by_rotor.setdefault(x["set:fault.rotor"], set()).add((x["status"], x["error"].split(" (at")[0]))
    assert by_rotor["1"] == {("passed", "")}
    assert by_rotor["2"] == {("error", "RuntimeError: boom in rotor 2")}
    assert by_rotor["3"] == {("error", "worker process died (signal SIGKILL)")}
    assert by_rotor["4"] == {("failed", "")}  # the criteria said no: a result, not a crash
    assert (s["runs_completed"], s["passed"], s["failed"], s["errors"]) == (8, 2, 2, 4)
    assert s["success_rate"] == 0.25 and s["complete"]
    assert s["by"]["fault.rotor"]["1"] == {"runs": 2, "passed": 2, "success_rate": 1.0}
    worst = s["worst_cases"]
    assert [w["status"] for w in worst[:6]] == ["error"] * 4 + ["failed"] * 2
    assert worst[0]["replay"].startswith("m4 scenario stage2-hover --set fault.lost_fraction=1.0 --set fault.rotor=")
    assert f"--seed {worst[0]['seed']}" in worst[0]["replay"]
    assert json.loads((out / "summary.json").read_text())["errors"] == 4
    assert (out / "success_map.png").stat().st_size > 1000 and (out / "campaign.toml").exists()
    # Which worker takes which run is the scheduler's choice. That every run started once
    # (a killed run is not retried) and each kill took its own process, needing a
    # replacement, is not.
    seeds = {x["seed"] for x in r}
    log = Path(os.environ["M4_TEST_RUN_LOG_DIR"]) / "crashy.log"
    ran = [line.split()[1:] for line in log.read_text().splitlines() if line.split()[0] in seeds]
    assert sorted(rotor for rotor, _ in ran) == sorted(["1", "2", "3", "4"] * 2)
    assert len({pid for rotor, pid in ran if rotor == "3"}) == 2


def test_timeout_kills_the_case_not_the_campaign(tmp_path):
    # 10 s: room for a loaded machine to start a worker and run the quick case; the other sleeps 30 s
    f = write(tmp_path, "sleepy", {"fault.rotor": "[3, 4]"}, timeout_s=10.0)
    s = run_campaign(str(f), out_dir=tmp_path / "out", workers=2, progress=False)
    r = {x["set:fault.rotor"]: x for x in rows(tmp_path / "out")}
    assert r["3"]["status"] == "passed"
    assert r["4"]["status"] == "error" and "timed out after 10 s" in r["4"]["error"]
    assert s["errors"] == 1


def test_interrupt_keeps_finished_rows_and_rerun_resumes(tmp_path):
    f = write(tmp_path, "slow", {"fault.rotor": "[1, 2, 3, 4]", "fault.lost_fraction": "[0.5, 1.0]"},
              runs=16)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "sitl.campaign", str(f), "--workers", "2",
                             "--out", str(out), "--quiet"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if (out / "results.csv").exists() and len(rows(out)) >= 3:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    assert "interrupted" in err
    kept = rows(out)
    assert 3 <= len(kept) < 16
    s = run_campaign(str(f), out_dir=out, workers=2, progress=False)
    final = rows(out)
    ids = [x["run_id"] for x in final]
    assert sorted(ids) == [f"{i:05d}" for i in range(16)]  # every run once: nothing re-run
    assert final[:len(kept)] == kept
    assert s["this_session"]["runs"] == 16 - len(kept) and s["complete"]
    assert s["passed"] == 14  # rotor 4 at lost fraction 1.0 fails, in both replicas


def test_changed_campaign_file_is_not_mixed_into_old_results(tmp_path):
    f = write(tmp_path, "quick", {"fault.rotor": "[1, 2]"})
    run_campaign(str(f), out_dir=tmp_path / "out", workers=1, progress=False)
    f = write(tmp_path, "quick", {"fault.rotor": "[3, 4]"})
    try:
        run_campaign(str(f), out_dir=tmp_path / "out", workers=1, progress=False)
    except ValueError as e:
        assert "other values" in str(e)
    else:
        raise AssertionError("a changed campaign must not resume into old results")


def test_cli_registers_the_campaign_subcommand(tmp_path):
    ap = argparse.ArgumentParser(prog="m4")
    register(ap.add_subparsers(dest="cmd"))
    a = ap.parse_args(["campaign", "x.toml", "--workers", "3", "--ray", "10.0.0.1:6379", "--out", "d"])
    assert (a.file, a.workers, a.ray, a.out) == ("x.toml", 3, "10.0.0.1:6379", "d")
    f = write(tmp_path, "quick", {"fault.rotor": "[1, 4]", "fault.lost_fraction": "[1.0]"})
    p = subprocess.run([sys.executable, "-m", "sitl.campaign", str(f), "--workers", "1", "--out",
                        str(tmp_path / "o"), "--json", "--quiet"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout)  # stdout is only the JSON (worker chatter goes to stderr)
    assert s["success_rate"] == 0.5 and s["runs_completed"] == 2
    bad = tmp_path / "bad.toml"
    bad.write_text('[campaign]\nname = "b"\nscenario = "stage2-hover"\n[sweep]\n"nope" = [1]\n')
    p = subprocess.run([sys.executable, "-m", "sitl.campaign", str(bad)], capture_output=True, text=True)
    assert p.returncode == 2 and "nope" in p.stderr and not os.path.exists("runs/campaign-b")


def test_a_limited_campaign_flies_a_seeded_sample_and_a_larger_limit_resumes_it(tmp_path):
    f = write(tmp_path, "quick", {"fault.rotor": "[1, 2, 3, 4]", "fault.time_s": "{min = 1.0, max = 5.0}"},
              runs=20, seed=3)
    out = tmp_path / "out"
    s = run_campaign(str(f), out_dir=out, workers=1, progress=False, limit=4)
    assert s["runs_completed"] == s["runs_planned"] == 4 and s["sample_of"] == 20 and s["complete"]
    assert sorted(x["run_id"] for x in rows(out)) == ["00000", "00001", "00002", "00003"]
    s = run_campaign(str(f), out_dir=out, workers=1, progress=False, limit=6)
    assert s["this_session"]["runs"] == 2 and s["runs_completed"] == 6  # the first four kept
    full = run_campaign(str(f), out_dir=tmp_path / "all", workers=1, progress=False)
    assert "sample_of" not in full
    by_id = {x["run_id"]: x for x in rows(tmp_path / "all")}
    for x in rows(out):  # the sample is the full campaign's first runs, value for value
        assert x["set:fault.time_s"] == by_id[x["run_id"]]["set:fault.time_s"] and x["seed"] == by_id[x["run_id"]]["seed"]
