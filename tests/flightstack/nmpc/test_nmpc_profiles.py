"""The two NMPC profiles are parameter sets of one controller: agile (50 N, tracking weights,
reference staged along the horizon) tracks a 5 m/s ramp tighter than fault-tolerant (30 N,
roll/pitch favoured), which translates mostly by thrust vectoring instead of tilting."""
import numpy as np
import pytest

from sitl.nmpc_rig import closed_loop
from flightstack.lib.nmpc import config as nmpc_config
from flightstack.lib.nmpc.controller import NmpcController, sample_reference
from flightstack.lib.nmpc.ocp import HorizonReference, Ocp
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
    assert not ag.stage_reference and not ft.stage_reference  # the navigator collocates agile references
    sag = nmpc_config.fault_tolerant("sagittal")
    assert sag.weights.yaw == 0.0 and sag.weights.rate_yaw == 0.0
    # staged reference: starts at the current state, ends on the reference, smooth between
    ocp = Ocp(NOMINAL, ag.with_(stage_reference=True))
    x0 = np.zeros(ocp.nx)
    x0[ocp.L.v] = [2.0, 0.0, 0.0]
    href = HorizonReference.hold([3.0, 0.0, 0.0], 0.0, ocp.N + 1)
    X, _, _ = ocp.reference(x0, href, ocp.input_bounds()[1])
    assert np.allclose(X[0, ocp.L.p], 0.0) and np.allclose(X[-1, ocp.L.p], [3, 0, 0])
    assert np.allclose(X[0, ocp.L.v], [2, 0, 0]) and np.allclose(X[-1, ocp.L.v], 0.0)
    assert np.all(np.diff(X[:, 0]) >= -1e-12)


@pytest.fixture(scope="module")
def ramp_flights():
    md = NOMINAL.with_limits(AGILE)  # the plant's rotors may deliver 50 N
    out = {}
    for prof in ("agile", "fault_tolerant"):
        cfg = nmpc_config.make(prof, "full")
        if prof == "agile":  # a raw step, not a navigator-collocated reference: stage it here
            cfg = cfg.with_(stage_reference=True)
        c = NmpcController(md, cfg)
        fl = closed_loop(c, "full", rotor=None, duration_s=5.0, model=md, reference=RAMP)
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
