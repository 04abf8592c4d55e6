"""The remaining flight envelope: from the rotors' estimated effectiveness to the limits the
navigator and every flight task must respect.

The static hover search (`statics.best_hover`) gives the thrust ratio lam: the upward force the
surviving rotors can hold with every torque balanced, per unit weight. What is left over,
lam - 1, is shared out:

- climb: full MPC_Z_V_AUTO_UP above `margin_full`, none below `margin_climb_min` (the RTL then
  returns at the current altitude, as PX4's RTL can), linear between;
- tilt: the thrust ratio bounds the steady tilt at level flight, cos(tilt) >= 1 / lam, and a
  share of it is kept for attitude control;
- horizontal acceleration g tan(tilt) and speed: fast enough only to stop within `stop_time_s`.

The battery: a rotor's maximum thrust follows the pack voltage as the plant applies it,
T_max (V / V_charged)^k (m4.battery_thrust_scale; V the measured pack voltage under
its present load, V_charged the full pack under the hover load, BAT_V_CHARGED per cell). Every
rotor's bound scales by the same s, and the hover balance is linear in the thrusts, so lam
scales by s exactly: no new search, only a new publication when the quantised s changes.

Pure: `Envelope.step(now_us, eta, failed_mask, battery) -> FlightEnvelope | None` (None:
unchanged). The search runs once per change of the quantised estimate, and its results are
cached.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flightstack.lib.envelope.statics import best_hover
from flightstack.model.m4 import M4Model, battery_thrust_scale
from flightstack.topics import BatteryStatus, FlightEnvelope


@dataclass(frozen=True)
class EnvelopeConfig:
    quantum: float = 0.05  # effectiveness resolution of the search
    eta_min: float = 0.15  # below this a rotor counts as gone (the allocator removes it: M4_CA_ETA_MIN)
    margin_full: float = 0.3  # thrust margin at which the full climb speed is allowed
    margin_climb_min: float = 0.1  # below this margin: no climb
    v_up: float = 3.0  # MPC_Z_V_AUTO_UP
    tilt_share: float = 0.6  # share of the steady-flight tilt bound a flight task may ask
    stop_time_s: float = 2.0  # a speed must be stoppable within this at the allowed deceleration
    tilt_search_rad: float = math.radians(10.0)  # body tilt the hover search may use
    full_articulation: bool = True
    v_charged_cell: float = 4.058  # BAT_V_CHARGED: cell voltage at full charge under the hover load
    battery_quantum: float = 0.01  # resolution of the battery thrust scale
    battery_thrust: bool = True  # M4_BAT_THR_EN: off, the rated thrust always


def reachable_share(battery: BatteryStatus | None, v_charged_cell: float) -> float:
    """The share of its rated thrust a rotor can reach at the measured pack voltage, as the
    plant limits it (m4.battery_thrust_scale); 1 without a valid measurement."""
    if battery is None or not (math.isfinite(battery.voltage_v) and battery.voltage_v > 0 and battery.cell_count > 0):
        return 1.0
    return battery_thrust_scale(battery.voltage_v, battery.cell_count * v_charged_cell)


def battery_scale(battery: BatteryStatus | None, config: EnvelopeConfig) -> float:
    """reachable_share to the nearest quantum (the envelope is republished on its change)."""
    if not config.battery_thrust:
        return 1.0
    q = config.battery_quantum
    return round(reachable_share(battery, config.v_charged_cell) / q) * q


class Envelope:
    def __init__(self, model: M4Model, config: EnvelopeConfig = EnvelopeConfig()):
        self.model = model
        self.config = config
        self._cache: dict[tuple, tuple[float, ...]] = {}
        self._key: tuple | None = None

    def configure(self, config: EnvelopeConfig) -> None:
        if (config.tilt_search_rad, config.full_articulation) != (self.config.tilt_search_rad,
                                                                   self.config.full_articulation):
            self._cache.clear()
        self.config = config
        self._key = None

    def key(self, eta: np.ndarray, failed_mask: int) -> tuple:
        """The detector's verdict, quantised: a rotor not flagged failed counts as whole (the
        estimate's flight-to-flight wander must not move the envelope)."""
        # Plain floats, not numpy: this runs every tick and the estimate is four numbers.
        vals = eta.tolist() if isinstance(eta, np.ndarray) else list(eta)
        mask = int(failed_mask)
        if not mask:
            return (1.0,) * len(vals)
        return tuple(self._quantised(float(x)) if (mask >> i) & 1 else 1.0 for i, x in enumerate(vals))

    def _quantised(self, e: float) -> float:
        """One flagged rotor's estimate: NaN as 0, clipped to [0, 1], below eta_min 0, else to
        the nearest quantum (half to even, as numpy rounds)."""
        c = self.config
        e = 0.0 if math.isnan(e) else min(max(e, 0.0), 1.0)
        return 0.0 if e < c.eta_min else min(round(e / c.quantum) * c.quantum, 1.0)

    def thrust_ratio(self, key: tuple) -> float:
        if key not in self._cache:
            h = best_hover(self.model, np.array(key), self.config.tilt_search_rad, self.config.full_articulation)
            self._cache[key] = (h.thrust_ratio,)
        return self._cache[key][0]

    def limits(self, now_us: int, key: tuple, scale: float = 1.0) -> FlightEnvelope:
        c = self.config
        lam = scale * self.thrust_ratio(key)
        margin = lam - 1.0
        share = np.clip((margin - c.margin_climb_min) / max(c.margin_full - c.margin_climb_min, 1e-6), 0.0, 1.0)
        tilt = c.tilt_share * math.acos(min(1.0, 1.0 / lam)) if lam > 1.0 else 0.0
        acc = self.model.g * math.tan(tilt)
        return FlightEnvelope(now_us, thrust_ratio=lam, climb_max_m_s=float(share * c.v_up),
                              speed_max_m_s=acc * c.stop_time_s, acc_hor_max_m_s2=acc, tilt_max_rad=tilt,
                              effectiveness=np.array(key), thrust_max_N=scale * self.model.limits.thrust_max_N)

    def step(self, now_us: int, eta: np.ndarray, failed_mask: int,
             battery: BatteryStatus | None = None) -> FlightEnvelope | None:
        """The envelope when the quantised verdict or battery scale changed since the last call,
        else None."""
        k = self.key(eta, failed_mask)
        s = battery_scale(battery, self.config)
        if (k, s) == self._key:
            return None
        self._key = (k, s)
        return self.limits(now_us, k, s)
