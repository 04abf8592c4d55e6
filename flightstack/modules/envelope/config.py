"""Parameter store -> the envelope core's EnvelopeConfig."""
from __future__ import annotations

from flightstack.lib.envelope.envelope import EnvelopeConfig, reachable_share
from flightstack.params import ParamStore
from flightstack.topics import BatteryStatus


def envelope_config(p: ParamStore, full_articulation: bool) -> EnvelopeConfig:
    g = lambda n: float(p.get(n))  # noqa: E731
    return EnvelopeConfig(eta_min=g("M4_CA_ETA_MIN"), margin_full=g("M4_ENV_MRG_FULL"),
                          margin_climb_min=g("M4_ENV_MRG_CLB"), v_up=g("MPC_Z_V_AUTO_UP"),
                          tilt_share=g("M4_ENV_TILT_SH"), stop_time_s=g("M4_ENV_STOP_T"),
                          full_articulation=full_articulation, v_charged_cell=g("BAT_V_CHARGED"),
                          battery_thrust=bool(p.get("M4_BAT_THR_EN")))


def battery_share(p: ParamStore, battery: BatteryStatus | None) -> float:
    """Each rotor's reachable share of its rated thrust at the measured pack voltage (1 when
    M4_BAT_THR_EN is off): the one figure the detector, the NMPC and the allocator bound by."""
    if not int(p.get("M4_BAT_THR_EN")):
        return 1.0
    return reachable_share(battery, float(p.get("BAT_V_CHARGED")))
