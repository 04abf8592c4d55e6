"""The free-port helper with several processes: a block another process has claimed is
never handed out, even before that process has bound a single port (a SITL binds its ports
only after its start-up, so a bind check alone lets two test workers pick the same block);
within one process a block is handed out again while its ports are free."""
import os
import subprocess
import sys

import pytest

from mavlink.link import free_port_offset

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
FIRST, STEP = 1000, 100  # the helper's defaults
HOLDER = ("import sys; from mavlink.link import free_port_offset; "
          f"print(free_port_offset({FIRST}, salt=int(sys.argv[1])), flush=True); sys.stdin.read()")


def test_a_block_claimed_by_another_process_is_skipped():
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(os.getpid())], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True, env=env)
    try:
        theirs = int(holder.stdout.readline())  # claimed, no port bound
        at_theirs = (theirs - FIRST) // STEP  # the salt whose first candidate is their block
        mine = free_port_offset(FIRST, salt=at_theirs)
        assert mine != theirs and FIRST <= mine < FIRST + 90 * STEP
        assert free_port_offset(FIRST, salt=at_theirs) == mine  # ours, and free: ours again
        with pytest.raises(RuntimeError, match="no free block"):
            free_port_offset(theirs, tries=1)  # their block alone: refused while they live
    finally:
        holder.stdin.close()
        holder.wait(60)
    assert holder.returncode == 0
