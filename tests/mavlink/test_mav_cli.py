"""`m4 mission|arm|disarm|mode|fault|param` against the in-process endpoint: one line on
success, a sentence and a non-zero exit status on refusal or timeout."""
import os

from flightstack.lib.mission_files import read_plans
from mav_harness import Harness, free_udp_ports
from sitl.cli import main

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def m4(h, capsys, *args):
    url = f"udpin:127.0.0.1:{h.gcs_cfg.remote_port}"
    rc = main([*args, "--connect", url, "--timeout", "5"])
    out = capsys.readouterr()
    return rc, out.out.strip(), out.err.strip()


def test_mission_upload_download_clear(running, capsys, tmp_path):
    plan = os.path.join(ROOT, "missions", "square_10m_fence.plan")
    rc, out, err = m4(running, capsys, "mission", "upload", plan)
    assert rc == 0 and out.startswith("uploaded"), err
    want = read_plans(plan)
    got_file = str(tmp_path / "back.plan")
    rc, out, err = m4(running, capsys, "mission", "download", got_file)
    assert rc == 0, err
    got = read_plans(got_file)
    for mt in (0, 1, 2):
        key = [(i.command, i.frame, i.x, i.y, round(i.z, 3)) for i in want[mt]]
        assert [(i.command, i.frame, i.x, i.y, round(i.z, 3)) for i in got[mt]] == key, mt
    wp = os.path.join(ROOT, "missions", "square_10m.waypoints")
    assert m4(running, capsys, "mission", "upload", wp)[0] == 0
    assert len(running.ep._missions[0].items) == len(read_plans(wp)[0])
    rc, out, _ = m4(running, capsys, "mission", "clear")
    assert rc == 0 and all(len(running.ep._missions[t].items) == 0 for t in (0, 1, 2))


def test_arm_mode_disarm(running, capsys):
    assert m4(running, capsys, "arm")[:2] == (0, "armed")
    assert m4(running, capsys, "mode", "mission")[:2] == (0, "mode MISSION accepted")
    assert running.stack.status.nav_state == 3
    assert m4(running, capsys, "disarm")[:2] == (0, "disarmed")
    rc, _, err = m4(running, capsys, "mode", "WARP")
    assert rc == 2 and "unknown mode 'WARP'" in err


def test_refusals_are_sentences(capsys):
    h = Harness(refuse_arm="GPS fix too weak")
    try:
        h.run_background(2.0)
        rc, _, err = m4(h, capsys, "arm")
        assert rc == 2 and err == "m4 arm: arming refused: DENIED (vehicle says: Preflight Fail: GPS fix too weak)"
        rc, _, err = m4(h, capsys, "fault", "--motor", "2", "--off")
        assert rc == 2 and "failure injection refused: DENIED" in err
        rc, out, _ = m4(h, capsys, "param", "set", "SYS_FAILURE_EN", "1")
        assert (rc, out) == (0, "SYS_FAILURE_EN = 1")
        rc, out, _ = m4(h, capsys, "fault", "--motor", "2", "--loss", "0.5")
        assert (rc, out) == (0, "motor 2 losing 50% of its thrust")
        cmd = h.stack.commands[-1]
        assert (cmd.command, cmd.param1, cmd.param2, cmd.param3, cmd.param5) == (420, 101, 5, 2, 0.5)
        rc, _, err = m4(h, capsys, "param", "set", "SYS_FAILURE_EN", "3")
        assert rc == 2 and "SYS_FAILURE_EN = 3 refused" in err and "outside [0, 1]" in err
        rc, out, _ = m4(h, capsys, "param", "get", "SYS_FAILURE_EN")
        assert (rc, out) == (0, "SYS_FAILURE_EN = 1")
        rc, out, _ = m4(h, capsys, "param", "list", "MAV_*")
        assert rc == 0 and out.splitlines()[0].split() == ["MAV_SYS_ID", "1"]
    finally:
        h.close()


def test_no_vehicle_times_out_with_a_sentence(capsys):
    (port,) = free_udp_ports(1)
    rc = main(["arm", "--connect", f"udpin:127.0.0.1:{port}", "--timeout", "0.5"])
    err = capsys.readouterr().err
    assert rc == 2 and "no vehicle heartbeat" in err and "within 0.5 s" in err


def test_unreadable_mission_file(capsys, tmp_path):
    bad = tmp_path / "bad.plan"
    bad.write_text("{not json")
    rc = main(["mission", "upload", str(bad), "--connect", "udpin:127.0.0.1:9", "--timeout", "0.2"])
    err = capsys.readouterr().err
    assert rc == 2 and "bad.plan" in err
