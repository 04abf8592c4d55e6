"""Plant aerodynamics on the real pybullet plant: drag, turbulence spectrum, ground effect,
battery-limited thrust, and the wind settings the model refuses."""

import numpy as np
import pytest
from scipy.signal import welch

from flightstack.model.m4 import AERO, NOMINAL as M
from sitl.aero import Aerodynamics, DrydenTurbulence, dryden_psd, dryden_scales
from sitl.battery import Battery
from sitl.plant import Plant
from sitl.scenarios import schema
from sitl.scenarios.schema import ScenarioError

H = M.hover_thrust_N


@pytest.fixture
def plant():
    pl = Plant()
    yield pl
    pl.close()


def _accel_x(pl, v_N, T, wind_N=(0.0, 0.0, 0.0)):
    pl.aero = Aerodynamics(M, wind_N=wind_N)
    pl.reset(p_N=(0, 0, -50), on_ground=False, T_N=T, v_N=v_N)
    pl.set_motor_thrusts(np.array(T))
    pl.step()
    return pl.truth().a_N


def test_body_and_rotor_drag_decelerate_as_the_coefficients_say(plant):
    v = 10.0
    body = 0.5 * AERO.air_density_kg_m3 * AERO.body_cda_m2[0] * v * v
    # Rotors stopped: body drag only (a stopped rotor has no H-force).
    assert _accel_x(plant, (v, 0, 0), (0, 0, 0, 0))[0] == pytest.approx(-body / M.mass_kg, rel=0.02)
    # Rotors at hover: plus 4 x the per-rotor drag at hover thrust, linear in speed.
    rotor = 4 * AERO.rotor_drag_N_per_m_s_at_hover * v
    a = _accel_x(plant, (v, 0, 0), (H, H, H, H))
    assert a[0] == pytest.approx(-(body + rotor) / M.mass_kg, rel=0.02)
    # Sideways the body shows its larger side area.
    side = 0.5 * AERO.air_density_kg_m3 * AERO.body_cda_m2[1] * v * v
    assert _accel_x(plant, (0, 0, 0), (0, 0, 0, 0), wind_N=(0, -v, 0))[1] == pytest.approx(
        -side / M.mass_kg, rel=0.02)
    # Still air, at rest: no aerodynamic force at all.
    assert abs(_accel_x(plant, (0, 0, 0), (H, H, H, H))[0]) < 1e-9


@pytest.mark.parametrize("v_N", [(3.0, 0.0, 0.0), (8.0, 0.0, 0.0), (14.0, 0.0, 0.0), (6.0, -6.0, 1.0)])
def test_rom_predicts_the_plants_drag(plant, v_N):
    """The NMPC's ROM (with drag) against the real plant, both at hover thrust and the plant's
    posture: the drag deceleration (the change from the same state at rest) within 3 %, and
    without drag in the ROM it predicts none."""
    from flightstack.lib.rotation import quat_to_euler
    from flightstack.model.rom import Rom

    T = (H, H, H, H)
    a_rest, a_v = _accel_x(plant, (0, 0, 0), T), _accel_x(plant, v_N, T)
    gt = plant.truth()
    drag_plant = np.asarray(a_v) - np.asarray(a_rest)
    out = {}
    for drag in (True, False):
        rom = Rom(M, "full", drag=drag)
        u = np.zeros(rom.nu)
        u[rom.L.T] = T

        def acc(v, rom=rom, u=u):
            x = rom.state(gt.p_N, quat_to_euler(gt.q_NB), gt.phi, gt.psi, v, (0, 0, 0), (0,) * 4, (0,) * 4)
            return np.asarray(rom.f(x, u, rom.default_params())).ravel()[rom.L.v]
        out[drag] = acc(np.asarray(v_N)) - acc(np.zeros(3))
    assert np.linalg.norm(drag_plant) > 0.2  # m/s^2: a real drag to compare
    assert np.linalg.norm(out[True] - drag_plant) <= 0.03 * np.linalg.norm(drag_plant), (out[True], drag_plant)
    assert np.linalg.norm(out[False]) < 1e-9


def test_sitl_sets_the_stacks_air_model_to_its_plant():
    """Without plant aerodynamics the stack predicts no drag and no battery limit; with them
    (the default), the drag but not the battery limit, which is the plant's own option."""
    from sitl.sim import SimOptions, plant_matched_params
    keys = ("M4_FD_DRAG_EN", "M4_NMPC_DRAG", "M4_BAT_THR_EN")
    assert plant_matched_params(SimOptions(aero=False)) == dict.fromkeys(keys, 0)
    assert plant_matched_params(SimOptions()) == {"M4_BAT_THR_EN": 0}
    assert plant_matched_params(SimOptions(battery_thrust_limit=True)) == {}
    from flightstack.params import ParamStore
    assert all(int(ParamStore.default().get(k)) == 1 for k in keys)  # a vehicle flies in air


