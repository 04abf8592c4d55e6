"""The 3-D view's recording: a real scenario flown through the real stack writes flight.rrd
in its run folder, and Rerun's own reader (rerun.chunk.RrdReader) finds in it the robot's
pose, legs at their joint angles, thrust arrows, the NMPC horizon, the reference and the
signals, on one sim_time timeline that spans the flight."""
import os
import subprocess
import sys
import warnings

import numpy as np
import pytest

from flightstack.model.m4 import NOMINAL, rotor_geometry_np
from sitl.cli import main
from sitl.viewer import RRD_NAME, readback, scene

RATE_HZ = 100.0
FAULT_AT_S = 0.3  # scenario time of rotor 4's 33 % loss


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    from sitl.scenarios.runner import run_scenario
    from sitl.scenarios.schema import apply_overrides, load
    scn = apply_overrides(load("stage2-hover"), {"duration_s": 1.5, "fault.time_s": FAULT_AT_S})
    out = tmp_path_factory.mktemp("run")
    m = run_scenario(scn, out_dir=str(out))
    assert "error" not in m, m.get("error")
    return str(out), m


def test_every_run_folder_has_a_recording_spanning_the_flight(flight):
    out, m = flight
    s = readback.summary(os.path.join(out, RRD_NAME))
    for ent in ("/world/m4", "/world/m4/body", "/world/m4/legs", "/world/m4/rotors", "/world/m4/thrust",
                "/world/nmpc_horizon", "/world/reference", "/events",
                "/signals/altitude_m/true", "/signals/altitude_m/estimated", "/signals/altitude_m/reference",
                "/signals/tilt_deg/true", "/signals/tilt_deg/estimated", "/signals/thrust_N/commanded",
                "/signals/thrust_N/delivered", "/signals/effectiveness/true",
                "/signals/effectiveness/estimated", "/signals/mode/nav_state"):
        assert ent in s.entities, ent
    assert any(e.startswith("/world/trail/") for e in s.entities)
    assert s.t_min_s == pytest.approx(0.0, abs=1.5 / RATE_HZ)
    assert s.t_max_s == pytest.approx(m["sim_time_s"], abs=1.5 / RATE_HZ)
    # one pose per sample at the recorder's rate, and every 3-D piece on the same rows
    n = s.entities["/world/m4"]
    assert n == pytest.approx(m["sim_time_s"] * RATE_HZ, abs=2)
    for ent in ("/world/m4/legs", "/world/m4/rotors", "/world/m4/thrust", "/signals/altitude_m/true"):
        assert s.entities[ent] == n, ent


def test_signals_match_the_flight_recorder(flight):
    out, m = flight
    rrd = os.path.join(out, RRD_NAME)
    t, alt = readback.scalars(rrd, "/signals/altitude_m/true")
    t_ref, X = m["_recorder"].truth.arrays()  # the scenario's own 50 Hz record of ground truth
    k = np.searchsorted(t, t_ref)
    ok = (k < len(t)) & (np.abs(t[np.minimum(k, len(t) - 1)] - t_ref) < 1e-6)
    assert ok.sum() > 0.9 * len(t_ref)
    np.testing.assert_allclose(alt[k[ok], 0], -X[ok, 2], atol=1e-9)
    # rotor 4 loses 33 % at FAULT_AT_S after take-off: true effectiveness before and after
    _, eff = readback.scalars(rrd, "/signals/effectiveness/true")
    fault_t = m["t0_s"] + FAULT_AT_S
    assert np.all(eff[t < fault_t - 0.02, 3] == 1.0)
    assert eff[-1, 3] == pytest.approx(0.67, abs=1e-6)
    assert np.all(eff[:, :3] == 1.0)
    _, events = readback.rows(rrd, "/events", "TextLog:text", numeric=False)
    assert any("injected: motor 4 loses 33 %" in e[0] for e in events)


def test_legs_and_thrust_arrows_follow_the_m4_model(flight):
    out, _ = flight
    rrd = os.path.join(out, RRD_NAME)
    t, legs = readback.rows(rrd, "/world/m4/legs", "LineStrips3D:strips")
    _, centres = readback.rows(rrd, "/world/m4/rotors", "Cylinders3D:centers")
    _, vecs = readback.rows(rrd, "/world/m4/thrust", "Arrows3D:vectors")
    _, T = readback.scalars(rrd, "/signals/thrust_N/delivered")
    k = len(t) - 1  # airborne, after the fault
    hips = scene.hips_B(NOMINAL)
    np.testing.assert_allclose(legs[k][:, 0, :], hips, atol=1e-6)
    np.testing.assert_allclose(legs[k][:, 1, :], centres[k], atol=1e-6)
    # the rotor centres are the model's rotor positions for some joint angles in range
    r, n = scene.rotors_B(NOMINAL, np.zeros((1, 4)), np.zeros((1, 4)))
    assert np.all(np.abs(centres[k][:, 1]) == pytest.approx(NOMINAL.hip_y_m, abs=1e-6))
    reach = np.linalg.norm(centres[k] - hips, axis=1)
    np.testing.assert_allclose(reach, NOMINAL.leg_length_m, atol=1e-5)
    # arrow length is delivered thrust times the drawing scale, and points along body up-ish
    np.testing.assert_allclose(np.linalg.norm(vecs[k], axis=1), T[k] * scene.THRUST_ARROW_M_PER_N, atol=1e-6)
    assert np.all(T[k] > 1.0) and np.all(vecs[k][:, 2] < 0)


