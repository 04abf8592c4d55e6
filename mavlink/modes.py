"""PX4's mode encoding: nav_state -> HEARTBEAT base_mode / custom_mode, and mode names.

custom_mode = main_mode << 16 | sub_mode << 24 (px4_custom_mode.h). base_mode as PX4's
get_mavlink_mode_state(): CUSTOM_MODE_ENABLED always, SAFETY_ARMED when armed,
MANUAL_INPUT (+ STABILIZE on a multicopter) for the manual modes, AUTO|GUIDED|STABILIZE for
the auto modes and offboard. pymavlink/MAVProxy decode mode names from exactly these.
"""
from __future__ import annotations

# base_mode flags (MAV_MODE_FLAG)
CUSTOM_MODE_ENABLED = 1
TEST_ENABLED = 2
AUTO_ENABLED = 4
GUIDED_ENABLED = 8
STABILIZE_ENABLED = 16
HIL_ENABLED = 32
MANUAL_INPUT_ENABLED = 64
SAFETY_ARMED = 128
AUTO_FLAGS = AUTO_ENABLED | GUIDED_ENABLED | STABILIZE_ENABLED

# PX4 main modes
MAIN_MANUAL, MAIN_ALTCTL, MAIN_POSCTL, MAIN_AUTO, MAIN_ACRO, MAIN_OFFBOARD, MAIN_STABILIZED = 1, 2, 3, 4, 5, 6, 7
# AUTO sub modes
SUB_READY, SUB_TAKEOFF, SUB_LOITER, SUB_MISSION, SUB_RTL, SUB_LAND = 1, 2, 3, 4, 5, 6
SUB_FOLLOW_TARGET, SUB_PRECLAND = 8, 9
SUB_POSCTL_ORBIT = 1

# PX4 vehicle_status.nav_state numbering (VehicleStatus.msg)
NAV_MANUAL, NAV_ALTCTL, NAV_POSCTL, NAV_AUTO_MISSION, NAV_AUTO_LOITER, NAV_AUTO_RTL = 0, 1, 2, 3, 4, 5
NAV_ACRO, NAV_DESCEND, NAV_TERMINATION, NAV_OFFBOARD, NAV_STAB = 10, 12, 13, 14, 15
NAV_AUTO_TAKEOFF, NAV_AUTO_LAND, NAV_AUTO_FOLLOW_TARGET, NAV_AUTO_PRECLAND, NAV_ORBIT = 17, 18, 19, 20, 21

# nav_state -> (main, sub, base flags besides CUSTOM_MODE_ENABLED / SAFETY_ARMED), for a multicopter.
_NAV_TABLE: dict[int, tuple[int, int, int]] = {
    NAV_MANUAL: (MAIN_MANUAL, 0, MANUAL_INPUT_ENABLED | STABILIZE_ENABLED),
    NAV_ACRO: (MAIN_ACRO, 0, MANUAL_INPUT_ENABLED),
    NAV_STAB: (MAIN_STABILIZED, 0, MANUAL_INPUT_ENABLED | STABILIZE_ENABLED),
    NAV_ALTCTL: (MAIN_ALTCTL, 0, MANUAL_INPUT_ENABLED | STABILIZE_ENABLED),
    NAV_POSCTL: (MAIN_POSCTL, 0, MANUAL_INPUT_ENABLED | STABILIZE_ENABLED),
    NAV_ORBIT: (MAIN_POSCTL, SUB_POSCTL_ORBIT, AUTO_FLAGS),
    NAV_AUTO_TAKEOFF: (MAIN_AUTO, SUB_TAKEOFF, AUTO_FLAGS),
    NAV_AUTO_MISSION: (MAIN_AUTO, SUB_MISSION, AUTO_FLAGS),
    NAV_AUTO_LOITER: (MAIN_AUTO, SUB_LOITER, AUTO_FLAGS),
    NAV_AUTO_FOLLOW_TARGET: (MAIN_AUTO, SUB_FOLLOW_TARGET, AUTO_FLAGS),
    NAV_AUTO_PRECLAND: (MAIN_AUTO, SUB_PRECLAND, AUTO_FLAGS),
    NAV_AUTO_RTL: (MAIN_AUTO, SUB_RTL, AUTO_FLAGS),
    NAV_AUTO_LAND: (MAIN_AUTO, SUB_LAND, AUTO_FLAGS),
    NAV_DESCEND: (MAIN_AUTO, SUB_LAND, AUTO_FLAGS),  # PX4 reports DESCEND as AUTO.LAND
    NAV_TERMINATION: (MAIN_MANUAL, 0, MANUAL_INPUT_ENABLED),
    NAV_OFFBOARD: (MAIN_OFFBOARD, 0, AUTO_FLAGS),
}

