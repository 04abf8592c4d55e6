"""Campaign on a real multi-node Ray cluster (ray.cluster_utils.Cluster: a head and a second
node, each with its own raylet, as Ray's own tests run them), reached by address like
`m4 campaign FILE --ray ADDRESS`: a case that crashes its worker is reported, a lost node's
runs run again elsewhere, a killed driver resumes without re-running a finished run."""
import csv
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest

from sitl.campaign import run_campaign

RUNNERS = Path(__file__).with_name("fake_runners.py")
REPO = Path(__file__).resolve().parents[3]
SESSION_KEYS = {"this_session", "mean_run_s", "out_dir", "backend", "plots", "plots_error"}


def wait_for(cond, timeout_s=240.0, what="condition"):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        v = cond()
        if v:
            return v
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    pytest.importorskip("ray")
    from ray.cluster_utils import Cluster
    files = tmp_path_factory.mktemp("ray-markers")
    # Raylets and their workers inherit these (the held runners read them). A throw-away
    # cluster: no token authentication; node death noticed in ~2 s instead of ~30 s.
    env = {"RAY_AUTH_MODE": "disabled", "M4_TEST_MARKER": str(files / "marker"),
           "M4_TEST_RELEASE": str(files / "release")}
    old = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        c = Cluster(initialize_head=True, head_node_args={
            "num_cpus": 1, "include_dashboard": False,
            "_system_config": {"health_check_period_ms": 500, "health_check_failure_threshold": 4}})
    except Exception as e:
        pytest.skip(f"a local Ray cluster cannot start here: {e}")
    c.files = files
    try:
        c.worker = c.add_node(num_cpus=2)
        c.wait_for_nodes()
        yield c
    finally:
        c.shutdown()
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def reset(c, release: bool) -> None:
    for name in ("marker", "release"):
        (c.files / name).unlink(missing_ok=True)
    (c.files / "marker").touch()
    if release:
        (c.files / "release").touch()


def marker(c) -> list[list[str]]:
    return [line.split() for line in (c.files / "marker").read_text().splitlines() if line.strip()]


def campaign_file(tmp_path, runner, runs):
    f = tmp_path / "c.toml"
    f.write_text(f'[campaign]\nname = "ray"\nscenario = "stage2-hover"\nrunner = "{RUNNERS}:{runner}"\n'
                 f'runs = {runs}\nseed = 3\n[sweep]\n"fault.rotor" = [1, 2, 3, 4]\n"fault.lost_fraction" = [1.0]\n')
    return f


