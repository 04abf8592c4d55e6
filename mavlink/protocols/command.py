"""Command protocol bookkeeping (pure): COMMAND_LONG/INT -> VehicleCommand, and the
commander's VehicleCommandAck -> COMMAND_ACK back to the link and address that asked.

Retransmissions (the same command from the same sender with a higher `confirmation`, as
MAVSDK and QGC send after an ACK timeout) are idempotent: while the first is still waiting
for its ACK the copy is dropped; once answered, the cached ACK is sent again instead of
running the command twice.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from mavlink.dialect import GLOBAL_FRAMES

INT32_MAX = 2**31 - 1
PENDING_TIMEOUT_US = 10_000_000  # forget an unanswered command after 10 s
ANSWERED_KEEP_US = 3_000_000  # how long a cached ACK can answer a retransmission
IN_PROGRESS = 5


@dataclass
class Origin:
    link: str
    addr: tuple
    sysid: int
    compid: int
    params: tuple
    t_us: int
    result: int | None = None
    result_param2: int = 0


def command_int_params(frame: int, p1, p2, p3, p4, x: int, y: int, z: float) -> tuple:
    """PX4's COMMAND_INT conversion: lat/lon 1e7 for global frames, 1e4 m for local frames,
    INT32_MAX = unused (NaN)."""
    if x == INT32_MAX and y == INT32_MAX:
        p5 = p6 = math.nan
    elif frame in GLOBAL_FRAMES:
        p5, p6 = x * 1e-7, y * 1e-7
    else:
        p5, p6 = x * 1e-4, y * 1e-4
    return (p1, p2, p3, p4, p5, p6, z)


def _same(a: tuple, b: tuple) -> bool:
    return all((x == y) or (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y))
               for x, y in zip(a, b))


class CommandBook:
    def __init__(self) -> None:
        self._by_key: dict[tuple[int, int, int], Origin] = {}

    def on_command(self, link: str, addr, sysid: int, compid: int, command: int, params: tuple,
                   confirmation: int, now_us: int) -> tuple[str, Origin | None]:
        """'forward' (publish it), 'drop' (a copy of one still pending) or 'resend' (answer a
        copy with the cached ACK, returned as the Origin)."""
        self._expire(now_us)
        key = (sysid, compid, command)
        prev = self._by_key.get(key)
        if prev is not None and confirmation > 0 and _same(prev.params, params):
            if prev.result is None or prev.result == IN_PROGRESS:
                return "drop", None
            prev.link, prev.addr = link, addr
            return "resend", prev
        self._by_key[key] = Origin(link, addr, sysid, compid, tuple(params), now_us)
        return "forward", None

    def on_ack(self, command: int, target_system: int, target_component: int, result: int,
               result_param2: int, now_us: int) -> Origin | None:
        """Where this ACK goes (None: not a command we forwarded)."""
        o = self._by_key.get((target_system, target_component, command))
        if o is None:
            return None
        o.result, o.result_param2, o.t_us = result, result_param2, now_us
        return o

    def _expire(self, now_us: int) -> None:
        dead = [k for k, o in self._by_key.items()
                if now_us - o.t_us > (PENDING_TIMEOUT_US if o.result is None else ANSWERED_KEEP_US)]
        for k in dead:
            del self._by_key[k]
