"""Suite-wide rules for parallel runs (`make test` runs the suite on pytest-xdist workers,
`--dist loadgroup`).

Which tests may part: a file goes to one worker whole and in order (its module-scoped
fixtures, a SITL, a MAVSDK session, a Ray cluster, start once; tests that build on each
other keep their order), except the long files in SPREAD, whose tests each fly or build
their own and go test by test to whichever worker is free.

In what order: the workers take work in collection order, so the long files come first
(LONG_FIRST, from one measured run): long work started last would finish alone while the
other worker idles. An unlisted file only runs later; nothing else depends on the list.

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


SPREAD = {"tests/sitl/scenarios/test_thesis_matrix.py", "tests/sitl/test_missions_flown.py",
          "tests/sitl/test_failure_actions_flown.py", "tests/sitl/test_storage.py",
          "tests/sitl/campaign/test_campaign_run.py"}
LONG_FIRST = [  # seconds of one serial run on this 2-core machine: 117 106 59 51 47 41 37 35 29 ... 10
    "tests/sitl/scenarios/test_thesis_matrix.py", "tests/sitl/test_missions_flown.py", "tests/mavlink/test_mav_sitl.py",
    "tests/sitl/test_failure_actions_flown.py", "tests/mavlink/test_mavsdk_mission.py",
    "tests/sitl/campaign/test_campaign_ray.py", "tests/mavlink/test_mavsdk_offboard.py",
    "tests/mavlink/test_mavsdk_action.py", "tests/sitl/scenarios/test_scenario_workers.py",
    "tests/sitl/campaign/test_campaign_run.py", "tests/sitl/test_storage_kill.py", "tests/sitl/test_replay_sitl.py",
    "tests/mavlink/test_mav_log_download.py", "tests/mavlink/test_mav_signing_clients.py",
    "tests/flightstack/nmpc/test_nmpc_controller.py", "tests/sitl/test_storage.py",
    "tests/flightstack/navigator/test_navigator_mission.py", "tests/flightstack/failure_detector/test_fdi_sitl.py",
    "tests/mavlink/test_mav_commands.py", "tests/flightstack/nmpc/test_nmpc_closed_loop.py",
    "tests/flightstack/failure_detector/test_fd_drag.py", "tests/flightstack/ekf/test_ekf_accuracy.py",
    "tests/mavlink/test_mav_cli.py",
]


def pytest_collection_modifyitems(config, items):
    rank = {f: k for k, f in enumerate(LONG_FIRST)}
    exclusive = {_file(i) for i in items if i.get_closest_marker("machine_exclusive") is not None}
    # a file with an exclusive test last: that test waits for the other workers anyway
    items.sort(key=lambda i: (_file(i) in exclusive, rank.get(_file(i), len(rank))))  # stable
    for item in items:
        if _file(item) not in SPREAD:
            item.add_marker(pytest.mark.xdist_group(_file(item)))


def _file(item) -> str:
    return item.nodeid.split("::")[0]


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
