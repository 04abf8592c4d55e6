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
    """Rotor 2 raises, rotor 3 kills its worker; each run first logs "<seed> <rotor> <pid>" to
    crashy.log in $M4_TEST_RUN_LOG_DIR (conftest.py), so a test sees which process ran it, the
    killed ones included."""
    rotor = overrides.get("fault.rotor")
    with open(os.path.join(os.environ["M4_TEST_RUN_LOG_DIR"], "crashy.log"), "a") as f:
        f.write(f"{seed} {rotor} {os.getpid()}\n")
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



def _hold(overrides, seed):
    """Log "start <rotor>-<seed> <node> <pid>" to $M4_TEST_MARKER, wait (at most 120 s) for
    the file $M4_TEST_RELEASE, log "done ...". The result depends only on (overrides, seed)."""
    import ray
    node = ray.get_runtime_context().get_node_id() if ray.is_initialized() else "local"
    tag = f"{overrides.get('fault.rotor')}-{seed} {node} {os.getpid()}"
    with open(os.environ["M4_TEST_MARKER"], "a") as f:
        f.write(f"start {tag}\n")
    t0 = time.monotonic()
    while not os.path.exists(os.environ["M4_TEST_RELEASE"]) and time.monotonic() - t0 < 120:
        time.sleep(0.05)
    with open(os.environ["M4_TEST_MARKER"], "a") as f:
        f.write(f"done {tag}\n")
    return {k: v for k, v in quick(overrides, seed).items() if k != "pid"}


def held(overrides, seed):
    """Every run held until released: runs in flight on a node a test then kills."""
    return _hold(overrides, seed)


def held_rotor4(overrides, seed):
    """Only the rotor-4 runs held: the others finish, the held ones are in flight."""
    if overrides.get("fault.rotor") == 4:
        return _hold(overrides, seed)
    with open(os.environ["M4_TEST_MARKER"], "a") as f:
        f.write(f"start {overrides.get('fault.rotor')}-{seed} - {os.getpid()}\n")
    return {k: v for k, v in quick(overrides, seed).items() if k != "pid"}
