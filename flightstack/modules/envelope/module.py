"""EnvelopeModule: FailureDetectorStatus -> FlightEnvelope (on change, and once a second for
the log and the ground station), plus a STATUSTEXT naming what is left after a change."""
from __future__ import annotations

import math

from flightstack import mav_enums as mav
from flightstack.lib.envelope.envelope import Envelope
from flightstack.modules.envelope.config import envelope_config
from flightstack.params import ParamStore
from flightstack.topics import FailureDetectorStatus, FlightEnvelope, StatusText

REPUBLISH_US = 1_000_000


def describe(env: FlightEnvelope) -> str:
    if env.thrust_ratio <= 0.0:
        return "Envelope: no static hover left, descend"
    return (f"Envelope: thrust margin {100 * env.margin:.0f} %, climb {env.climb_max_m_s:.1f} m/s, "
            f"speed {env.speed_max_m_s:.1f} m/s, tilt {math.degrees(env.tilt_max_rad):.0f} deg")


class EnvelopeModule:
    name = "envelope"
    rate_hz = 50.0
    reads = (FailureDetectorStatus,)
    writes = (FlightEnvelope, StatusText)
    reads = (FailureDetectorStatus,)
    writes = (FlightEnvelope, StatusText)

    def __init__(self, bus, params: ParamStore, model, articulation: str = "full", **opts):
        self.bus, self.params = bus, params
        self._full = articulation == "full"
        self.core = Envelope(model, envelope_config(params, self._full))
        self._generation = params.generation
        self._last: FlightEnvelope | None = None

    def update_params(self) -> None:
        if self.params.generation != self._generation:
            self._generation = self.params.generation
            self.core.configure(envelope_config(self.params, self._full))

    def update(self, now_us: int) -> None:
        self.update_params()
        fd = self.bus.latest(FailureDetectorStatus)
        if fd is None:
            return
        env = self.core.step(now_us, fd.effectiveness, fd.motor_failure_mask)
        if env is not None:
            if self._last is not None:  # a change in flight: tell the operator what is left
                sev = mav.SEVERITY_CRITICAL if env.degraded else mav.SEVERITY_INFO
                self.bus.publish(StatusText(now_us, describe(env), sev))
            self._last = env
            self.bus.publish(env)
        elif self._last is not None and now_us - self._last.timestamp_us >= REPUBLISH_US:
            self._last = FlightEnvelope(now_us, self._last.thrust_ratio, self._last.climb_max_m_s,
                                        self._last.speed_max_m_s, self._last.acc_hor_max_m_s2,
                                        self._last.tilt_max_rad, self._last.effectiveness)
            self.bus.publish(self._last)