def test_dryden_turbulence_has_the_mil_spectrum_and_intensity():
    sigma, h, V, dt = 1.5, 5.0, 15.0, 0.02
    rng = np.random.default_rng(3)
    turb = DrydenTurbulence(sigma, rng, dt)
    x = np.array([turb.step(h, V) for _ in range(2 ** 16)])
    L_uv, L_w, s_uv, s_w, _ = dryden_scales(h, sigma)
    assert s_w < s_uv  # low altitude: vertical intensity smaller than horizontal
    f, P = welch(x, fs=1 / dt, nperseg=4096, axis=0)
    w = 2 * np.pi * f
    band = (w > 0.3) & (w < 30.0)
    for k, (s, L, lon) in enumerate(((s_uv, L_uv, True), (s_uv, L_uv, False), (s_w, L_w, False))):
        assert np.std(x[:, k]) == pytest.approx(s, rel=0.15)
        # welch gives one-sided PSD per Hz; the model's is per rad/s.
        measured = P[band, k] / (2 * np.pi)
        model = dryden_psd(w[band], s, L, V, lon)
        ratio = measured / model
        # Averaged over log-spaced bands (each ~0.6 of a decade, from the u corner
        # 0.4 rad/s to past the w corner 3 rad/s) the shape matches within 20 %.
        edges = np.geomspace(0.3, 30.0, 5)
        for lo, hi in zip(edges[:-1], edges[1:]):
            sel = (w[band] >= lo) & (w[band] < hi)
            assert np.mean(ratio[sel]) == pytest.approx(1.0, abs=0.2), (k, lo, hi)
    # Same generator seed, same gusts.
    again = DrydenTurbulence(sigma, np.random.default_rng(3), dt)
    assert [again.step(h, V) for _ in range(5)] == [tuple(r) for r in x[:5]]


def test_ground_effect_follows_cheeseman_bennett_below_one_diameter():
    a = Aerodynamics(M)
    R = M.rotor_radius_m
    assert a.ground_effect_gain(2 * R) == 1.0 and a.ground_effect_gain(5 * R) == 1.0
    cut = 1 / (1 - (1 / 8) ** 2)
    assert a.ground_effect_gain(R) == pytest.approx(1 + 1 / (1 - (1 / 4) ** 2) - cut)
    g = [a.ground_effect_gain(z * R) for z in (1.9, 1.5, 1.0, 0.7, 0.5, 0.1)]
    assert all(x <= y for x, y in zip(g, g[1:])) and g[-1] == AERO.ground_effect_max_gain


def test_rotor_thrust_follows_the_battery(plant):
    bat = Battery()
    plant.aero = Aerodynamics(M, battery=bat)
    plant.reset(p_N=(0, 0, -50), on_ground=False, T_N=(H,) * 4)
    plant.set_motor_thrusts([H] * 4)
    plant.step()
    assert plant.aero.tmax_N == pytest.approx(M.limits.thrust_max_N)  # full pack at hover: rated
    plant.set_motor_thrusts([30.0] * 4)
    for _ in range(300):
        plant.step()
    T = plant.truth().T
    # Full throttle on all four sags the pack: each rotor gives less than the rated 30 N.
    i = bat.current_a(T)
    V_rated = bat.terminal_v(bat.current_a(np.full(4, H)), remaining=1.0)
    expect = 30.0 * (bat.terminal_v(i) / V_rated) ** 2
    assert 25.0 < T[0] < 29.5 and T == pytest.approx(np.full(4, expect), rel=0.01)
    # A drained pack gives less still.
    bat.discharged_mah = 0.8 * bat.capacity_mah
    for _ in range(300):
        plant.step()
    assert plant.truth().T[0] < T[0] - 2.0


@pytest.mark.parametrize("body,key", [
    ('[wind]\ngust_std_m_s=6\n', "wind.gust_std_m_s"),
    ('[wind]\nN=[25,0,0]\n', "wind.N"),
    ('[wind]\nN=[0,0,3]\n', "wind.N"),
    ('aero=false\n[wind]\ngust_std_m_s=1.5\n', "wind.gust_std_m_s"),  # turbulence without aero
])
def test_unsupported_wind_is_refused_naming_key_and_file(tmp_path, body, key):
    p = tmp_path / "s.toml"
    p.write_text('[scenario]\nname="x"\n' + body)
    with pytest.raises(ScenarioError) as e:
        schema.load(str(p))
    assert key in str(e.value) and str(p) in str(e.value)
    s = schema.load("stage2-hover")
    with pytest.raises(ScenarioError, match="wind.N"):
        schema.apply_overrides(s, {"wind.north_m_s": 25})
