"""Preflight (arming) checks and mode requirements, as PX4's HealthAndArmingChecks in small.

Each failing check yields one reason; the commander reports them as
"Preflight Fail: <reason>" and drives SYS_STATUS PREARM_CHECK from `not reasons`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flightstack.lib.commander.modes import mode_name
from flightstack.topics import NavState, OffboardSetpoint


@dataclass(frozen=True)
class VehicleReadiness:
    """What the checks look at, gathered by the commander each cycle."""

    estimator_converged: bool = False
    attitude_valid: bool = False
    position_valid: bool = False
    gps_fix: int = 0
    home_valid: bool = False
    battery_remaining: float | None = None  # None: no battery status published
    motor_failure_mask: int = 0
    mission_valid: bool = False
    gcs_connected: bool = False
    inside_geofence: bool = True
    offboard_available: bool = False
    manual_control_available: bool = False


@dataclass(frozen=True)
class PreflightParams:
    com_arm_bat_min: float = 0.15
    nav_dll_act: int = 0
    gf_action: int = 2


def offboard_available(sp: OffboardSetpoint | None, now_us: int, com_of_loss_t: float, position_valid: bool,
                       velocity_valid: bool) -> bool:
    """PX4's offboardCheck: the latest setpoint is younger than COM_OF_LOSS_T and the estimate
    it needs is valid. One setpoint is enough: no stream of proof of life before the switch."""
    if sp is None or now_us >= sp.timestamp_us + com_of_loss_t * 1e6:
        return False
    if np.any(np.isfinite(sp.p_N)):
        return position_valid
    if np.any(np.isfinite(sp.v_N)):
        return velocity_valid
    return True


def mode_requirement_failure(mode: NavState, r: VehicleReadiness) -> str | None:
    """Why `mode` cannot be entered now, or None (PX4 ModeUtil mode requirements)."""
    mode = NavState(mode)
    if mode == NavState.MANUAL:
        return "mode not supported on this vehicle"
    if not r.attitude_valid:
        return "no attitude estimate"
    if not r.position_valid:
        return "no position estimate"
    if mode == NavState.AUTO_RTL and not r.home_valid:
        return "no home position"
    if mode == NavState.AUTO_MISSION and not r.mission_valid:
        return "no valid mission"
    if mode == NavState.POSCTL and not r.manual_control_available:
        return "no manual control input"
    if mode == NavState.OFFBOARD and not r.offboard_available:
        return "no offboard signal (no setpoint within COM_OF_LOSS_T)"
    return None


def preflight_failures(mode: NavState, r: VehicleReadiness, p: PreflightParams) -> list[str]:
    reasons: list[str] = []
    if not r.estimator_converged:
        reasons.append("estimator not converged")
    if r.gps_fix < 3:
        reasons.append(f"GPS fix too low (fix type {r.gps_fix}, need 3-D)")
    if not (r.home_valid or r.position_valid):
        reasons.append("home position not set")
    if r.battery_remaining is not None and r.battery_remaining < p.com_arm_bat_min:
        reasons.append(f"low battery ({r.battery_remaining * 100:.0f}% < COM_ARM_BAT_MIN "
                       f"{p.com_arm_bat_min * 100:.0f}%)")
    if r.motor_failure_mask:
        motors = ", ".join(str(i + 1) for i in range(32) if r.motor_failure_mask >> i & 1)
        reasons.append(f"Motor failure detected (motor {motors})")
    if p.nav_dll_act != 0 and not r.gcs_connected:
        reasons.append("No connection to the ground control station")
    if p.gf_action != 0 and not r.inside_geofence:
        reasons.append("vehicle outside geofence")
    mode = NavState(mode)
    if mode in (NavState.AUTO_RTL, NavState.AUTO_LAND):
        reasons.append(f"arming not possible in {mode_name(mode)}")
    elif mode == NavState.AUTO_MISSION and not r.mission_valid:
        reasons.append("no valid mission")
    elif mode == NavState.POSCTL and not r.manual_control_available:
        reasons.append("no manual control input")
    elif mode == NavState.OFFBOARD and not r.offboard_available:
        reasons.append("no offboard signal")
    elif mode == NavState.MANUAL:
        reasons.append("MANUAL mode not supported")
    return reasons
