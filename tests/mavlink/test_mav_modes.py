"""PX4 mode encoding: custom_mode = main<<16 | sub<<24, base_mode flags as PX4, and the names
pymavlink (hence MAVProxy) decodes from our HEARTBEAT."""
import pytest

from flightstack.lib.commander.modes import custom_mode_name as mode_name
from flightstack.lib.commander.modes import nav_state_modes, parse_mode_name
from flightstack.topics import ArmingState, NavState
from mavlink.link import _mavutil

# nav_state -> (custom_mode, base_mode disarmed, name) as PX4 SITL sends them
TABLE = [
    (NavState.MANUAL, 65536, 81, "MANUAL"),
    (NavState.POSCTL, 196608, 81, "POSCTL"),
    (NavState.AUTO_TAKEOFF, 33816576, 29, "TAKEOFF"),
    (NavState.AUTO_LOITER, 50593792, 29, "LOITER"),
    (NavState.AUTO_MISSION, 67371008, 29, "MISSION"),
    (NavState.AUTO_RTL, 84148224, 29, "RTL"),
    (NavState.AUTO_LAND, 100925440, 29, "LAND"),
    (NavState.OFFBOARD, 393216, 29, "OFFBOARD"),
]


@pytest.mark.parametrize("nav,custom,base,name", TABLE)
def test_mode_table(nav, custom, base, name):
    b, c = nav_state_modes(nav, armed=False)
    assert (c, b) == (custom, base)
    assert nav_state_modes(nav, armed=True)[0] == base | 128
    assert mode_name(c) == name
    mavutil = _mavutil()
    assert mavutil.interpret_px4_mode(b, c) == name


def test_px4_examples():
    assert nav_state_modes(NavState.POSCTL, False)[0] == 81  # disarmed POSCTL
    assert nav_state_modes(NavState.AUTO_MISSION, True)[0] == 157  # armed AUTO.MISSION
    assert nav_state_modes(12, True) == (157, 100925440)  # DESCEND reports AUTO.LAND


def test_parse_names():
    assert parse_mode_name("hold") == parse_mode_name("LOITER") == (4, 3)
    assert parse_mode_name("AUTO.MISSION") == (4, 4)
    with pytest.raises(ValueError, match="unknown mode"):
        parse_mode_name("FLY_FAST")


def test_heartbeat_over_udp_decodes_as_px4(harness):
    c = harness.client()
    for nav, custom, base, name in TABLE:
        harness.stack._set(nav_state=nav, arming_state=ArmingState.ARMED)
        harness.step(101)  # > 1 s: at least one heartbeat
        hbs = []
        while (m := c.conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.2)) is not None:
            hbs.append(m)
        hb = hbs[-1]
        assert (hb.autopilot, hb.type, hb.custom_mode, hb.base_mode) == (12, 2, custom, base | 128)
        assert _mavutil().mode_string_v10(hb) == name  # what MAVProxy shows
        assert hb.system_status == 4  # ACTIVE when armed
