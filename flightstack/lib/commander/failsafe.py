"""PX4's failsafe framework (commander/failsafe/framework.cpp) as a pure state machine.

Each trigger is a *check*: a condition (bool) plus ActionOptions (action, clear condition,
whether a user mode change takes over, whether it goes through the hold delay). Every update:

* a check becomes active when its condition turns true (unless the user took over while the
  condition stayed true: it re-arms only once the condition clears);
* it stops being active per its clear condition: WHEN_CONDITION_CLEARS (condition false),
  ON_MODE_CHANGE_OR_DISARM (user mode change or disarm), ON_DISARM, NEVER (disarm only);
* a user mode change takes over any active check that allows it;
* the most severe active action wins (FailsafeAction is ordered);
* RTL and LAND first hold for COM_FAIL_ACT_T seconds (in air, from the start of a failsafe
  episode) so the user can take over; HOLD/WARN are immediate, DISARM/TERMINATE never wait.

`failsafe_checks()` turns PX4 parameters and trigger flags into checks, as failsafe.cpp does.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

from flightstack import mav_enums as mav
from flightstack.topics import FailsafeAction

A = FailsafeAction
CBRK_FLIGHTTERM_DISABLED = 121212


class ClearCondition(IntEnum):
    WHEN_CONDITION_CLEARS = 0
    ON_MODE_CHANGE_OR_DISARM = 1
    ON_DISARM = 2
    NEVER = 3


@dataclass(frozen=True)
class ActionOptions:
    action: FailsafeAction = A.NONE
    clear: ClearCondition = ClearCondition.WHEN_CONDITION_CLEARS
    user_takeover: bool = True
    delayed: bool = True  # RTL/LAND wait COM_FAIL_ACT_T in hold first


@dataclass(frozen=True)
class Check:
    name: str  # human-readable cause, used in STATUSTEXT
    condition: bool
    options: ActionOptions


@dataclass
class FailsafeDecision:
    action: FailsafeAction = A.NONE  # what to do now (after the hold delay)
    selected: FailsafeAction = A.NONE  # most severe active action, before the delay
    delay_remaining_s: float = 0.0
    causes: list[str] = field(default_factory=list)
    messages: list[tuple[str, int]] = field(default_factory=list)  # (text, MAV_SEVERITY)


@dataclass
class _CheckState:
    active: bool = False
    suppressed: bool = False  # taken over while the condition held; re-arms when it clears
    options: ActionOptions = ActionOptions()


_ACTION_TEXT = {A.WARN: "warning", A.HOLD: "Hold", A.RTL: "Return", A.LAND: "Land",
                A.DISARM: "Disarm", A.TERMINATE: "Terminate"}


class FailsafeFramework:
    def __init__(self) -> None:
        self._states: dict[str, _CheckState] = {}
        self._episode = False
        self._delay_until_us = 0

    def reset(self) -> None:
        self.__init__()

    def update(self, now_us: int, checks: list[Check], armed: bool, landed: bool,
               user_mode_change: bool, fail_act_t_s: float) -> FailsafeDecision:
        out = FailsafeDecision()
        if not armed:
            self.reset()  # disarm clears every clear condition; nothing acts disarmed
            return out
        for chk in checks:
            st = self._states.setdefault(chk.name, _CheckState())
            opt = chk.options
            if not chk.condition:
                st.suppressed = False
            if st.active:
                st.options = opt if opt.action != A.NONE else st.options
                if user_mode_change and st.options.user_takeover:
                    st.active, st.suppressed = False, chk.condition
                elif not chk.condition and st.options.clear == ClearCondition.WHEN_CONDITION_CLEARS:
                    st.active = False
                if not st.active and st.options.action >= A.HOLD:
                    out.messages.append((f"Failsafe cleared: {chk.name}", mav.SEVERITY_INFO))
            elif chk.condition and not st.suppressed and opt.action != A.NONE:
                st.active, st.options = True, opt
                sev = mav.SEVERITY_WARNING if opt.action <= A.HOLD else mav.SEVERITY_CRITICAL
                text = (f"Warning: {chk.name}" if opt.action == A.WARN
                        else f"Failsafe: {chk.name}, {_ACTION_TEXT[opt.action]}")
                out.messages.append((text, sev))

        active = [(n, s) for n, s in self._states.items() if s.active]
        selected = max((s.options.action for _, s in active), default=A.NONE)
        out.selected = selected
        out.causes = [n for n, s in active if s.options.action == selected and selected != A.NONE]

        if selected < A.HOLD:
            self._episode = False
            out.action = selected
            return out
        if not self._episode:
            self._episode = True
            delay_us = int(max(0.0, fail_act_t_s) * 1e6) if not landed else 0
            self._delay_until_us = now_us + delay_us
            if delay_us and selected in (A.RTL, A.LAND):
                out.messages.append((f"Failsafe: {_ACTION_TEXT[selected]} in {fail_act_t_s:g} s, "
                                     f"switch mode to take over", mav.SEVERITY_WARNING))
        worst_delayed = all(s.options.delayed for _, s in active if s.options.action == selected)
        if selected in (A.RTL, A.LAND) and worst_delayed and now_us < self._delay_until_us:
            out.action = A.HOLD
            out.delay_remaining_s = (self._delay_until_us - now_us) * 1e-6
        else:
            out.action = selected
        return out


# ---------------------------------------------------------------------------------------
# Triggers: PX4 parameter semantics (commander_params.c, failsafe.cpp)
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FailsafeFlags:
    gcs_connection_lost: bool = False
    battery_warning: int = 0  # 0 none, 1 low, 2 critical, 3 emergency
    geofence_breached: bool = False
    motor_failure: bool = False
    attitude_failure: bool = False
    in_takeoff_window: bool = False  # COM_LKDOWN_TKO after takeoff: attitude failure disarms
    estimator_failure: bool = False
    offboard_lost: bool = False
    manual_control_lost: bool = False


@dataclass(frozen=True)
class FailsafeParams:
    nav_dll_act: int = 0
    nav_rcl_act: int = 2
    com_low_bat_act: int = 0
    gf_action: int = 2
    com_act_fail_act: int = 0
    com_obl_rc_act: int = 0
    cbrk_flightterm: int = CBRK_FLIGHTTERM_DISABLED
    com_fail_act_t: float = 5.0


_MC = ClearCondition.ON_MODE_CHANGE_OR_DISARM


def _link_loss_options(value: int) -> ActionOptions:
    """NAV_DLL_ACT / NAV_RCL_ACT: 0 off, 1 Hold, 2 Return, 3 Land, 5 Terminate, 6 Disarm."""
    return {
        1: ActionOptions(A.HOLD),
        2: ActionOptions(A.RTL, _MC),
        3: ActionOptions(A.LAND, _MC),
        5: ActionOptions(A.TERMINATE, ClearCondition.NEVER, user_takeover=False, delayed=False),
        6: ActionOptions(A.DISARM, ClearCondition.ON_DISARM, user_takeover=False, delayed=False),
    }.get(int(value), ActionOptions())


def _battery_options(level: int, com_low_bat_act: int) -> ActionOptions:
    """COM_LOW_BAT_ACT: 0 warn, 1 Return, 2 Land, 3 Return at critical / Land at emergency."""
    if level <= 1 or com_low_bat_act == 0:
        return ActionOptions(A.WARN)
    if com_low_bat_act == 1:
        return ActionOptions(A.RTL, _MC)
    if com_low_bat_act == 2:
        return ActionOptions(A.LAND, _MC)
    return ActionOptions(A.RTL if level == 2 else A.LAND, _MC)


def _geofence_options(gf_action: int) -> ActionOptions:
    """GF_ACTION: 0 none, 1 warn, 2 Hold, 3 Return, 4 Terminate, 5 Land."""
    return {
        1: ActionOptions(A.WARN),
        2: ActionOptions(A.HOLD),
        3: ActionOptions(A.RTL, _MC),
        4: ActionOptions(A.TERMINATE, ClearCondition.NEVER, user_takeover=False, delayed=False),
        5: ActionOptions(A.LAND, _MC),
    }.get(int(gf_action), ActionOptions())


def _motor_failure_options(value: int) -> ActionOptions:
    """COM_ACT_FAIL_ACT: 0 warn, 1 Hold, 2 Land, 3 Return, 4 Terminate (latched until mode change)."""
    return {
        0: ActionOptions(A.WARN, _MC),
        1: ActionOptions(A.HOLD, _MC),
        2: ActionOptions(A.LAND, _MC),
        3: ActionOptions(A.RTL, _MC),
        4: ActionOptions(A.TERMINATE, ClearCondition.NEVER, user_takeover=False, delayed=False),
    }.get(int(value), ActionOptions())


def _offboard_loss_options(value: int) -> ActionOptions:
    """COM_OBL_RC_ACT: 0 Position, 1 Altitude, 2 Manual (all need sticks: Hold without),
    3 Return, 4 Land, 5 Hold."""
    act = {3: A.RTL, 4: A.LAND}.get(int(value), A.HOLD)
    return ActionOptions(act, _MC, delayed=False)


def failsafe_checks(flags: FailsafeFlags, p: FailsafeParams) -> list[Check]:
    b = flags.battery_warning
    if flags.in_takeoff_window:
        att = ActionOptions(A.DISARM, ClearCondition.ON_DISARM, user_takeover=False, delayed=False)
    elif p.cbrk_flightterm != CBRK_FLIGHTTERM_DISABLED:
        att = ActionOptions(A.TERMINATE, ClearCondition.NEVER, user_takeover=False, delayed=False)
    else:
        att = ActionOptions(A.WARN)
    return [
        Check("no connection to the ground control station", flags.gcs_connection_lost,
              _link_loss_options(p.nav_dll_act)),
        Check("manual control lost", flags.manual_control_lost, _link_loss_options(p.nav_rcl_act)),
        Check("low battery", b >= 1, _battery_options(1, p.com_low_bat_act)),
        Check("critical battery", b >= 2, _battery_options(2, p.com_low_bat_act)),
        Check("emergency battery", b >= 3, _battery_options(3, p.com_low_bat_act)),
        Check("geofence breached", flags.geofence_breached, _geofence_options(p.gf_action)),
        Check("motor failure detected", flags.motor_failure, _motor_failure_options(p.com_act_fail_act)),
        Check("attitude failure", flags.attitude_failure, att),
        Check("estimator failure", flags.estimator_failure,
              ActionOptions(A.LAND, user_takeover=False, delayed=False)),
        Check("offboard signal lost", flags.offboard_lost, _offboard_loss_options(p.com_obl_rc_act)),
    ]
