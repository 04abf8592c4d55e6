"""Runners for the campaign tests, loaded by file path ("fake_runners.py:quick") in fresh
worker processes: fast, deterministic, and some crash on purpose."""
import os
import signal
import time


def quick(overrides, seed):
    rotor, lost = overrides.get("fault.rotor", 1), overrides.get("fault.lost_fraction", 0.0)
    return {"passed": not (rotor == 4 and lost >= 0.9), "score": rotor * lost + seed % 7 * 1e-3,
            "pid": os.getpid()}


def crashy(overrides, seed):
    rotor = overrides.get("fault.rotor")
    if rotor == 2:
        raise RuntimeError(f"boom in rotor {rotor}")
    if rotor == 3:
        os.kill(os.getpid(), signal.SIGKILL)  # the worker process dies mid-case
    return quick(overrides, seed)


def slow(overrides, seed):
    time.sleep(0.25)
    return quick(overrides, seed)


def sleepy(overrides, seed):
    if overrides.get("fault.rotor") == 4:
        time.sleep(30)
    return quick(overrides, seed)


def touch(overrides, seed):
    """Leaves a marker: proves whether any run started."""
    open(os.environ["M4_TEST_MARKER"], "a").write("ran\n")
    return quick(overrides, seed)
