"""Real pybullet physics of the M4 plant, each test checking a number against the model."""
import numpy as np
import pytest

from flightstack.model.m4 import LEG_FORE, LEG_SIDE, NOMINAL, SPIN
from sitl.plant import SIDE_PAIRS, Plant
from sitl.urdf import leg_radius_m

H = NOMINAL.hover_thrust_N
M = NOMINAL


def total_inertia_B(model=M) -> np.ndarray:
    """Diagonal inertia about the hip-plane centre (= COM at phi = psi = 0), body axes."""
    inertia = np.diag(model.body_inertia_kgm2).copy()
    L, rl = model.leg_length_m, leg_radius_m(model)
    ml, mr = model.leg_link_mass_kg, model.rotor_mass_kg
    R, h = model.rotor_radius_m, model.rotor_thickness_m
    rod = np.array([ml * rl * rl / 2, ml * (3 * rl * rl + L * L) / 12, ml * (3 * rl * rl + L * L) / 12])
    disc = np.array([mr * (3 * R * R + h * h) / 12, mr * (3 * R * R + h * h) / 12, mr * R * R / 2])
    for i in range(4):
        hx, hy = LEG_FORE[i] * model.hip_x_m, LEG_SIDE[i] * model.hip_y_m
        for m, own, x in ((ml, rod, hx + LEG_FORE[i] * L / 2), (mr, disc, hx + LEG_FORE[i] * L)):
            inertia += own + m * np.array([hy * hy, x * x, x * x + hy * hy])
    return inertia


@pytest.fixture
def plant():
    pl = Plant()
    yield pl
    pl.close()


def hover(pl, T=(H, H, H, H), **kw):
    pl.reset(p_N=(0, 0, -50), on_ground=False, T_N=T, **kw)
    pl.set_motor_thrusts(np.array(T))


def test_hover_trim_holds_altitude(plant):
    hover(plant)
    worst = 0.0
    for _ in range(1000):
        plant.step()
        worst = max(worst, abs(plant.truth().a_N[2]))
    t = plant.truth()
    assert worst < 0.05
    assert abs(t.p_N[2] + 50) < 0.01 and abs(t.v_N[2]) < 0.01
    assert plant.time_us == 1_000_000


def test_free_fall_accelerates_at_g(plant):
    plant.reset(p_N=(0, 0, -50), on_ground=False)
    for _ in range(100):
        plant.step()
    assert plant.truth().a_N[2] == pytest.approx(M.g, rel=1e-6)


def test_yaw_torque_from_unequal_thrust():
    dT = 2.0
    T = (H + dT, H + dT, H - dT, H - dT)  # rotors 1, 2 turn CCW: body yaws right (+z FRD)
    pl = Plant()
    try:
        hover(pl, T)
        for _ in range(50):
            pl.step()
        w = pl.truth().w_B
    finally:
        pl.close()
    torque = -sum(SPIN[i] * M.k_moment * T[i] for i in range(4))  # n_z = -1
    izz, t = total_inertia_B()[2], 0.050
    # I wdot = torque - gamma w  =>  w(t) = torque / gamma * (1 - exp(-gamma t / I))
    expected = torque / M.gamma_damping * (1 - np.exp(-M.gamma_damping * t / izz))
    assert w[2] == pytest.approx(expected, rel=0.005)
    assert w[2] / t == pytest.approx(torque / izz, rel=0.03)  # ~ k T / Izz_total
    assert np.abs(w[:2]).max() < 1e-3 * abs(w[2])


@pytest.mark.parametrize("axis", [0, 2])
def test_body_rate_decays_with_inertia_over_gamma(plant, axis):
    w = np.zeros(3)
    w[axis] = 1.0
    hover(plant, w_B=w)
    for _ in range(500):
        plant.step()
    tau = total_inertia_B()[axis] / M.gamma_damping
    assert plant.truth().w_B[axis] == pytest.approx(np.exp(-0.5 / tau), rel=0.01)


def test_loss_of_effectiveness_cuts_rotor_force(plant):
    hover(plant)
    for _ in range(5):
        plant.step()
    plant.set_effectiveness([0.67, 1, 1, 1])
    a = []
    for _ in range(5):
        plant.step()
        a.append(plant.truth().a_N[2])
    force_lost = M.mass_kg * np.mean(a)  # thrust acts up: a lost newton accelerates down
    assert force_lost / H == pytest.approx(0.33, abs=0.01)
    assert plant.truth().T[0] == pytest.approx(0.67 * H, rel=1e-6)
    np.testing.assert_allclose(plant.truth().effectiveness, [0.67, 1, 1, 1])


