"""`m4 view RUN`: open a run folder's recording in the Rerun viewer.

    m4 view runs/latest                    # opens the viewer (the one in the rerun-sdk wheel)
    m4 view runs/latest --print            # what it would open, and what the recording holds
    m4 view runs/latest --screenshot shot.png --at 18.5   # a PNG at sim time 18.5 s, no window
"""
from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np

from sitl.viewer import require_display, viewer_command
from sitl.viewer.readback import find_recording, position_at, summary


def describe(rrd: str) -> str:
    s = summary(rrd)
    span = f"sim_time {s.t_min_s:.2f} .. {s.t_max_s:.2f} s" if s.t_min_s <= s.t_max_s else "no samples on sim_time"
    lines = [f"recording {s.path}: {span}, {len(s.entities)} entities"]
    trail = [e for e in s.entities if e.startswith("/world/trail/")]
    for ent, rows in s.entities.items():
        if ent not in trail:
            lines.append(f"  {ent:40s} {rows if rows else 'static'}")
    if trail:
        lines.append(f"  /world/trail/*  {len(trail)} pieces of the flown path")
    return "\n".join(lines)


def screenshot(rrd: str, png: str, at_s: float | None, settle_s: float = 12.0,
               eye_offset_N=(-1.5, -1.9, -0.9)) -> str:
    """Render the recording at sim time at_s (the end if None) in a headless viewer and save
    a PNG, the camera eye_offset_N (NED, m) from the robot and looking at it. Needs a
    graphics adapter (a GPU, or Mesa's lavapipe); no window or display."""
    import rerun as rr
    import rerun_cli

    from sitl.viewer.layout import TIMELINE
    s = summary(rrd)
    t = s.t_max_s if at_s is None else min(max(at_s, s.t_min_s), s.t_max_s)
    exe = os.path.join(os.path.dirname(rerun_cli.__file__), "rerun")  # the viewer in the wheel
    viewer = rr.Viewer.spawn(headless=True, port=_free_tcp_port(), hide_welcome_screen=True,
                             executable_path=exe, extra_args=["--window-size", "1600x1000"])
    try:
        viewer.open(os.path.abspath(rrd))
        viewer.set_time(TIMELINE, duration=t, play_state="paused")
        p = position_at(rrd, t)
        _place_camera(viewer, p + np.asarray(eye_offset_N), p)
        deadline = time.monotonic() + 60.0
        while viewer.get_state().loading and time.monotonic() < deadline:
            time.sleep(0.5)
        time.sleep(settle_s)  # let chunks arrive and the viewer's start-up notices fade
        try:
            viewer.save_screenshot(os.path.abspath(png))
        except TimeoutError:  # a software rasteriser on a busy machine: one more go
            viewer.save_screenshot(os.path.abspath(png))
    finally:
        viewer.quit()
    return png


def _place_camera(viewer, eye_N, look_at_N) -> None:
    """Point the 3-D view's camera (world NED, m), through the viewer's blueprint API."""
    bp = viewer.get_blueprint(of="recording").blueprint
    for key, arch in bp.items():
        if "SpatialInformation" in str(arch) or key.endswith("/LineGrid3D"):  # the 3-D view's properties
            view = key.rsplit("/", 1)[0]
            viewer.set_blueprint({f"{view}/EyeControls3D": {"EyeControls3D": {
                "position": list(map(float, eye_N)), "look_target": list(map(float, look_at_N))}}},
                of="recording", mode="partial")
            return


def _free_tcp_port() -> int:
    import socket
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def cmd_view(a) -> int:
    rrd = find_recording(a.run)
    if a.screenshot:
        print(f"m4 view: wrote {screenshot(rrd, a.screenshot, a.at)}")
        return 0
    cmd = viewer_command(os.path.abspath(rrd))
    if a.print:
        print(describe(rrd))
        print("viewer command: " + " ".join(cmd))
        return 0
    require_display()
    print(f"m4 view: opening {rrd} in the Rerun viewer", file=sys.stderr)
    return subprocess.call(cmd)


def register(sub) -> None:
    p = sub.add_parser("view", help="open a run folder's 3-D recording (flight.rrd) in the Rerun viewer")
    p.add_argument("run", help="run folder (e.g. runs/latest) or a .rrd file")
    p.add_argument("--print", action="store_true",
                   help="print what the recording holds and the viewer command instead of opening it")
    p.add_argument("--screenshot", metavar="PNG", help="save a PNG from a headless viewer instead of a window")
    p.add_argument("--at", type=float, default=None, metavar="S", help="sim time of the screenshot (default: the end)")
    p.set_defaults(func=cmd_view)
