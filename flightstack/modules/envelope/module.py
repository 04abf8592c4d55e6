"""EnvelopeModule: FailureDetectorStatus + BatteryStatus -> FlightEnvelope (on change, and once a
second for the log and the ground station), plus a STATUSTEXT naming what is left after a change
of the detector's verdict, and after a battery change of the margin while degraded (at most one
such every BATTERY_TEXT_US: the voltage sags with every manoeuvre)."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from flightstack import mav_enums as mav
from flightstack.lib.envelope.envelope import Envelope
from flightstack.modules.envelope.config import envelope_config
from flightstack.params import ParamStore
from flightstack.topics import BatteryStatus, FailureDetectorStatus, FlightEnvelope, StatusText

REPUBLISH_US = 1_000_000
BATTERY_TEXT_US = 3_000_000
BATTERY_TEXT_MARGIN = 0.01  # a battery-only change of the margin worth telling, when degraded


def describe(env: FlightEnvelope) -> str:
    if env.thrust_ratio <= 0.0:
        return "Envelope: no static hover left, descend"
    return (f"Envelope: thrust margin {100 * env.margin:.0f} %, climb {env.climb_max_m_s:.1f} m/s, "
            f"speed {env.speed_max_m_s:.1f} m/s, tilt {math.degrees(env.tilt_max_rad):.0f} deg, "
            f"rotor max {env.thrust_max_N:.1f} N")


class EnvelopeModule:
    name = "envelope"
    rate_hz = 50.0
    reads = (FailureDetectorStatus, BatteryStatus)
    writes = (FlightEnvelope, StatusText)

    def __init__(self, bus, params: ParamStore, model, articulation: str = "full", **opts):
        self.bus, self.params = bus, params
        self._full = articulation == "full"
        self.core = Envelope(model, envelope_config(params, self._full))
        self._generation = params.generation
        self._last: FlightEnvelope | None = None
        self._told: FlightEnvelope | None = None  # the last one a STATUSTEXT described

    def update_params(self) -> None:
        if self.params.generation != self._generation:
            self._generation = self.params.generation
            self.core.configure(envelope_config(self.params, self._full))

    def update(self, now_us: int) -> None:
        self.update_params()
        fd = self.bus.latest(FailureDetectorStatus)
        if fd is None:
            return
        env = self.core.step(now_us, fd.effectiveness, fd.motor_failure_mask, self.bus.latest(BatteryStatus))
        if env is not None:
            if self._last is not None and self._worth_telling(now_us, env):
                sev = mav.SEVERITY_CRITICAL if env.degraded else mav.SEVERITY_INFO
                self.bus.publish(StatusText(now_us, describe(env), sev))
                self._told = env
            self._last = env
            self.bus.publish(env)
        elif self._last is not None and now_us - self._last.timestamp_us >= REPUBLISH_US:
            self._last = replace(self._last, timestamp_us=now_us)
            self.bus.publish(self._last)

    def _worth_telling(self, now_us: int, env: FlightEnvelope) -> bool:
        """A changed verdict always; a battery-only change when degraded, the margin moved by
        BATTERY_TEXT_MARGIN and the last text is BATTERY_TEXT_US old."""
        told = self._told if self._told is not None else self._last
        if not np.array_equal(env.effectiveness, told.effectiveness):
            return True
        return (env.degraded and abs(env.margin - told.margin) >= BATTERY_TEXT_MARGIN - 1e-9
                and now_us - told.timestamp_us >= BATTERY_TEXT_US)