# Names as PX4 / pymavlink / MAVProxy spell them -> (main, sub).
MODE_NAMES: dict[str, tuple[int, int]] = {
    "MANUAL": (MAIN_MANUAL, 0),
    "STABILIZED": (MAIN_STABILIZED, 0),
    "ACRO": (MAIN_ACRO, 0),
    "ALTCTL": (MAIN_ALTCTL, 0),
    "POSCTL": (MAIN_POSCTL, 0),
    "LOITER": (MAIN_AUTO, SUB_LOITER),
    "HOLD": (MAIN_AUTO, SUB_LOITER),
    "MISSION": (MAIN_AUTO, SUB_MISSION),
    "RTL": (MAIN_AUTO, SUB_RTL),
    "LAND": (MAIN_AUTO, SUB_LAND),
    "TAKEOFF": (MAIN_AUTO, SUB_TAKEOFF),
    "OFFBOARD": (MAIN_OFFBOARD, 0),
}
_CANONICAL = {v: k for k, v in MODE_NAMES.items() if k != "HOLD"}
_CANONICAL[(MAIN_POSCTL, SUB_POSCTL_ORBIT)] = "ORBIT"
_CANONICAL[(MAIN_AUTO, SUB_READY)] = "READY"
_CANONICAL[(MAIN_AUTO, SUB_FOLLOW_TARGET)] = "FOLLOWME"
_CANONICAL[(MAIN_AUTO, SUB_PRECLAND)] = "PRECLAND"


def custom_mode(main: int, sub: int = 0) -> int:
    return (int(main) & 0xFF) << 16 | (int(sub) & 0xFF) << 24


def split_custom_mode(cm: int) -> tuple[int, int]:
    return (int(cm) >> 16) & 0xFF, (int(cm) >> 24) & 0xFF


def nav_state_modes(nav_state: int, armed: bool) -> tuple[int, int]:
    """(base_mode, custom_mode) of a HEARTBEAT for this nav_state, exactly as PX4 sets them."""
    main, sub, flags = _NAV_TABLE.get(int(nav_state), (0, 0, 0))
    base = CUSTOM_MODE_ENABLED | flags | (SAFETY_ARMED if armed else 0)
    return base, custom_mode(main, sub) if main else 0


def mode_name(cm: int) -> str:
    return _CANONICAL.get(split_custom_mode(cm), "UNKNOWN")


def parse_mode_name(name: str) -> tuple[int, int]:
    """(main, sub) for a PX4 mode name (case-insensitive; AUTO.X and X both work)."""
    key = name.strip().upper()
    if key.startswith("AUTO."):
        key = key[5:]
    if key == "POSITION":
        key = "POSCTL"
    if key not in MODE_NAMES:
        raise ValueError(f"unknown mode {name!r}: use one of {', '.join(sorted(MODE_NAMES))}")
    return MODE_NAMES[key]


def system_status(armed: bool, failsafe: bool) -> int:
    """MAV_STATE: STANDBY 3 disarmed, ACTIVE 4 armed, CRITICAL 5 armed in failsafe."""
    if not armed:
        return 3
    return 5 if failsafe else 4
