"""The two NMPC profiles are parameter sets of one controller: agile (50 N, tracking weights,
reference staged along the horizon) tracks a 5 m/s ramp tighter than fault-tolerant (30 N,
roll/pitch favoured), which translates mostly by thrust vectoring instead of tilting."""
import numpy as np
import pytest

from sitl.nmpc_rig import closed_loop
from flightstack.lib.nmpc import config as nmpc_config
from flightstack.lib.nmpc.controller import NmpcController, sample_reference
from flightstack.model.m4 import AGILE, NOMINAL
from flightstack.topics import ReferenceTrajectory

# hover, then 10 m north at 5 m/s (t = 1..3 s), then hold
RAMP = ReferenceTrajectory(
    0, np.array([0, 1_000_000, 3_000_000, 3_001_000, 10_000_000]),
    np.array([[0, 0, -5.0], [0, 0, -5.0], [10, 0, -5.0], [10, 0, -5.0], [10, 0, -5.0]]),
    np.array([[0, 0, 0.0], [5, 0, 0], [5, 0, 0], [0, 0, 0], [0, 0, 0]]), np.zeros(5))


def test_profiles_are_parameter_sets():
    ft, ag = nmpc_config.fault_tolerant("full"), nmpc_config.agile("full")
    assert (ft.limits.thrust_max_N, ag.limits.thrust_max_N) == (30.0, 50.0)
    assert ag.weights.roll_pitch < ft.weights.roll_pitch and ag.weights.pos_xy > ft.weights.pos_xy
    sag = nmpc_config.fault_tolerant("sagittal")
    assert sag.weights.yaw == 0.0 and sag.weights.rate_yaw == 0.0


@pytest.fixture(scope="module")
def ramp_flights():
    md = NOMINAL.with_limits(AGILE)  # the plant's rotors may deliver 50 N
    out = {}
    for prof in ("agile", "fault_tolerant"):
        cfg = nmpc_config.make(prof, "full")
        c = NmpcController(md, cfg)
        # agile: the raw ramp collocated from the current state every tick, as the navigator
        # hands it over in the agile configuration (M4_TRAJ_COLLOC, 1 s blend)
        fl = closed_loop(c, "full", rotor=None, duration_s=5.0, model=md, reference=RAMP,
                         collocate_s=1.0 if prof == "agile" else None)
        a = fl.arrays()
        ref = sample_reference(RAMP, a["t_s"] * 1e6).p_N
        err = np.linalg.norm(a["p_N"] - ref, axis=1)
        tilt = np.degrees(np.abs(a["euler"][:, :2]).max())
        out[prof] = (err, tilt, fl, c.cfg)
    return out


def test_agile_tracks_tighter_and_tilts_more(ramp_flights):
    err_a, tilt_a, fl_a, cfg_a = ramp_flights["agile"]
    err_f, tilt_f, _, _ = ramp_flights["fault_tolerant"]
    assert err_a.max() < 0.75 and err_a.max() < 0.7 * err_f.max()
    assert err_a[-1] < 0.05 and err_f[-1] < 0.05  # both settle on the goal
    assert tilt_a > tilt_f and tilt_f < 10.0
    for p in fl_a.plans:
        assert np.all(p.T >= 0) and np.all(p.T <= cfg_a.limits.thrust_max_N)
        assert np.all(np.abs(p.phi_acc) <= 50.0) and np.all(np.abs(p.psi_acc) <= 50.0)


def test_a_tightened_tilt_bound_holds_the_agile_plan_and_is_undone(ramp_flights):
    """The bound the module applies once a rotor is flagged: the agile ramp, which tilts past
    10 deg on its own, flies inside it; None gives the profile's own bound back."""
    _, tilt_free, _, _ = ramp_flights["agile"]
    md = NOMINAL.with_limits(AGILE)
    c = NmpcController(md, nmpc_config.make("agile", "full"))
    own = c.tilt_max_rad
    c.set_tilt_max(np.radians(5.0))
    fl = closed_loop(c, "full", rotor=None, duration_s=5.0, model=md, reference=RAMP, collocate_s=1.0)
    a = fl.arrays()
    tilt = np.degrees(np.abs(a["euler"][:, :2]).max())
    assert tilt_free > 10.0 and tilt < 6.0  # soft: a little past the bound at most
    planned = max(np.degrees(np.abs(p.euler[:, :2]).max()) for p in fl.plans)
    assert planned < 5.5
    c.set_tilt_max(np.radians(200.0))  # never past the profile's own
    assert c.tilt_max_rad == own
    c.set_tilt_max(None)
    assert c.tilt_max_rad == own and c.solver.qp.uc[0, 0] == pytest.approx(own)
