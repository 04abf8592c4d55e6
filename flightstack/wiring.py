"""Declared wiring: who reads and who writes each topic.

Every participant on the bus (each flight-stack module, the SITL that owns the clock, the
MAVLink endpoint) states the topics it reads and writes as class attributes, the way Drake
declares ports:

    class MixerModule:
        reads = (NmpcPlan, VehicleState, FailureDetectorStatus, VehicleStatus, VehicleLandDetected)
        writes = (ActuatorMotors, ControlAllocatorStatus, JointCommand)

`unwritten(participants)` lists topics somebody reads that nobody writes (a test keeps it
empty), and `render(participants)` prints the graph (`m4 wiring`). The logger is not a
participant: it taps every publication.
"""
from __future__ import annotations

from collections.abc import Iterable


def _topics(p, attr: str) -> tuple[type, ...]:
    ts = getattr(p, attr, None)
    if ts is None:
        raise TypeError(f"{getattr(p, 'name', p)!r} declares no `{attr}` topics")
    return tuple(ts)


def edges(participants: Iterable) -> dict[type, tuple[list[str], list[str]]]:
    """topic -> (writer names, reader names), topics in order of first mention."""
    out: dict[type, tuple[list[str], list[str]]] = {}
    for p in participants:
        for t in _topics(p, "writes"):
            out.setdefault(t, ([], []))[0].append(p.name)
        for t in _topics(p, "reads"):
            out.setdefault(t, ([], []))[1].append(p.name)
    return out


def unwritten(participants: Iterable) -> list[str]:
    """Topics read by some participant and written by none (a back door or a dead input)."""
    return [f"{t.__name__} (read by {', '.join(r)})" for t, (w, r) in edges(participants).items()
            if r and not w]


def render(participants: Iterable) -> str:
    """The graph as text: each participant with its rate, inputs and outputs, then each topic
    with its writers and readers."""
    participants = list(participants)
    lines = ["participants (rate, reads -> writes):"]
    for p in participants:
        rate = getattr(p, "rate_hz", None)
        rate_s = f"{rate:g} Hz" if rate else getattr(p, "rate_note", "event-driven")
        lines.append(f"  {p.name} [{rate_s}]")
        lines.append(f"    reads:  {', '.join(t.__name__ for t in _topics(p, 'reads')) or '-'}")
        lines.append(f"    writes: {', '.join(t.__name__ for t in _topics(p, 'writes')) or '-'}")
    lines.append("")
    lines.append("topics (writers -> readers):")
    e = edges(participants)
    width = max((len(t.__name__) for t in e), default=0)
    for t, (w, r) in e.items():
        lines.append(f"  {t.__name__:<{width}}  {', '.join(w) or '(nobody)'} -> {', '.join(r) or '(log only)'}")
    return "\n".join(lines)