def cli(f, address, out):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    return subprocess.Popen([sys.executable, "-m", "sitl.campaign", str(f), "--ray", address,
                             "--out", str(out)], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def csv_run_ids(out):
    with open(out / "results.csv", newline="") as fh:
        return [r["run_id"] for r in csv.DictReader(fh)]


def rows(out):
    with open(out / "results.csv", newline="") as fh:
        return {r["run_id"]: r for r in csv.DictReader(fh)}


def test_campaign_on_a_ray_cluster(cluster, tmp_path):
    f = campaign_file(tmp_path, "crashy", 8)
    out = tmp_path / "out"
    s = run_campaign(str(f), out_dir=out, ray_address=cluster.address, progress=False)
    with open(out / "results.csv", newline="") as fh:
        got = list(csv.DictReader(fh))
    assert sorted(r["run_id"] for r in got) == [f"{i:05d}" for i in range(8)]
    st = {r["set:fault.rotor"]: (r["status"], r["error"]) for r in got}
    assert st["1"] == ("passed", "") and st["4"] == ("failed", "")
    assert st["2"][0] == "error" and st["2"][1].startswith("RuntimeError: boom in rotor 2")
    # the case killed its own worker: reported, not re-run as a lost node would be
    assert st["3"][0] == "error" and ("Crashed" in st["3"][1] or "died" in st["3"][1])
    assert (s["passed"], s["failed"], s["errors"]) == (2, 2, 4) and s["backend"] == f"ray:{cluster.address}"
    # the same plan as a local run would make: identical seeds per run id
    local = run_campaign(str(f), out_dir=tmp_path / "local", workers=2, progress=False)
    assert local["success_rate"] == s["success_rate"]


def test_killed_driver_resumes_without_rerunning_a_finished_run(cluster, tmp_path):
    reset(cluster, release=False)
    f, out = campaign_file(tmp_path, "held_rotor4", 8), tmp_path / "out"
    p = cli(f, cluster.address, out)
    try:  # runs 3 and 7 (rotor 4) hold a CPU each; the six others finish
        wait_for(lambda: (out / "results.csv").exists() and len(csv_run_ids(out)) == 6 or p.poll() is not None,
                 what="six finished rows")
        assert p.poll() is None, p.communicate()
        finished = set(csv_run_ids(out))
        p.send_signal(signal.SIGKILL)  # no clean-up at all
        p.wait()
    finally:
        if p.poll() is None:
            p.kill()
    p.communicate()
    (cluster.files / "release").touch()
    p = cli(f, cluster.address, out)
    _, err = p.communicate(timeout=600)
    assert p.returncode == 0, err
    assert "resuming, 6 of 8 runs already" in err
    ids = csv_run_ids(out)
    assert sorted(ids) == [f"{i:05d}" for i in range(8)] and len(ids) == 8
    started = Counter(m[1] for m in marker(cluster) if m[0] == "start")
    by_id = rows(out)
    for rid in finished:
        assert started[f"{by_id[rid]['set:fault.rotor']}-{by_id[rid]['seed']}"] == 1, rid


def test_lost_node_runs_rerun_elsewhere_and_the_summary_matches_a_local_run(cluster, tmp_path):
    reset(cluster, release=False)
    f, out = campaign_file(tmp_path, "held", 6), tmp_path / "out"
    node = cluster.worker.node_id
    p = cli(f, cluster.address, out)
    try:
        on_node = wait_for(lambda: [m for m in marker(cluster) if m[0] == "start" and m[2] == node]
                           or p.poll() is not None, what="a run started on the second node")
        assert p.poll() is None, p.communicate()
        cluster.remove_node(cluster.worker, allow_graceful=False)
        # the machine is gone: none of its processes may finish a run afterwards
        for m in marker(cluster):
            if m[2] == node:
                try:
                    os.kill(int(m[3]), signal.SIGKILL)
                except ProcessLookupError:
                    pass
        wait_for(lambda: all(not Path(f"/proc/{m[3]}").exists() for m in on_node), what="the node's workers gone")
        (cluster.files / "release").touch()
        _, err = p.communicate(timeout=600)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    assert p.returncode == 0, err
    log = marker(cluster)
    lost = {m[1] for m in on_node}
    assert lost and not any(m[0] == "done" and m[2] == node for m in log)  # killed in flight
    for tag in lost:  # ... and run again on a live node
        assert any(m[0] == "done" and m[1] == tag and m[2] != node for m in log), tag
    assert "lost its node" in err
    ids = csv_run_ids(out)
    assert len(ids) == 6 and sorted(ids) == [f"{i:05d}" for i in range(6)]  # each run exactly once
    got = rows(out)
    assert all(r["status"] != "error" for r in got.values()), [r["error"] for r in got.values()]
    # the same campaign on the local pool: same seeds, same metrics, same summary
    local_out = tmp_path / "local"
    local = run_campaign(str(f), out_dir=local_out, workers=2, progress=False, plots=False)
    ray_summary = __import__("json").loads((out / "summary.json").read_text())
    assert {k: v for k, v in ray_summary.items() if k not in SESSION_KEYS} == \
        {k: v for k, v in local.items() if k not in SESSION_KEYS}
    want = rows(local_out)
    for rid, r in got.items():
        assert {k: v for k, v in r.items() if k != "duration_s"} == \
            {k: v for k, v in want[rid].items() if k != "duration_s"}, rid
