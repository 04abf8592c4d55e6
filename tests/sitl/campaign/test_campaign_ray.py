"""Campaign on Ray: a local Ray instance started by the test, the campaign connects to it by
address like `m4 campaign FILE --ray ADDRESS` would."""
import csv
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from sitl.campaign import run_campaign

RUNNERS = Path(__file__).with_name("fake_runners.py")

HEAD = textwrap.dedent("""
    import sys, ray
    ray.init(num_cpus=2, include_dashboard=False, logging_level="ERROR")
    print(ray.get_runtime_context().gcs_address, flush=True)
    sys.stdin.readline()  # until the test closes our stdin
    ray.shutdown()
""")


@pytest.fixture(scope="module")
def ray_address():
    pytest.importorskip("ray")
    # A throw-away local instance: no token authentication on either side.
    env = {**os.environ, "RAY_AUTH_MODE": "disabled"}
    head = subprocess.Popen([sys.executable, "-c", HEAD], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    address = head.stdout.readline().strip()
    if not address:
        err = head.stderr.read() if head.poll() is not None else ""
        head.kill()
        head.wait()
        pytest.skip(f"a local Ray instance cannot start here: {err.strip()[-300:]}")
    yield address
    head.stdin.close()  # the head shuts its Ray instance down and exits
    try:
        head.wait(timeout=60)
    except subprocess.TimeoutExpired:
        head.kill()
        head.wait()
    head.stdout.close()
    head.stderr.close()


def test_campaign_on_a_ray_cluster(ray_address, tmp_path, monkeypatch):
    monkeypatch.setenv("RAY_AUTH_MODE", "disabled")
    f = tmp_path / "c.toml"
    f.write_text(f'[campaign]\nname = "ray"\nscenario = "stage2-hover"\nrunner = "{RUNNERS}:crashy"\n'
                 f'runs = 8\nseed = 3\n[sweep]\n"fault.rotor" = [1, 2, 3, 4]\n"fault.lost_fraction" = [1.0]\n')
    out = tmp_path / "out"
    s = run_campaign(str(f), out_dir=out, ray_address=ray_address, progress=False)
    with open(out / "results.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert sorted(r["run_id"] for r in rows) == [f"{i:05d}" for i in range(8)]
    st = {r["set:fault.rotor"]: (r["status"], r["error"]) for r in rows}
    assert st["1"] == ("passed", "") and st["4"] == ("failed", "")
    assert st["2"][0] == "error" and st["2"][1].startswith("RuntimeError: boom in rotor 2")
    assert st["3"][0] == "error" and ("Crashed" in st["3"][1] or "died" in st["3"][1])  # worker killed
    assert (s["passed"], s["failed"], s["errors"]) == (2, 2, 4) and s["backend"] == f"ray:{ray_address}"
    # the same plan as a local run would make: identical seeds per run id
    local = run_campaign(str(f), out_dir=tmp_path / "local", workers=2, progress=False)
    assert local["success_rate"] == s["success_rate"]
