"""The envelope from the battery: the reachable thrust follows the measured pack voltage as the
plant applies it (T_max (V / V_charged)^2), on the topic and in the STATUSTEXT."""
import numpy as np
import pytest

from flightstack.bus import Bus
from flightstack.lib.envelope.envelope import Envelope, EnvelopeConfig, battery_scale
from flightstack.model.m4 import AERO, NOMINAL
from flightstack.modules.envelope.module import EnvelopeModule
from flightstack.params import ParamStore
from flightstack.topics import BatteryStatus, FailureDetectorStatus, FlightEnvelope, StatusText
from sitl.battery import Battery

H = NOMINAL.hover_thrust_N
LOST4 = np.array([1.0, 1.0, 1.0, 0.0])


def _pack(T, remaining=1.0) -> BatteryStatus:
    """What the SITL battery reports while the rotors deliver T (real battery model)."""
    bat = Battery(initial_remaining=remaining)
    return bat.step(0, 0.0, np.asarray(T, dtype=float))


def test_a_full_pack_at_hover_gives_the_rated_thrust_and_the_plant_agrees():
    # BAT_V_CHARGED is the full cell under the hover load, where the plant's limit is rated.
    assert battery_scale(_pack([H] * 4), EnvelopeConfig()) == pytest.approx(1.0, abs=0.01)
    assert battery_scale(None, EnvelopeConfig()) == 1.0
    bad = BatteryStatus(0, voltage_v=float("nan"), current_a=0.0, remaining=1.0)
    assert battery_scale(bad, EnvelopeConfig()) == 1.0


def test_sag_and_drain_scale_the_reachable_thrust_as_the_plant_applies_it():
    cfg = EnvelopeConfig()
    env = Envelope(NOMINAL, cfg)
    full = env.step(0, LOST4, 0b1000, _pack([H] * 4))
    # After the loss the other diagonal carries ~29 N each: the pack sags under that load.
    loaded = _pack([29.4, 29.4, 3.5, 0.0])
    sagged = env.step(10_000, LOST4, 0b1000, loaded)
    s = (loaded.voltage_v / (loaded.cell_count * cfg.v_charged_cell)) ** AERO.battery_thrust_exponent
    assert sagged is not None and sagged.thrust_max_N == pytest.approx(30.0 * s, abs=0.3)
    assert sagged.thrust_ratio == pytest.approx(full.thrust_ratio * sagged.thrust_max_N / full.thrust_max_N)
    assert 1.0 < sagged.thrust_ratio < full.thrust_ratio - 0.02  # most of the 5 % margin gone
    assert sagged.tilt_max_rad < full.tilt_max_rad
    # A drained pack at the same load: less again; the same reading again: no new publication.
    low = env.step(20_000, LOST4, 0b1000, _pack([29.4, 29.4, 3.5, 0.0], remaining=0.3))
    assert low is not None and low.thrust_max_N < sagged.thrust_max_N - 1.0
    assert env.step(30_000, LOST4, 0b1000, _pack([29.4, 29.4, 3.5, 0.0], remaining=0.3)) is None


def test_topic_and_statustext_carry_the_battery_limited_envelope():
    bus = Bus()
    mod = EnvelopeModule(bus, ParamStore.default(), NOMINAL)
    envs, texts = bus.subscribe(FlightEnvelope, maxlen=100), bus.subscribe(StatusText, maxlen=100)
    bus.publish(BatteryStatus(0, **_fields(_pack([H] * 4))))
    bus.publish(FailureDetectorStatus(0, np.ones(4), 0, False, False))
    mod.update(0)
    bus.publish(FailureDetectorStatus(20_000, LOST4, 0b1000, False, False))
    bus.publish(BatteryStatus(20_000, **_fields(_pack([29.4, 29.4, 3.5, 0.0]))))
    mod.update(20_000)
    out = list(envs.drain())
    assert out[0].thrust_max_N == pytest.approx(30.0, abs=0.3) and not out[0].degraded
    assert out[-1].degraded and out[-1].thrust_max_N < 29.5
    said = [t.text for t in texts.drain()]
    assert len(said) == 1 and f"rotor max {out[-1].thrust_max_N:.1f} N" in said[0], said
    # The pack drains under the load: the topic follows at once, the text at most every 3 s.
    for k, rem in enumerate((0.6, 0.4, 0.2)):
        t = 500_000 * (k + 1)
        bus.publish(BatteryStatus(t, **_fields(_pack([29.4, 29.4, 3.5, 0.0], remaining=rem))))
        mod.update(t)
    after = list(envs.drain())
    assert after and after[-1].thrust_max_N < out[-1].thrust_max_N - 1.0
    assert list(texts.drain()) == []
    bus.publish(BatteryStatus(3_100_000, **_fields(_pack([29.4, 29.4, 3.5, 0.0], remaining=0.1))))
    mod.update(3_100_000)
    said = [t.text for t in texts.drain()]
    assert len(said) == 1 and "rotor max" in said[0], said


def _fields(b: BatteryStatus) -> dict:
    return {"voltage_v": b.voltage_v, "current_a": b.current_a, "remaining": b.remaining,
            "cell_count": b.cell_count}
