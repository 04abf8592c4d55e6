"""Suite-wide rules for parallel runs (`make test` runs the suite on pytest-xdist workers).

A test marked `machine_exclusive` loads the whole machine on purpose (a CPU hog): it starts
once no other worker of the same run is inside a test (set-up and tear-down included), and
none starts until it is done. Two flocks do it: every test passes a gate file to take the
shared lock; an exclusive test holds the gate while it waits for the shared lock exclusively,
so new tests queue behind it and it is never starved. One process (no xdist): nothing to
share, nothing locked.
"""
from __future__ import annotations

import os
import tempfile

import pytest


def pytest_configure(config):
    config.addinivalue_line("markers", "machine_exclusive: loads the whole machine; runs while no other "
                                       "worker of the run is inside a test")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    run = os.environ.get("PYTEST_XDIST_TESTRUNUID")  # one id shared by every worker of a run
    if run is None:
        yield
        return
    import fcntl
    exclusive = item.get_closest_marker("machine_exclusive") is not None
    folder = os.path.join(tempfile.gettempdir(), "m4-suite-locks")
    os.makedirs(folder, exist_ok=True)
    with open(os.path.join(folder, f"{run}.gate"), "a") as gate, \
            open(os.path.join(folder, f"{run}.share"), "a") as share:
        fcntl.flock(gate, fcntl.LOCK_EX)
        try:
            fcntl.flock(share, fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
        finally:
            if not exclusive:
                fcntl.flock(gate, fcntl.LOCK_UN)
        try:
            yield
        finally:
            fcntl.flock(share, fcntl.LOCK_UN)
            fcntl.flock(gate, fcntl.LOCK_UN)
