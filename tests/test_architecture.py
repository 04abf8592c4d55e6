"""The house rules as checks: import-linter contracts (which package may import which, in
pyproject.toml) and ruff (pyflakes, pycodestyle, bugbear). Both run on the whole tree."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _run(args: list[str]) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    return subprocess.run(args, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)


def test_import_contracts_hold():
    lint_imports = Path(sys.executable).parent / "lint-imports"
    r = _run([str(lint_imports), "--no-cache", "--no-logo", "--config", str(ROOT / "pyproject.toml")])
    assert r.returncode == 0, r.stdout + r.stderr
    assert "3 kept, 0 broken" in r.stdout


def test_ruff_finds_nothing():
    r = _run([sys.executable, "-m", "ruff", "check", "--no-cache", "flightstack", "sitl", "mavlink", "bench", "tests"])
    assert r.returncode == 0, r.stdout + r.stderr



def test_every_source_file_under_400_lines():
    """One job a file: a file that reaches 400 lines is doing several (split it by job)."""
    long = {str(p.relative_to(ROOT)): n for pkg in ("flightstack", "sitl", "mavlink", "bench")
            for p in (ROOT / pkg).rglob("*.py") if (n := len(p.read_text().splitlines())) >= 400}
    assert long == {}


def test_tests_never_import_the_benchmarks():
    """Benchmarks report figures; what a test needs from them lives in the packages."""
    offenders = []
    for p in (ROOT / "tests").rglob("*.py"):
        for line in p.read_text().splitlines():
            words = line.split()
            if words[:1] in (["import"], ["from"]) and len(words) > 1 and words[1].split(".")[0] == "bench":
                offenders.append(f"{p.relative_to(ROOT)}: {line.strip()}")
    assert offenders == []
