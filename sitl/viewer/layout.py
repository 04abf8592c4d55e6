"""How the recording is laid out in the Rerun viewer: the 3-D scene beside the signals, on
one `sim_time` timeline. Shipped in every recording as its default blueprint."""
from __future__ import annotations

TIMELINE = "sim_time"

# (entity under /signals, panel title)
SIGNAL_PANELS = (
    ("altitude_m", "altitude (m): true, estimated, reference"),
    ("tilt_deg", "tilt (deg): true, estimated"),
    ("thrust_N", "rotor thrust (N): commanded, delivered"),
    ("effectiveness", "rotor effectiveness: true, estimated"),
    ("mode", "mode (PX4 nav_state)"),
)


def blueprint():
    """The default layout. The camera frames the whole scene; double-click the robot to
    follow it (`m4 view --screenshot` places its own camera)."""
    import rerun.blueprint as rrb

    scene = rrb.Spatial3DView(
        origin="/world", name="M4 (world NED)",
        line_grid=rrb.archetypes.LineGrid3D(visible=True, spacing=1.0))
    signals = [rrb.TimeSeriesView(origin=f"/signals/{ent}", name=title) for ent, title in SIGNAL_PANELS]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(scene, rrb.TextLogView(origin="/events", name="events"), row_shares=[4, 1]),
            rrb.Vertical(*signals),
            column_shares=[3, 2]),
        rrb.TimePanel(timeline=TIMELINE),
        collapse_panels=True,
    )
