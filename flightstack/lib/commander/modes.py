"""PX4 flight modes: nav_state <-> HEARTBEAT base_mode / custom_mode, and mode names.

The one encoder and decoder of modes, used by the commander (DO_SET_MODE / SET_MODE) and
the MAVLink layer (HEARTBEAT, `m4 mode`). custom_mode = main_mode << 16 | sub_mode << 24
(px4_custom_mode.h); base_mode as PX4's get_mavlink_mode_state(): CUSTOM_MODE_ENABLED
always, SAFETY_ARMED when armed, MANUAL_INPUT (+ STABILIZE on a multicopter) for the manual
modes, AUTO | GUIDED | STABILIZE for the auto modes and offboard. pymavlink and MAVProxy
decode mode names from exactly these.
"""
from __future__ import annotations

from flightstack import mav_enums as mav
from flightstack.topics import NavState

MANUAL_FLAGS = mav.MODE_FLAG_MANUAL_INPUT_ENABLED | mav.MODE_FLAG_STABILIZE_ENABLED

# PX4 nav_state -> (main, sub, base flags besides CUSTOM_MODE_ENABLED / SAFETY_ARMED), multicopter.
_NAV_TABLE: dict[int, tuple[int, int, int]] = {
    mav.NAV_MANUAL: (mav.MAIN_MANUAL, 0, MANUAL_FLAGS),
    mav.NAV_ACRO: (mav.MAIN_ACRO, 0, mav.MODE_FLAG_MANUAL_INPUT_ENABLED),
    mav.NAV_STAB: (mav.MAIN_STABILIZED, 0, MANUAL_FLAGS),
    mav.NAV_ALTCTL: (mav.MAIN_ALTCTL, 0, MANUAL_FLAGS),
    mav.NAV_POSCTL: (mav.MAIN_POSCTL, 0, MANUAL_FLAGS),
    mav.NAV_ORBIT: (mav.MAIN_POSCTL, mav.SUB_POSCTL_ORBIT, mav.AUTO_MODE_FLAGS),
    mav.NAV_AUTO_TAKEOFF: (mav.MAIN_AUTO, mav.SUB_AUTO_TAKEOFF, mav.AUTO_MODE_FLAGS),
    mav.NAV_AUTO_MISSION: (mav.MAIN_AUTO, mav.SUB_AUTO_MISSION, mav.AUTO_MODE_FLAGS),
    mav.NAV_AUTO_LOITER: (mav.MAIN_AUTO, mav.SUB_AUTO_LOITER, mav.AUTO_MODE_FLAGS),
    mav.NAV_AUTO_FOLLOW_TARGET: (mav.MAIN_AUTO, mav.SUB_AUTO_FOLLOW_TARGET, mav.AUTO_MODE_FLAGS),
    mav.NAV_AUTO_PRECLAND: (mav.MAIN_AUTO, mav.SUB_AUTO_PRECLAND, mav.AUTO_MODE_FLAGS),
    mav.NAV_AUTO_RTL: (mav.MAIN_AUTO, mav.SUB_AUTO_RTL, mav.AUTO_MODE_FLAGS),
    mav.NAV_AUTO_LAND: (mav.MAIN_AUTO, mav.SUB_AUTO_LAND, mav.AUTO_MODE_FLAGS),
    mav.NAV_DESCEND: (mav.MAIN_AUTO, mav.SUB_AUTO_LAND, mav.AUTO_MODE_FLAGS),  # PX4 reports DESCEND as AUTO.LAND
    mav.NAV_TERMINATION: (mav.MAIN_MANUAL, 0, mav.MODE_FLAG_MANUAL_INPUT_ENABLED),
    mav.NAV_OFFBOARD: (mav.MAIN_OFFBOARD, 0, mav.AUTO_MODE_FLAGS),
}

# The nav_states this stack implements, and the (main, sub) that selects each.
_FROM_MAIN_SUB = {_NAV_TABLE[int(ns)][:2]: ns for ns in NavState}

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

