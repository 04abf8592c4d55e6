"""The live 3-D view of the M4 (Rerun): a bus tap that writes `flight.rrd` in the run folder
and, when asked, streams to a Rerun viewer; `m4 view RUN` opens a recording.

An edge package: it reads topics like the logger does and is never imported by flightstack.
"""
from __future__ import annotations

import os
import socket
import subprocess
import sys

RRD_NAME = "flight.rrd"
VIEWER_PORT = 9876  # Rerun's default: SDKs and `rerun` find a running viewer there


class ViewerError(ValueError):
    """The live view cannot start (no display); the message says what to do instead."""


def viewer_command(*args: str) -> list[str]:
    """The viewer shipped in the rerun-sdk wheel, through this Python (no PATH needed)."""
    return [sys.executable, "-m", "rerun_cli", *args]


def _listening(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.5)
        return s.connect_ex(("127.0.0.1", port)) == 0


def require_display() -> None:
    """Refuse --view before anything flies when no window can open."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ViewerError("the viewer needs a display (DISPLAY or WAYLAND_DISPLAY is not set): fly without "
                          "--view and open flight.rrd where there is one (`m4 view RUN`), or use "
                          "`m4 view RUN --print` / `--screenshot PNG` here")


def ensure_viewer(port: int = VIEWER_PORT) -> str:
    """The gRPC URL of a Rerun viewer on port: one already open, or a new window."""
    require_display()
    if not _listening(port):
        subprocess.Popen(viewer_command("--port", str(port), "--hide-welcome-screen"), start_new_session=True,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return f"rerun+http://127.0.0.1:{port}/proxy"


def attach(sim, out_dir: str | None, live: bool = False, name: str = "m4", **kw):
    """Record `sim` (a sitl.sim.Simulation) into out_dir/flight.rrd and/or a live viewer.

    Returns the recorder (call .close() when the flight ends), or None when there is
    nothing to record to."""
    if out_dir is None and not live:
        return None
    from sitl.viewer.recorder import ViewRecorder
    rec = ViewRecorder(sim.model, sim.projection, rrd_path=os.path.join(out_dir, RRD_NAME) if out_dir else None,
                       live=live, name=name, **kw)
    sim.bus.taps.append(rec)
    return rec
