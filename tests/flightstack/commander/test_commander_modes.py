"""custom_mode / base_mode encoding as PX4 sets it (get_mavlink_mode_state), and pymavlink's decoding."""
import pytest
from pymavlink import mavutil

from flightstack.lib.commander import modes
from flightstack.topics import NavState

TABLE = [  # nav_state, main, sub, custom_mode (px4_custom_mode.h), pymavlink name
    (NavState.MANUAL, 1, 0, 65536, "MANUAL"),
    (NavState.POSCTL, 3, 0, 196608, "POSCTL"),
    (NavState.AUTO_TAKEOFF, 4, 2, 33816576, "TAKEOFF"),
    (NavState.AUTO_LOITER, 4, 3, 50593792, "LOITER"),
    (NavState.AUTO_MISSION, 4, 4, 67371008, "MISSION"),
    (NavState.AUTO_RTL, 4, 5, 84148224, "RTL"),
    (NavState.AUTO_LAND, 4, 6, 100925440, "LAND"),
    (NavState.OFFBOARD, 6, 0, 393216, "OFFBOARD"),
]


@pytest.mark.parametrize("nav,main,sub,custom,name", TABLE)
def test_custom_mode_table(nav, main, sub, custom, name):
    assert modes.main_sub_of(nav) == (main, sub)
    assert modes.custom_mode_of(nav) == custom
    assert modes.nav_state_from_custom(custom) == nav
    assert modes.nav_state_from_main_sub(main, sub) == nav
    assert mavutil.interpret_px4_mode(modes.base_mode_of(nav, True), custom) == name


def test_base_mode_examples_from_px4():
    assert modes.base_mode_of(NavState.POSCTL, armed=False) == 81
    assert modes.base_mode_of(NavState.AUTO_MISSION, armed=True) == 157
    assert modes.base_mode_of(NavState.AUTO_LOITER, armed=False) == 29
    # OFFBOARD carries AUTO | GUIDED | STABILIZE like the auto modes; MANUAL has MANUAL_INPUT |
    # STABILIZE on a multicopter.
    assert modes.base_mode_of(NavState.OFFBOARD, armed=False) == 29
    assert modes.base_mode_of(NavState.OFFBOARD, armed=True) == 157
    assert modes.base_mode_of(NavState.MANUAL, armed=False) == 81
    assert modes.base_mode_of(NavState.MANUAL, armed=True) == 209


@pytest.mark.parametrize("main,sub", [(2, 0), (5, 0), (7, 0), (4, 1), (4, 8), (3, 1), (11, 0)])
def test_modes_we_do_not_fly_decode_to_none(main, sub):
    assert modes.nav_state_from_main_sub(main, sub) is None


def test_offboard_ignores_sub_mode():
    assert modes.nav_state_from_main_sub(6, 7) == NavState.OFFBOARD
