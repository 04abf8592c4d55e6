"""The NMPC at 100 Hz on the pybullet plant (true state) riding through complete rotor loss.

Full articulation must stop the yaw spin a fixed-rotor quad cannot (|r| < 0.5 rad/s within
3 s) and lose <= 0.3 m; sagittal-only survives with yaw spinning and roll/pitch < 20 deg.
Every planned and applied input stays inside its limits."""
import numpy as np
import pytest

from sitl.nmpc_rig import closed_loop, errors
from flightstack.lib.nmpc import config as nmpc_config
from flightstack.lib.nmpc.controller import NmpcController
from flightstack.model.m4 import NOMINAL

T_FAULT = 0.5


@pytest.fixture(scope="module")
def full_ctrl():
    return NmpcController(NOMINAL, nmpc_config.fault_tolerant("full"))


@pytest.fixture(scope="module")
def sagittal_ctrl():
    return NmpcController(NOMINAL, nmpc_config.fault_tolerant("sagittal"))


def assert_inputs_within_limits(flight, cfg):
    lim = cfg.limits
    for p in flight.plans:
        for T in (p.T, p.T_plan):
            assert np.all(T >= lim.thrust_min_N - 1e-9) and np.all(T <= lim.thrust_max_N + 1e-9)
        for a in (p.phi_acc, p.psi_acc):
            assert np.all(np.abs(a) <= lim.joint_acc_max_rad_s2 + 1e-9)
        assert np.all(np.isfinite(p.T)) and np.all(np.isfinite(p.phi_acc)) and np.all(np.isfinite(p.psi_acc))
    if cfg.articulation == "sagittal":
        assert all(np.all(p.psi_acc == 0.0) for p in flight.plans)


@pytest.mark.parametrize("rotor", [1, 2, 3, 4])
def test_full_articulation_stops_the_spin_after_rotor_loss(full_ctrl, rotor):
    full_ctrl.reset()
    fl = closed_loop(full_ctrl, "full", rotor=rotor, t_fault_s=T_FAULT, duration_s=T_FAULT + 3.5)
    a = fl.arrays()
    e = errors(fl, T_FAULT)
    late = a["t_s"] >= T_FAULT + 3.0
    assert np.abs(a["w_B"][late, 2]).max() < 0.5  # rad/s: not spinning
    assert e["altitude_loss_m"] <= 0.3
    assert e["max_tilt_deg"] < 20.0
    assert e["max_pos_err_m"] < 0.5
    # the plan asks nothing of rotor `rotor` (told it is gone: bound 0 N)
    last = fl.plans[-1]
    assert last.T[rotor - 1] == 0.0 and np.all(last.T_plan[:, rotor - 1] == 0.0)
    assert sum(p.status == 2 for p in fl.plans) == 0
    assert_inputs_within_limits(fl, full_ctrl.cfg)


@pytest.mark.parametrize("rotor", [1, 2, 3, 4])
def test_sagittal_only_survives_spinning(sagittal_ctrl, rotor):
    sagittal_ctrl.reset()
    fl = closed_loop(sagittal_ctrl, "sagittal", rotor=rotor, t_fault_s=T_FAULT, duration_s=T_FAULT + 3.0)
    a = fl.arrays()
    e = errors(fl, T_FAULT)
    late = a["t_s"] >= T_FAULT + 2.5
    assert np.abs(a["w_B"][late, 2]).min() > 3.0  # yaw is free and spins
    assert e["max_tilt_deg"] < 20.0
    assert e["altitude_loss_m"] <= 0.3
    assert e["max_pos_err_m"] < 0.5
    # wheels never collide: planned sagittal pairs stay under the limit (soft, 0.5 deg slack)
    pair = sagittal_ctrl.cfg.limits.sagittal_pair_max_rad
    for p in fl.plans:
        assert np.all(p.phi_plan[:, 0] + p.phi_plan[:, 3] <= pair + 0.01)
        assert np.all(p.phi_plan[:, 1] + p.phi_plan[:, 2] <= pair + 0.01)
    assert_inputs_within_limits(fl, sagittal_ctrl.cfg)


def test_fault_information_decides_recovery():
    """The thesis' claim measured: told nothing, the RTI NMPC loses the vehicle within ~1 s
    of a complete rotor-4 loss; told the rotor's effectiveness, it recovers (the default)."""
    assert nmpc_config.fault_tolerant("full").fault_info == "effectiveness"
    blind = NmpcController(NOMINAL, nmpc_config.fault_tolerant("full", fault_info="none"))
    fl = closed_loop(blind, "full", rotor=4, t_fault_s=T_FAULT, duration_s=T_FAULT + 1.5,
                     tell_effectiveness=False)
    e = errors(fl, T_FAULT)
    assert e["max_tilt_deg"] > 60.0 or e["altitude_loss_m"] > 1.0


def _stale(eff):
    """Rotor 4 believed at 67 % while it really lost 66 % (0.34): an effectiveness estimate one
    fault step behind, as a failure detector can be (the NMPC plans with it, the commands
    divide by it)."""
    return np.where(eff < 1.0, 0.67, 1.0)


def test_disturbance_observer_absorbs_a_stale_effectiveness_estimate():
    out = {}
    for dob in (False, True):
        c = NmpcController(NOMINAL, nmpc_config.fault_tolerant("full", disturbance_observer=dob))
        fl = closed_loop(c, "full", rotor=4, t_fault_s=T_FAULT, duration_s=T_FAULT + 3.5,
                         lost_fraction=0.66, believed=_stale)
        a = fl.arrays()
        out[dob] = (np.degrees(np.abs(a["euler"][-1, :2]).max()), errors(fl, T_FAULT)["max_pos_err_m"])
    assert out[False][0] > 5.0  # settles tilted on the wrong model
    assert out[True][0] < 1.0 and out[True][1] < 0.1  # integral action levels it
