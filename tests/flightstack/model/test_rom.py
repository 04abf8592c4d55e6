"""The NMPC's reduced-order model against the pybullet plant (thesis Fig. 4.1) and itself."""
import numpy as np
import pytest

from flightstack.lib.rotation import quat_to_euler
from flightstack.model.m4 import NOMINAL
from flightstack.model.rom import Rom, layout, simulate
from sitl.plant import Plant

TH = NOMINAL.hover_thrust_N


def _x(rom, gt):
    return rom.state(gt.p_N, quat_to_euler(gt.q_NB), gt.phi, gt.psi, gt.v_N, gt.w_B, gt.phi_rate, gt.psi_rate)


@pytest.mark.parametrize("articulation", ["full", "sagittal"])
def test_rom_prediction_tracks_plant_after_rotor4_loss(articulation):
    """Hover 0.2 s, rotor 4 drops to zero: the ROM's open-loop prediction (same commands)
    stays within 5 cm and 2 deg of the plant for 0.3 s, while the plant rolls past 45 deg."""
    rom = Rom(NOMINAL, articulation)
    L = rom.L
    with Plant(NOMINAL, articulation=articulation, dt_s=0.001) as plant:
        plant.reset(p_N=(0, 0, -5), on_ground=False, T_N=[TH] * 4)
        plant.set_motor_thrusts([TH] * 4)
        for _ in range(200):
            plant.step()
        x0 = _x(rom, plant.truth())
        plant.set_effectiveness([1, 1, 1, 0])
        truth = []
        for k in range(300):
            plant.step()
            if (k + 1) % 10 == 0:
                truth.append(_x(rom, plant.truth()))
    truth = np.array(truth)
    u = rom.hover_input()
    u[L.T] = TH
    pred = simulate(rom, x0, np.tile(u, (30, 1)), rom.default_params([1, 1, 1, 0]), 0.01)[1:]
    dp = np.abs(pred[:, L.p] - truth[:, L.p]).max()
    deul = np.degrees(np.abs(pred[:, L.eul] - truth[:, L.eul]).max())
    assert np.degrees(np.abs(truth[-1, L.eul][:2])).max() > 45  # the failure is violent
    assert dp < 0.05
    assert deul < 2.0


def test_rom_joint_motion_reactions_match_plant():
    """Legs swinging at up to 20 rad/s^2 shake the body; the ROM's prescribed-joint
    Newton-Euler reproduces the plant's attitude within 0.5 deg over 0.3 s."""
    rom = Rom(NOMINAL, "full")
    L = rom.L
    F = rom.rk4(1)
    acc_phi = np.array([20.0, -10.0, 15.0, 5.0])
    acc_psi = np.array([-10.0, 20.0, 5.0, 10.0])
    with Plant(NOMINAL, articulation="full", dt_s=0.001) as plant:
        plant.reset(p_N=(0, 0, -5), on_ground=False, T_N=[TH] * 4, phi=[0.3] * 4, psi=[0.3] * 4)
        plant.set_motor_thrusts([TH] * 4)
        x = _x(rom, plant.truth())
        worst, moved = 0.0, 0.0
        for k in range(300):
            s = 1.0 if k < 150 else -1.0
            plant.set_joint_accelerations(s * acc_phi, s * acc_psi)
            plant.step()
            u = np.zeros(rom.nu)
            u[L.T], u[L.phi_acc], u[L.psi_acc] = TH, s * acc_phi, s * acc_psi
            x = np.asarray(F(x, u, rom.default_params(), 0.001)).ravel()
            xt = _x(rom, plant.truth())
            worst = max(worst, float(np.degrees(np.abs(x[L.eul] - xt[L.eul]).max())))
            moved = max(moved, float(np.degrees(np.abs(xt[L.eul]).max())))
    assert moved > 3.0  # the reaction is real ...
    assert worst < 0.5  # ... and modelled


def test_rom_layout_and_hover_equilibrium():
    full, sag = layout("full"), layout("sagittal")
    assert (full.nx, full.nu, sag.nx, sag.nu) == (28, 12, 20, 8)
    for art in ("full", "sagittal"):
        rom = Rom(NOMINAL, art)
        x = np.zeros(rom.nx)
        xd = np.asarray(rom.f(x, rom.hover_input(), rom.default_params())).ravel()
        assert np.abs(xd).max() < 1e-9
        assert rom.mass_kg == pytest.approx(NOMINAL.mass_kg)


def test_rom_posture_moves_centre_of_mass():
    """Swinging the rear legs down moves the COM forward (as the mass properties say) and the rear
    rotors inward: equal hover thrusts then pitch the nose up (front rotors have the longer
    lever arm) and push the body backward (rear thrust axes tilt aft)."""
    from flightstack.lib.allocation.mass_properties import mass_properties

    phi = np.array([0.0, 0.8, 0.0, 0.8])  # rear legs (2 and 4) down
    assert mass_properties(NOMINAL, phi, np.zeros(4)).com_B[0] > 0
    rom = Rom(NOMINAL, "full")
    x = rom.state(np.zeros(3), np.zeros(3), phi, np.zeros(4), np.zeros(3), np.zeros(3), np.zeros(4), np.zeros(4))
    u = rom.hover_input()
    u[rom.L.T] = NOMINAL.hover_thrust_N
    xd = np.asarray(rom.f(x, u, rom.default_params())).ravel()
    assert xd[rom.L.w][1] > 0.5  # rad/s^2, nose up
    assert xd[rom.L.v][0] < -0.5  # m/s^2, backward


def test_rom_drag_acts_on_the_velocity_relative_to_the_wind():
    """Hovering in a 5 m/s north / 2 m/s west wind is, to the drag, flying 5 m/s south and
    2 m/s east in still air: the same accelerations, to the last bit of arithmetic."""
    rom = Rom(NOMINAL, "full", drag=True)
    L, u = rom.L, rom.hover_input()
    x_still, x_wind = np.zeros(rom.nx), np.zeros(rom.nx)
    x_still[L.v] = (-5.0, 2.0, 0.0)
    p_wind = rom.default_params()
    p_wind[10:12] = (5.0, -2.0)
    a_still = np.asarray(rom.f(x_still, u, rom.default_params())).ravel()
    a_wind = np.asarray(rom.f(x_wind, u, p_wind)).ravel()
    assert np.allclose(a_wind[L.v], a_still[L.v], rtol=0, atol=1e-12)
    assert np.allclose(a_wind[L.w], a_still[L.w], rtol=0, atol=1e-12)
    assert np.abs(a_wind[L.v][:2]).max() > 0.1  # a real force: the wind pushes the vehicle
    assert a_wind[L.v][0] > 0 and a_wind[L.v][1] < 0  # downwind: north and west
    # Without drag the wind parameter changes nothing.
    still = Rom(NOMINAL, "full")
    assert np.array_equal(np.asarray(still.f(x_wind, u, p_wind)), np.asarray(still.f(x_wind, u, still.default_params())))
