"""The remaining envelope: statics against the hand-checked hover solutions, the limits it
derives, and what the navigator does with them (timelines on the kinematic follower)."""
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from flightstack import mav_enums as mav
from flightstack.lib.envelope.envelope import Envelope, EnvelopeConfig
from flightstack.lib.envelope.statics import best_hover
from flightstack.model.m4 import AGILE, NOMINAL
from flightstack.topics import FlightEnvelope, NavigatorStatus

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "navigator"))
from nav_harness import Sim, item_at  # noqa: E402


def fly(sim, items, seconds, until):
    sim.upload(items)
    assert sim.set_mode(4, 4) == mav.RESULT_ACCEPTED
    assert sim.arm() == mav.RESULT_ACCEPTED
    assert sim.run(seconds, until=until)

AGILE_MODEL = replace(NOMINAL, limits=AGILE)


@pytest.mark.parametrize("model, eta, lo, hi", [
    (NOMINAL, [1, 1, 1, 0], 1.04, 1.07),  # one rotor at 30 N: ~5 % margin (other diagonal at ~28.5 N)
    (NOMINAL, [0, 0, 1, 1], 1.005, 1.015),  # two diagonal at 30 N: 29.74 N each, ~0.9 %
    (AGILE_MODEL, [0, 0, 1, 1], 1.65, 1.71),  # the same at 50 N: ample
])
def test_static_hover_thrust_ratio(model, eta, lo, hi):
    h = best_hover(model, eta)
    assert lo <= h.thrust_ratio <= hi
    assert np.all(h.T_N <= np.asarray(eta) * model.limits.thrust_max_N + 1e-6)
    assert h.T_N.sum() >= model.weight_N * 0.99  # the hover thrusts hold the weight


def test_two_adjacent_rotors_leave_no_static_hover():
    assert best_hover(AGILE_MODEL, [0, 1, 0, 1]).thrust_ratio == 0.0


def test_envelope_follows_the_detector_verdict_not_its_wander():
    env = Envelope(NOMINAL, EnvelopeConfig())
    first = env.step(0, np.array([0.97, 1.0, 0.99, 0.96]), failed_mask=0)
    assert first is not None and not first.degraded and first.thrust_ratio > 2.0
    assert env.step(4000, np.array([0.95, 1.0, 0.98, 0.97]), failed_mask=0) is None  # unflagged: whole
    lost = env.step(8000, np.array([1.0, 1.0, 1.0, 0.02]), failed_mask=0b1000)
    assert lost.degraded and lost.effectiveness[3] == 0.0
    assert lost.climb_max_m_s == 0.0  # 5 % margin: below M4_ENV_MRG_CLB
    assert 0.0 < lost.tilt_max_rad < math.radians(15) and 0.5 < lost.speed_max_m_s < 5.0


def test_key_quantises_flagged_rotors_only_as_the_array_definition_does():
    # The per-tick key in plain floats must equal the numpy definition it replaced: NaN as 0,
    # clipped to [0, 1], below eta_min gone, half quanta rounded to even, unflagged whole.
    env = Envelope(NOMINAL, EnvelopeConfig())
    c = env.config

    def by_arrays(eta, mask):
        e = np.clip(np.nan_to_num(np.asarray(eta, dtype=float), nan=0.0), 0.0, 1.0)
        e = np.where(e < c.eta_min, 0.0, np.minimum(np.round(e / c.quantum) * c.quantum, 1.0))
        return tuple(float(x) for x in np.where((mask >> np.arange(e.size)) & 1 == 1, e, 1.0))

    rng = np.random.default_rng(2)
    odd = [np.nan, np.inf, -np.inf, 0.149999, 0.15, 0.025, 0.125, 0.975, 1.3, -0.2]
    for k in range(3000):
        eta = rng.uniform(-0.3, 1.4, 4)
        eta[k % 4] = odd[k % len(odd)] if k % 2 else (int(rng.integers(0, 21)) + 0.5) * c.quantum
        mask = int(rng.integers(16))
        assert env.key(eta, mask) == by_arrays(eta, mask)
    assert env.key(np.array([0.2, 0.3, 0.4, 0.5]), 0) == (1.0, 1.0, 1.0, 1.0)


