"""The M4 model refuses impossible parameters with a message naming the parameter."""
import math

import numpy as np
import pytest

from flightstack.lib.allocation.mass_properties import mass_properties
from flightstack.model.m4 import (AGILE, FAULT_TOLERANT, NOMINAL, Limits, M4Model, ModelError,
                                  effectiveness_matrix, rotor_geometry_np)


@pytest.mark.parametrize("kwargs, name", [
    ({"body_mass_kg": -1.0}, "body_mass_kg"),
    ({"leg_mass_kg": 0.0}, "leg_mass_kg"),
    ({"leg_length_m": float("nan")}, "leg_length_m"),
    ({"gamma_damping": -0.1}, "gamma_damping"),
    ({"body_size_m": (0.3, -0.2, 0.1)}, "body_size_m[1]"),
    ({"leg_link_mass_kg": 0.5}, "leg_link_mass_kg"),
    ({"k_moment": -0.01}, "k_moment"),
    ({"limits": Limits(thrust_max_N=10.0)}, "thrust_max_N"),
    ({"limits": Limits(thrust_max_N=30.0, joint_min_rad=1.0, joint_max_rad=0.5)}, "joint_min_rad"),
    ({"limits": Limits(thrust_max_N=30.0, joint_acc_max_rad_s2=0.0)}, "joint_acc_max_rad_s2"),
])
def test_impossible_parameters_refused_with_name(kwargs, name):
    with pytest.raises(ModelError) as e:
        M4Model(**kwargs)
    assert name in str(e.value)


def test_thrust_limit_below_hover_message_gives_hover_thrust():
    with pytest.raises(ModelError, match=r"14\.715"):
        M4Model(limits=Limits(thrust_max_N=14.0))


def test_thesis_numbers():
    assert NOMINAL.mass_kg == pytest.approx(6.0)
    assert NOMINAL.weight_N == pytest.approx(58.86)
    assert NOMINAL.hover_thrust_N == pytest.approx(14.715)
    assert FAULT_TOLERANT.thrust_max_N == 30.0 and AGILE.thrust_max_N == 50.0
    assert NOMINAL.with_limits(AGILE).limits.thrust_max_N == 50.0


def test_nominal_posture_axes_up_and_com_in_hip_plane():
    r, n = rotor_geometry_np(NOMINAL, np.zeros(4), np.zeros(4))
    np.testing.assert_allclose(n, np.tile([0, 0, -1.0], (4, 1)))
    np.testing.assert_allclose(mass_properties(NOMINAL, np.zeros(4), np.zeros(4)).com_B, 0.0, atol=1e-15)
    B = effectiveness_matrix(NOMINAL, np.zeros(4), np.zeros(4))
    # Equal thrusts: pure upward force, no torque.
    np.testing.assert_allclose(B @ np.full(4, NOMINAL.hover_thrust_N), [0, 0, 0, 0, 0, -NOMINAL.weight_N],
                               atol=1e-12)
    # Unit axes for any posture.
    r, n = rotor_geometry_np(NOMINAL, np.full(4, 0.7), np.full(4, 1.1))
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)
    assert math.isclose(r[0, 2], NOMINAL.leg_length_m * math.sin(0.7))
