"""Effectiveness matrix B(phi, psi) and the posture-dependent mass properties."""
import math

import numpy as np
import pytest

from flightstack.lib.allocation.effectiveness import effectiveness_about, shift_moments, skew
from flightstack.lib.allocation.mass_properties import mass_properties
from flightstack.model.m4 import NOMINAL, effectiveness_matrix

MD = NOMINAL
X = MD.hip_x_m + MD.leg_length_m  # 0.35 m: rotor x offset at phi = 0
Y = MD.hip_y_m  # 0.15 m
K = MD.k_moment


def test_nominal_posture_is_a_quad_x():
    # Hand-built quad X (PX4 order, FRD): thrust T up (-z) at (x, y) gives roll -y T, pitch +x T;
    # rotors 1, 2 spin counter-clockwise seen from above, so their reaction yaws the body
    # clockwise (+z FRD): +k T; rotors 3, 4 the opposite.
    quad_x = np.array([
        #   1      2      3      4
        [-Y, +Y, +Y, -Y],  # roll
        [+X, -X, +X, -X],  # pitch
        [+K, +K, -K, -K],  # yaw
        [0, 0, 0, 0],
        [0, 0, 0, 0],
        [-1, -1, -1, -1],  # force z (up is -z)
    ])
    B = effectiveness_matrix(MD, np.zeros(4), np.zeros(4))
    np.testing.assert_allclose(B, quad_x, atol=1e-12)
    assert np.linalg.matrix_rank(B) == 4


def _rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


@pytest.mark.parametrize("rotor", [0, 1, 2, 3])
def test_sagittal_tilt_rotates_one_column(rotor):
    a = math.radians(30)
    phi = np.zeros(4)
    phi[rotor] = a
    B0 = effectiveness_matrix(MD, np.zeros(4), np.zeros(4))
    B = effectiveness_matrix(MD, phi, np.zeros(4))
    others = [i for i in range(4) if i != rotor]
    np.testing.assert_allclose(B[:, others], B0[:, others], atol=1e-12)
    fore = 1 if rotor in (0, 2) else -1
    # The leg swings down about the hip's y axis: front legs rotate by -a about +y (x toward
    # +z), rear legs by +a; the thrust axis turns with the leg (front tilts forward).
    R = _rot_y(-fore * a)
    n = R @ np.array([0, 0, -1.0])
    assert n[0] * fore > 0.49  # tilted 30 deg toward its own end of the body
    hip = MD.hip_position_B(rotor)
    r = hip + R @ np.array([fore * MD.leg_length_m, 0, 0])
    spin = (-1, -1, 1, 1)[rotor]
    expected = np.concatenate([np.cross(r, n) + spin * K * n, n])
    np.testing.assert_allclose(B[:, rotor], expected, atol=1e-12)
    np.testing.assert_allclose(B[3:, rotor], R @ B0[3:, rotor], atol=1e-12)


@pytest.mark.parametrize("rotor", [0, 1, 2, 3])
def test_frontal_tilt_turns_thrust_inward(rotor):
    a = math.radians(20)
    psi = np.zeros(4)
    psi[rotor] = a
    B0 = effectiveness_matrix(MD, np.zeros(4), np.zeros(4))
    B = effectiveness_matrix(MD, np.zeros(4), psi)
    side = (1, -1, -1, 1)[rotor]
    # Rotation about the leg's long axis (body x at phi = 0) toward the centre line.
    R = _rot_x(-side * a)
    np.testing.assert_allclose(B[3:, rotor], R @ B0[3:, rotor], atol=1e-12)
    assert B[4, rotor] * side < 0  # lateral force points inward
    others = [i for i in range(4) if i != rotor]
    np.testing.assert_allclose(B[:, others], B0[:, others], atol=1e-12)


def test_moments_about_the_centre_of_mass():
    rng = np.random.default_rng(3)
    phi, psi = rng.uniform(0, 1.2, 4), rng.uniform(0, 1.0, 4)
    c = mass_properties(MD, phi, psi).com_B
    assert np.linalg.norm(c) > 1e-3  # the legs moved the centre of mass
    B_O = effectiveness_matrix(MD, phi, psi)
    B_c = effectiveness_about(MD, phi, psi, c)
    T = rng.uniform(0, 30, 4)
    F = B_O[3:] @ T
    np.testing.assert_allclose(B_c[3:] @ T, F)
    np.testing.assert_allclose(B_c[:3] @ T, B_O[:3] @ T - np.cross(c, F), atol=1e-12)
    np.testing.assert_allclose(shift_moments(B_O, np.zeros(3)), B_O)
    np.testing.assert_allclose(skew(c) @ F, np.cross(c, F))


def test_mass_properties_match_the_pybullet_plant():
    """Centre of mass, mass and composite inertia vs the real plant's links at a posture."""
    from sitl.plant import Plant

    phi = np.array([0.3, 0.9, 0.1, 0.6])
    psi = np.array([0.2, 0.0, 0.7, 0.4])
    mp = mass_properties(MD, phi, psi)
    with Plant(MD, "full") as plant:
        plant.reset(p_N=(0, 0, -3), phi=phi, psi=psi, on_ground=False)
        p = plant.client
        rob = plant.robot
        pos, q = p.getBasePositionAndOrientation(rob)
        R_WB = np.array(p.getMatrixFromQuaternion(q)).reshape(3, 3)  # base (FLU) -> world (z up)
        flu_to_frd = np.diag([1.0, -1.0, -1.0])
        masses, coms, inertias = [], [], []
        for link in [-1] + list(range(p.getNumJoints(rob))):
            info = p.getDynamicsInfo(rob, link)
            m, I_diag = info[0], np.array(info[2])
            if link == -1:
                x, qq = pos, q
            else:
                st = p.getLinkState(rob, link, computeForwardKinematics=1)
                x, qq = st[0], st[1]
            R_l = np.array(p.getMatrixFromQuaternion(qq)).reshape(3, 3)
            # Inertia frame orientation: URDF inertial rpy = 0, so the link frame (pybullet
            # reports the inertial frame, which shares the link's axes here).
            I_W = R_l @ np.diag(I_diag) @ R_l.T
            masses.append(m)
            coms.append(flu_to_frd @ (R_WB.T @ (np.array(x) - np.array(pos))))
            inertias.append(flu_to_frd @ R_WB.T @ I_W @ R_WB @ flu_to_frd)
        masses, coms = np.array(masses), np.array(coms)
        M = masses.sum()
        c = (masses[:, None] * coms).sum(axis=0) / M
        I_c = sum(I + m * ((r - c) @ (r - c) * np.eye(3) - np.outer(r - c, r - c))
                  for m, r, I in zip(masses, coms, inertias))
    assert M == pytest.approx(mp.mass_kg, abs=1e-9)
    np.testing.assert_allclose(mp.com_B, c, atol=1e-6)
    np.testing.assert_allclose(mp.inertia_com_B, I_c, atol=1e-6)