def test_motor_lag_time_constant_and_saturation(plant):
    hover(plant, T=(0, 0, 0, 0))
    plant.set_motor_thrusts([100.0, 10.0, np.nan, -5.0])
    steps = int(round(M.motor_time_constant_s / plant.dt_s))
    for _ in range(steps):
        plant.step()
    T = plant.truth().T
    assert T[0] == pytest.approx(M.limits.thrust_max_N * (1 - np.exp(-1)), rel=1e-3)
    assert T[1] == pytest.approx(10.0 * (1 - np.exp(-1)), rel=1e-3)
    assert T[2] == 0.0 and T[3] == 0.0


@pytest.mark.parametrize("articulation", ["full", "sagittal"])
def test_joint_angles_stay_in_range_under_random_max_accelerations(articulation):
    rng = np.random.default_rng(3)
    pl = Plant(articulation=articulation)
    try:
        hover(pl)
        lo, hi, pair = np.inf, -np.inf, 0.0
        amax = M.limits.joint_acc_max_rad_s2
        for k in range(2000):
            if k % 20 == 0:
                pl.set_joint_accelerations(rng.choice([-amax, amax], 4), rng.choice([-amax, amax], 4))
            pl.step()
            t = pl.truth()
            ang = np.r_[t.phi, t.psi]
            lo, hi = min(lo, ang.min()), max(hi, ang.max())
            pair = max(pair, max(t.phi[f] + t.phi[r] for f, r in SIDE_PAIRS))
        assert lo > M.limits.joint_min_rad - 1e-4
        assert hi < M.limits.joint_max_rad + 1e-4
        assert hi > M.limits.joint_max_rad - 1e-3  # the test did reach the stops
        if articulation == "sagittal":
            assert pair < M.limits.sagittal_pair_max_rad + 1e-4
            assert np.all(t.psi == 0)
    finally:
        pl.close()


def test_joints_follow_commanded_acceleration(plant):
    hover(plant)
    plant.set_joint_accelerations(np.full(4, 10.0), np.full(4, 5.0))
    for _ in range(300):
        plant.step()
    t = plant.truth()
    np.testing.assert_allclose(t.phi, 0.5 * 10 * 0.3 ** 2, rtol=0.01)
    np.testing.assert_allclose(t.psi, 0.5 * 5 * 0.3 ** 2, rtol=0.01)
    np.testing.assert_allclose(t.phi_rate, 10 * 0.3, rtol=0.01)


def test_rests_on_ground_and_reports_contact(plant):
    plant.reset(p_N=(3, 4, -10), phi=np.full(4, np.pi / 2), on_ground=True)
    z0 = plant.truth().p_N[2]
    for _ in range(300):
        plant.step()
    t = plant.truth()
    assert t.in_contact
    assert abs(t.p_N[2] - z0) < 2e-3 and np.linalg.norm(t.v_N) < 1e-3
    # Legs straight down: hip plane stands leg length + wheel radius above the ground.
    assert -t.p_N[2] == pytest.approx(M.leg_length_m + M.rotor_radius_m, abs=2e-3)
    np.testing.assert_allclose(t.p_N[:2], [3, 4], atol=1e-3)


def test_drag_and_wind_push_along_the_wind():
    pl = Plant(drag_coeff=0.5, wind_N=np.array([5.0, 0, 0]))
    try:
        hover(pl)
        pl.step()
        a = pl.truth().a_N
        assert a[0] == pytest.approx(0.5 * 25 / M.mass_kg, rel=0.02)
        pl.set_wind([0, 0, 0])
        hover(pl)
        pl.step()
        assert abs(pl.truth().a_N[0]) < 1e-6
    finally:
        pl.close()


def _run(seed):
    rng = np.random.default_rng(seed)
    pl = Plant()
    try:
        pl.reset(on_ground=True)
        out = []
        for k in range(600):
            if k % 10 == 0:
                pl.set_motor_thrusts(rng.uniform(10, 20, 4))
                pl.set_joint_accelerations(rng.uniform(-30, 30, 4), rng.uniform(-30, 30, 4))
            pl.step()
            t = pl.truth()
            out.append(np.r_[t.p_N, t.v_N, t.q_NB, t.w_B, t.phi, t.psi, t.T])
        return np.array(out)
    finally:
        pl.close()


def test_same_inputs_bit_identical_runs():
    a, b = _run(5), _run(5)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, _run(6))


def test_two_plants_coexist_independently():
    a, b = Plant(), Plant()
    try:
        hover(a)
        b.reset(p_N=(0, 0, -50), on_ground=False)
        for _ in range(100):
            a.step()
            b.step()
        assert abs(a.truth().v_N[2]) < 1e-3
        assert b.truth().v_N[2] == pytest.approx(M.g * 0.1, rel=1e-3)
    finally:
        a.close()
        b.close()