def test_nmpc_horizon_starts_at_the_robot(flight):
    out, _ = flight
    rrd = os.path.join(out, RRD_NAME)
    th, strips = readback.rows(rrd, "/world/nmpc_horizon", "LineStrips3D:strips")
    assert len(th) > 50
    k = len(th) - 1
    horizon = strips[k][0]
    assert horizon.shape == (21, 3)  # N = 20 steps, 1 s
    p = readback.position_at(rrd, th[k])
    assert np.linalg.norm(horizon[0] - p) < 0.2
    tr, refs = readback.rows(rrd, "/world/reference", "LineStrips3D:strips")
    assert len(tr) > 5 and refs[-1][0].shape[1] == 3


def test_m4_view_print_names_the_viewer_and_the_contents(flight, capsys):
    out, _ = flight
    assert main(["view", out, "--print"]) == 0
    text = capsys.readouterr().out
    rrd = os.path.abspath(os.path.join(out, RRD_NAME))
    assert f"viewer command: {sys.executable} -m rerun_cli {rrd}" in text
    assert "/world/m4/thrust" in text and "/signals/effectiveness/estimated" in text
    # the module it would spawn is the viewer shipped in the rerun-sdk wheel
    v = subprocess.run([sys.executable, "-m", "rerun_cli", "--version"], capture_output=True, text=True,
                       timeout=120)
    assert v.returncode == 0 and "0.46.1" in v.stdout


def test_m4_view_refuses_what_is_not_a_recording(tmp_path, capsys):
    assert main(["view", str(tmp_path), "--print"]) == 2
    assert "no flight.rrd in this run folder" in capsys.readouterr().err
    bad = tmp_path / "flight.rrd"
    bad.write_bytes(b"not a recording")
    assert main(["view", str(tmp_path), "--print"]) == 2
    assert "Rerun cannot read it" in capsys.readouterr().err
    assert main(["view", str(tmp_path / "nowhere")]) == 2
    assert "no such run folder or recording" in capsys.readouterr().err


def test_disc_quaternions_turn_the_disc_axis_onto_the_rotor_axis():
    phi = np.array([[0.0, 0.4, 1.2, 1.5]])
    psi = np.array([[0.0, 0.7, 0.2, 1.5]])
    r, n = scene.rotors_B(NOMINAL, phi, psi)
    r0, n0 = rotor_geometry_np(NOMINAL, phi[0], psi[0])
    np.testing.assert_allclose(r[0], r0)
    q = scene.disc_quaternions_xyzw(n)[0]
    for i in range(4):
        x, y, z, w = q[i]
        # third column of the rotation matrix: where the disc's +z goes
        zc = np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])
        np.testing.assert_allclose(zc, -n0[i], atol=1e-12)


def test_effectiveness_colours_run_red_to_green():
    c = scene.effectiveness_colors(np.array([0.0, 0.5, 1.0, np.nan, 2.0]))
    assert tuple(c[0]) == (220, 40, 40) and tuple(c[2]) == (40, 190, 80)
    assert tuple(c[3]) == tuple(c[0]) and tuple(c[4]) == tuple(c[2])
    assert c[1][0] > c[1][2] and c[1][1] > c[0][1]


def test_a_failing_recording_never_stops_the_flight(tmp_path, capsys):
    from flightstack.lib.geo import LocalProjection
    from flightstack.topics import GroundTruth
    from sitl.viewer.recorder import ViewRecorder
    rec = ViewRecorder(NOMINAL, LocalProjection(), rrd_path=str(tmp_path / RRD_NAME), flush_every_s=0.0)
    z3, z4 = np.zeros(3), np.zeros(4)
    bad = GroundTruth(timestamp_us=0, p_N=np.zeros(2), v_N=z3, q_NB=np.array([1.0, 0, 0, 0]), w_B=z3, a_N=z3,
                      phi=z4, psi=z4, phi_rate=z4, psi_rate=z4, T=z4, effectiveness=np.ones(4))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Rerun's own warning about the bad array
        rec(bad)  # a malformed sample: the tap reports and stops recording, the caller goes on
        assert rec.failed and "3-D view recording stopped" in capsys.readouterr().err
        rec(bad)
        rec.close()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the display check is Linux's")
def test_view_without_a_display_is_refused_before_anything_flies(tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["scenario", "stage2-hover", "--view", "--out", str(tmp_path / "runs")]) == 2
    assert "the viewer needs a display" in capsys.readouterr().err
    assert main(["sitl", "--view", "--duration", "1", "--log-dir", str(tmp_path / "sitl")]) == 2
    assert "the viewer needs a display" in capsys.readouterr().err
    assert not (tmp_path / "runs").exists() and not (tmp_path / "sitl").exists()
