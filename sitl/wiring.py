"""The participants of a SITL flight, for the declared-wiring graph (`m4 wiring`): the SITL
that owns the clock and the sensors, every flight-stack module in run order, and the
MAVLink endpoint."""
from __future__ import annotations


def participants(truth_state: bool = False) -> list[type]:
    from flightstack.stack import module_classes
    from mavlink.endpoint import MavlinkEndpoint
    from sitl.lockstep import LockstepRunner

    return [LockstepRunner, *module_classes(truth_state), MavlinkEndpoint]


def wiring_cli(truth_state: bool = False) -> int:
    from flightstack.wiring import render, unwritten

    parts = participants(truth_state)
    print(render(parts))
    missing = unwritten(parts)
    for m in missing:
        print(f"m4 wiring: nobody writes {m}")
    return 1 if missing else 0
