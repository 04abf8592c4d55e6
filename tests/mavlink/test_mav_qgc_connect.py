"""QGroundControl's initial connect sequence (InitialConnectStateMachine), replayed with
pymavlink: AUTOPILOT_VERSION and PROTOCOL_VERSION via REQUEST_MESSAGE, component metadata
refused cleanly, the full parameter list, then mission, fence and rally downloads."""
from mavlink.dialect import ProtocolVersion, payload_bytes
from mav_harness import FENCE, square


def test_qgc_connect_sequence(running):
    c = running.client(sysid=255, compid=190)
    hb = c.connect(5)
    assert hb.autopilot == 12 and hb.base_mode & 1
    av = c.request_message(148, timeout_s=2)
    assert av.capabilities & 4 and av.capabilities & 8 and av.capabilities & 8192  # MISSION_INT, COMMAND_INT, v2
    pv = c.request_message(300, timeout_s=2)
    assert ProtocolVersion.decode_payload(payload_bytes(pv, 22))["max_version"] == 200
    assert c.command(512, 397, 0) == 3  # COMPONENT_METADATA: UNSUPPORTED, QGC moves on
    params = c.param_list(timeout_s=10)
    assert len(params) == len(running.params)
    for mt in (0, 1, 2):
        assert c.download(mt) == []  # empty plans download without a timeout
    hp = c.request_message(242, timeout_s=2)  # MAVSDK / QGC ask for home
    assert hp.latitude == 473977420


def test_downloads_with_plans(running):
    c = running.client()
    c.connect(5)
    assert c.upload(square(3), 0) == 0 and c.upload(FENCE, 1) == 0
    assert len(c.download(0)) == 4 and len(c.download(1)) == len(FENCE) and c.download(2) == []
