"""PX4 flight-mode encoding: nav_state <-> HEARTBEAT custom_mode / base_mode (reference §2.4-2.5).

custom_mode = main_mode << 16 | sub_mode << 24 (px4_custom_mode.h). The MAVLink layer uses
`custom_mode_of` and `base_mode_of` for HEARTBEAT; the commander uses `nav_state_from_custom`
for DO_SET_MODE / SET_MODE.
"""
from __future__ import annotations

from flightstack.lib.commander import mav_defs as mav
from flightstack.topics import NavState

# PX4 main modes and AUTO / POSCTL sub modes
MAIN_MANUAL, MAIN_ALTCTL, MAIN_POSCTL, MAIN_AUTO, MAIN_ACRO, MAIN_OFFBOARD, MAIN_STABILIZED = 1, 2, 3, 4, 5, 6, 7
SUB_AUTO_READY, SUB_AUTO_TAKEOFF, SUB_AUTO_LOITER, SUB_AUTO_MISSION, SUB_AUTO_RTL, SUB_AUTO_LAND = 1, 2, 3, 4, 5, 6

_MAIN_SUB: dict[NavState, tuple[int, int]] = {
    NavState.MANUAL: (MAIN_MANUAL, 0),
    NavState.POSCTL: (MAIN_POSCTL, 0),
    NavState.AUTO_MISSION: (MAIN_AUTO, SUB_AUTO_MISSION),
    NavState.AUTO_LOITER: (MAIN_AUTO, SUB_AUTO_LOITER),
    NavState.AUTO_RTL: (MAIN_AUTO, SUB_AUTO_RTL),
    NavState.OFFBOARD: (MAIN_OFFBOARD, 0),
    NavState.AUTO_TAKEOFF: (MAIN_AUTO, SUB_AUTO_TAKEOFF),
    NavState.AUTO_LAND: (MAIN_AUTO, SUB_AUTO_LAND),
}
_FROM_MAIN_SUB = {v: k for k, v in _MAIN_SUB.items()}

MODE_NAMES: dict[NavState, str] = {
    NavState.MANUAL: "MANUAL",
    NavState.POSCTL: "POSCTL",
    NavState.AUTO_MISSION: "AUTO.MISSION",
    NavState.AUTO_LOITER: "AUTO.LOITER",
    NavState.AUTO_RTL: "AUTO.RTL",
    NavState.OFFBOARD: "OFFBOARD",
    NavState.AUTO_TAKEOFF: "AUTO.TAKEOFF",
    NavState.AUTO_LAND: "AUTO.LAND",
}

# Modes the commander can actually fly (MANUAL needs a stick-to-attitude path we do not have).
FLYABLE = frozenset(MODE_NAMES) - {NavState.MANUAL}


def main_sub_of(nav_state: NavState) -> tuple[int, int]:
    return _MAIN_SUB[NavState(nav_state)]


def custom_mode_of(nav_state: NavState) -> int:
    main, sub = main_sub_of(nav_state)
    return (main << 16) | (sub << 24)


def nav_state_from_main_sub(main: int, sub: int) -> NavState | None:
    """None for main/sub pairs we do not implement (ALTCTL, ACRO, AUTO.FOLLOW_TARGET ...)."""
    if main in (MAIN_POSCTL, MAIN_OFFBOARD, MAIN_MANUAL):
        sub = 0 if main != MAIN_POSCTL or sub == 0 else sub  # OFFBOARD/MANUAL ignore sub
    return _FROM_MAIN_SUB.get((int(main), int(sub)))


def nav_state_from_custom(custom_mode: int) -> NavState | None:
    return nav_state_from_main_sub((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF)


def base_mode_of(nav_state: NavState, armed: bool, hil: bool = False) -> int:
    """HEARTBEAT.base_mode exactly as PX4 sets it (pymavlink's mode decoding depends on it)."""
    f = mav.MODE_FLAG_CUSTOM_MODE_ENABLED
    if armed:
        f |= mav.MODE_FLAG_SAFETY_ARMED
    if hil:
        f |= mav.MODE_FLAG_HIL_ENABLED
    ns = NavState(nav_state)
    if ns in (NavState.MANUAL, NavState.POSCTL):
        f |= mav.MODE_FLAG_MANUAL_INPUT_ENABLED
    if ns != NavState.MANUAL:
        f |= mav.MODE_FLAG_STABILIZE_ENABLED
    if ns in (NavState.AUTO_MISSION, NavState.AUTO_LOITER, NavState.AUTO_RTL, NavState.AUTO_TAKEOFF,
              NavState.AUTO_LAND):  # OFFBOARD: PX4's flag_control_auto_enabled is false
        f |= mav.MODE_FLAG_AUTO_ENABLED | mav.MODE_FLAG_GUIDED_ENABLED | mav.MODE_FLAG_STABILIZE_ENABLED
    return f


def mode_name(nav_state: int) -> str:
    try:
        return MODE_NAMES[NavState(nav_state)]
    except ValueError:
        return f"nav_state {nav_state}"