def _cruising_at_8(goal_m):
    """A mission flown north at MPC_XY_CRUISE 8 m/s, returned once it cruises above 7.5 m/s."""
    sim = Sim({"MPC_XY_CRUISE": 8.0})
    items = (item_at(0, 0, 0, 5, mav.NAV_TAKEOFF), item_at(1, goal_m, 0, 5))
    fly(sim, items, 60, until=lambda s: np.linalg.norm(s.vehicle.v[:2]) > 7.5)
    return sim


def _degraded(now_us, climb, speed=3.0, thrust_max=30.0):
    return FlightEnvelope(now_us, thrust_ratio=1.05, climb_max_m_s=climb, speed_max_m_s=speed,
                          acc_hor_max_m_s2=1.5, tilt_max_rad=0.2, effectiveness=np.array([1.0, 1.0, 1.0, 0.0]),
                          thrust_max_N=thrust_max)


def test_a_sagging_battery_tightens_the_caps_with_no_new_loss():
    sim = _cruising_at_8(goal_m=200)
    sim.bus.publish(_degraded(sim.now_us, climb=0.5, speed=4.0))
    sim.run(6)
    assert 3.5 < np.linalg.norm(sim.vehicle.v[:2]) <= 4.05
    # The same verdict (rotor 4 lost); the pack now gives less: the envelope is smaller.
    sim.bus.publish(_degraded(sim.now_us, climb=0.0, speed=2.0, thrust_max=29.1))
    sim.run(6)
    assert np.linalg.norm(sim.vehicle.v[:2]) <= 2.05


def test_rtl_without_climb_margin_returns_at_the_current_altitude():
    sim = Sim({"RTL_RETURN_ALT": 15.0, "RTL_DESCEND_ALT": 4.0, "RTL_CONE_ANG": 0.0})
    items = (item_at(0, 0, 0, 5, mav.NAV_TAKEOFF), item_at(1, 20, 0, 5))
    fly(sim, items, 60, until=lambda s: 1 in s.reached)
    sim.bus.publish(_degraded(sim.now_us, climb=0.0))
    sim.run(0.5)
    assert sim.command(mav.NAV_RETURN_TO_LAUNCH) == mav.RESULT_ACCEPTED
    n0 = len(sim.track)
    assert sim.run(120, until=lambda s: not s.armed)
    track = np.array(sim.track[n0:])
    assert -track[:, 2].max() <= 5.3  # never climbed toward RTL_RETURN_ALT
    assert np.linalg.norm(sim.vehicle.p[:2]) < 0.5  # still home


def test_a_loss_in_cruise_slows_the_mission_to_the_envelope():
    sim = _cruising_at_8(goal_m=120)
    sim.bus.publish(_degraded(sim.now_us, climb=0.0, speed=3.0))
    sim.run(8)
    assert np.linalg.norm(sim.vehicle.v[:2]) <= 3.05  # slowed to what is flyable, still going
    assert sim.vehicle.v[0] > 2.5
    assert sim.bus.latest(NavigatorStatus) is not None


def test_a_descent_after_a_loss_brakes_within_the_thrust_margin():
    """A descent ends in an upward acceleration: with 5 % margin (0.25 m/s^2 of it, floored at
    0.3) the stop at the bottom is as gentle as that, where the healthy vehicle brakes at
    MPC_ACC_DOWN_MAX's pace."""
    braking = {}
    for degraded in (False, True):
        sim = Sim({"MPC_Z_V_AUTO_DN": 1.5})
        items = (item_at(0, 0, 0, 15, mav.NAV_TAKEOFF), item_at(1, 0, 0, 15), item_at(2, 0, 0, 2))
        fly(sim, items, 60, until=lambda s: 1 in s.reached)
        if degraded:
            sim.bus.publish(_degraded(sim.now_us, climb=0.0))
        vz = []
        sim.run(60, until=lambda s, vz=vz: vz.append(s.vehicle.v[2]) or 2 in s.reached)
        vz = np.array(vz)
        assert vz.max() > 1.4  # it really descended at the configured 1.5 m/s
        dvz = np.diff(vz) / 0.01
        braking[degraded] = float(-dvz[np.argmax(vz):].min())
    assert braking[True] <= 0.3 + 0.05, braking
    assert braking[False] > 0.9, braking
