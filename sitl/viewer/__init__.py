"""The live 3-D view of the M4 (Rerun): a bus tap that writes `flight.rrd` in the run folder
and, when asked, streams to a Rerun viewer; `m4 view RUN` opens a recording.

An edge package: it reads topics like the logger does and is never imported by flightstack.
"""
from __future__ import annotations

import os

RRD_NAME = "flight.rrd"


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