# Names as PX4 / pymavlink / MAVProxy spell them -> (main, sub).
CUSTOM_MODE_NAMES: dict[str, tuple[int, int]] = {
    "MANUAL": (mav.MAIN_MANUAL, 0),
    "STABILIZED": (mav.MAIN_STABILIZED, 0),
    "ACRO": (mav.MAIN_ACRO, 0),
    "ALTCTL": (mav.MAIN_ALTCTL, 0),
    "POSCTL": (mav.MAIN_POSCTL, 0),
    "LOITER": (mav.MAIN_AUTO, mav.SUB_AUTO_LOITER),
    "HOLD": (mav.MAIN_AUTO, mav.SUB_AUTO_LOITER),
    "MISSION": (mav.MAIN_AUTO, mav.SUB_AUTO_MISSION),
    "RTL": (mav.MAIN_AUTO, mav.SUB_AUTO_RTL),
    "LAND": (mav.MAIN_AUTO, mav.SUB_AUTO_LAND),
    "TAKEOFF": (mav.MAIN_AUTO, mav.SUB_AUTO_TAKEOFF),
    "OFFBOARD": (mav.MAIN_OFFBOARD, 0),
}
_CANONICAL = {v: k for k, v in CUSTOM_MODE_NAMES.items() if k != "HOLD"}
_CANONICAL[(mav.MAIN_POSCTL, mav.SUB_POSCTL_ORBIT)] = "ORBIT"
_CANONICAL[(mav.MAIN_AUTO, mav.SUB_AUTO_READY)] = "READY"
_CANONICAL[(mav.MAIN_AUTO, mav.SUB_AUTO_FOLLOW_TARGET)] = "FOLLOWME"
_CANONICAL[(mav.MAIN_AUTO, mav.SUB_AUTO_PRECLAND)] = "PRECLAND"


# ---- encoding (HEARTBEAT) ---------------------------------------------------------------
def custom_mode(main: int, sub: int = 0) -> int:
    return (int(main) & 0xFF) << 16 | (int(sub) & 0xFF) << 24


def split_custom_mode(cm: int) -> tuple[int, int]:
    return (int(cm) >> 16) & 0xFF, (int(cm) >> 24) & 0xFF


def main_sub_of(nav_state: int) -> tuple[int, int]:
    return _NAV_TABLE[int(nav_state)][:2]


def custom_mode_of(nav_state: int) -> int:
    return custom_mode(*main_sub_of(nav_state))


def nav_state_modes(nav_state: int, armed: bool) -> tuple[int, int]:
    """(base_mode, custom_mode) of a HEARTBEAT for this nav_state, exactly as PX4 sets them."""
    main, sub, flags = _NAV_TABLE.get(int(nav_state), (0, 0, 0))
    base = mav.MODE_FLAG_CUSTOM_MODE_ENABLED | flags | (mav.MODE_FLAG_SAFETY_ARMED if armed else 0)
    return base, custom_mode(main, sub) if main else 0


def base_mode_of(nav_state: int, armed: bool) -> int:
    return nav_state_modes(nav_state, armed)[0]


def system_status(armed: bool, failsafe: bool) -> int:
    """MAV_STATE: STANDBY disarmed, ACTIVE armed, CRITICAL armed in failsafe."""
    if not armed:
        return mav.STATE_STANDBY
    return mav.STATE_CRITICAL if failsafe else mav.STATE_ACTIVE


# ---- decoding (DO_SET_MODE / SET_MODE, names) -------------------------------------------
def nav_state_from_main_sub(main: int, sub: int) -> NavState | None:
    """None for main/sub pairs we do not implement (ALTCTL, ACRO, AUTO.FOLLOW_TARGET ...)."""
    if main in (mav.MAIN_POSCTL, mav.MAIN_OFFBOARD, mav.MAIN_MANUAL):
        sub = 0 if main != mav.MAIN_POSCTL or sub == 0 else sub  # OFFBOARD/MANUAL ignore sub
    return _FROM_MAIN_SUB.get((int(main), int(sub)))


def nav_state_from_custom(cm: int) -> NavState | None:
    return nav_state_from_main_sub(*split_custom_mode(cm))


def mode_name(nav_state: int) -> str:
    """The commander's name of a nav_state (AUTO.MISSION ...), for operator messages."""
    try:
        return MODE_NAMES[NavState(nav_state)]
    except ValueError:
        return f"nav_state {nav_state}"


def custom_mode_name(cm: int) -> str:
    """The name a ground station shows for a HEARTBEAT custom_mode (MISSION, LOITER ...)."""
    return _CANONICAL.get(split_custom_mode(cm), "UNKNOWN")


def parse_mode_name(name: str) -> tuple[int, int]:
    """(main, sub) for a PX4 mode name (case-insensitive; AUTO.X and X both work)."""
    key = name.strip().upper()
    if key.startswith("AUTO."):
        key = key[5:]
    if key == "POSITION":
        key = "POSCTL"
    if key not in CUSTOM_MODE_NAMES:
        raise ValueError(f"unknown mode {name!r}: use one of {', '.join(sorted(CUSTOM_MODE_NAMES))}")
    return CUSTOM_MODE_NAMES[key]
