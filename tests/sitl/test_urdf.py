"""The generated URDF reproduces the model's kinematics and masses exactly."""
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from flightstack.lib.rotation import euler_to_quat, quat_to_dcm
from flightstack.model.m4 import AGILE, NOMINAL, rotor_geometry_np
from sitl.plant import Plant
from sitl.urdf import urdf_text, write_urdf


@pytest.mark.parametrize("articulation", ["full", "sagittal"])
def test_rotor_link_poses_equal_rotor_geometry(articulation):
    rng = np.random.default_rng(7)
    plant = Plant(articulation=articulation)
    try:
        worst = 0.0
        for _ in range(20):
            phi = rng.uniform(0, np.pi / 2, 4)
            psi = rng.uniform(0, np.pi / 2, 4) if articulation == "full" else np.zeros(4)
            if articulation == "sagittal":
                phi = rng.uniform(0, NOMINAL.limits.sagittal_pair_max_rad / 2, 4)
            q = euler_to_quat(*rng.uniform(-1.5, 1.5, 3))
            p_N = rng.uniform(-20, 20, 3)
            plant.reset(p_N=p_N, q_NB=q, phi=phi, psi=psi, on_ground=False)
            r_N, n_N = plant.rotor_poses_N()
            r_B, n_B = rotor_geometry_np(NOMINAL, phi, psi)
            R = quat_to_dcm(q)
            worst = max(worst, np.abs(r_N - (p_N + r_B @ R.T)).max(), np.abs(n_N - n_B @ R.T).max())
            truth = plant.truth()
            np.testing.assert_allclose(truth.p_N, p_N, atol=1e-12)
            np.testing.assert_allclose(truth.phi, phi, atol=1e-12)
            np.testing.assert_allclose(truth.psi, psi, atol=1e-12)
            assert abs(abs(np.dot(truth.q_NB, q)) - 1) < 1e-12
        assert worst < 1e-9
    finally:
        plant.close()


def test_positive_angles_move_rotor_down_and_tilt_inward():
    plant = Plant()
    try:
        plant.reset(p_N=(0, 0, -5), phi=np.full(4, 0.3), psi=np.full(4, 0.3), on_ground=False)
        r_N, n_N = plant.rotor_poses_N()
        assert np.all(r_N[:, 2] > -5 + 0.05)  # below the hip plane (z down)
        side = np.array([+1, -1, -1, +1])
        assert np.all(n_N[:, 1] * side < -0.25)  # thrust tilted toward the centre line
    finally:
        plant.close()


def test_urdf_masses_and_limits_come_from_the_model(tmp_path):
    model = NOMINAL.with_limits(AGILE)
    path = write_urdf(model, "full", tmp_path)
    root = ET.parse(path).getroot()
    masses = [float(m.get("value")) for m in root.iter("mass")]
    assert sum(masses) == pytest.approx(model.mass_kg, abs=1e-12)
    revolute = [j for j in root.iter("joint") if j.get("type") == "revolute"]
    assert len(revolute) == 8
    for j in revolute:
        lim = j.find("limit")
        assert float(lim.get("lower")) == model.limits.joint_min_rad
        assert float(lim.get("upper")) == model.limits.joint_max_rad
        assert float(lim.get("effort")) == model.joint_torque_max_Nm
    sag = ET.fromstring(urdf_text(model, "sagittal"))
    assert sum(j.get("type") == "revolute" for j in sag.iter("joint")) == 4


def test_pybullet_total_mass_matches_model():
    plant = Plant()
    try:
        p = plant.client
        total = sum(p.getDynamicsInfo(plant.robot, link)[0]
                    for link in range(-1, p.getNumJoints(plant.robot)))
        assert total == pytest.approx(NOMINAL.mass_kg, abs=1e-9)
    finally:
        plant.close()


def test_unknown_articulation_refused():
    with pytest.raises(ValueError, match="articulation"):
        urdf_text(NOMINAL, "wings")
