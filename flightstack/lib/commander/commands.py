"""The commander's answer to each VehicleCommand: arm / disarm, modes, take-off, land, RTL,
mission start and current item, reposition, speed, home, failure injection, termination.
A retransmission (same command, source and parameters, higher confirmation, within 5 s)
gets the first answer again without being executed twice. Every command gets exactly one
VehicleCommandAck; what the navigator carries out goes on as a NavigatorCommand.

Mixed into `Commander` (it uses the commander's state: armed, user_mode, home ...)."""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

from flightstack import mav_enums as mav
from flightstack.lib.commander.modes import mode_name, nav_state_from_main_sub
from flightstack.lib.commander.preflight import VehicleReadiness, mode_requirement_failure, preflight_failures
from flightstack.lib.failure_injection import decode as decode_failure
from flightstack.topics import FailureInjection, NavigatorCommand, NavState, VehicleCommand, VehicleCommandAck

if TYPE_CHECKING:
    from flightstack.lib.commander.commander import CommanderInputs, CommanderOutputs

DUPLICATE_WINDOW_US = 5_000_000
MAVLINK_LAYER_COMMANDS = (mav.REQUEST_MESSAGE, mav.SET_MESSAGE_INTERVAL)


def _same_params(a: VehicleCommand, b: VehicleCommand) -> bool:
    pa = (a.param1, a.param2, a.param3, a.param4, a.param5, a.param6, a.param7)
    pb = (b.param1, b.param2, b.param3, b.param4, b.param5, b.param6, b.param7)
    return all(x == y or (math.isnan(x) and math.isnan(y)) for x, y in zip(pa, pb))


def _finite(*v: float) -> bool:
    return all(math.isfinite(x) for x in v)


class CommandHandling:
    def _handle(self, now_us: int, cmd: VehicleCommand, r: VehicleReadiness, inp: CommanderInputs,
                out: CommanderOutputs) -> None:
        if cmd.command in MAVLINK_LAYER_COMMANDS:
            return
        key = (cmd.command, cmd.source_system, cmd.source_component)
        prev = self._recent.get(key)
        if (prev is not None and cmd.confirmation > prev[0].confirmation and _same_params(cmd, prev[0])
                and now_us - prev[1] <= DUPLICATE_WINDOW_US):
            result = prev[2]  # a retransmission of a command we already executed: same answer
        else:
            result = self._execute(now_us, cmd, r, inp, out)
        self._recent[key] = (cmd, now_us, result)
        out.acks.append(VehicleCommandAck(now_us, cmd.command, result, cmd.source_system, cmd.source_component))

    def _forward(self, now_us: int, cmd: VehicleCommand, out: CommanderOutputs) -> None:
        out.nav_commands.append(NavigatorCommand(now_us, cmd.command, cmd.param1, cmd.param2, cmd.param3,
                                                 cmd.param4, cmd.param5, cmd.param6, cmd.param7, cmd.frame))

    def _request_mode(self, now_us: int, target: NavState, r: VehicleReadiness, out: CommanderOutputs) -> int:
        if target == self.user_mode == self.nav_state:
            return mav.RESULT_ACCEPTED
        why = mode_requirement_failure(target, r)
        if why is not None:
            self._text(out, now_us, f"Switching to {mode_name(target)} is currently not possible: {why}",
                       mav.SEVERITY_CRITICAL)
            return mav.RESULT_TEMPORARILY_REJECTED
        if target != self.nav_state:
            self._user_change = True
        self.user_mode = target
        return mav.RESULT_ACCEPTED

    def _execute(self, now_us: int, cmd: VehicleCommand, r: VehicleReadiness, inp: CommanderInputs,
                 out: CommanderOutputs) -> int:
        c = cmd.command
        if c == mav.COMPONENT_ARM_DISARM:
            return self._cmd_arm(now_us, cmd, r, inp, out)
        if c == mav.DO_SET_MODE:
            return self._cmd_set_mode(now_us, cmd, r, out)
        if c in (mav.NAV_TAKEOFF, mav.NAV_LAND, mav.NAV_RETURN_TO_LAUNCH, mav.MISSION_START):
            target = {mav.NAV_TAKEOFF: NavState.AUTO_TAKEOFF, mav.NAV_LAND: NavState.AUTO_LAND,
                      mav.NAV_RETURN_TO_LAUNCH: NavState.AUTO_RTL, mav.MISSION_START: NavState.AUTO_MISSION}[c]
            if c == mav.NAV_TAKEOFF and _finite(cmd.param7) and not -1000 < cmd.param7 < 10000:
                return mav.RESULT_DENIED
            res = self._request_mode(now_us, target, r, out)
            if res == mav.RESULT_ACCEPTED:
                self._forward(now_us, cmd, out)
            return res
        if c == mav.DO_REPOSITION:
            return self._cmd_reposition(now_us, cmd, r, out)
        if c == mav.DO_CHANGE_SPEED:
            s = cmd.param2
            if not (_finite(s) and (s > 0 or s in (-1.0, -2.0))):
                return mav.RESULT_DENIED
            self._forward(now_us, cmd, out)
            return mav.RESULT_ACCEPTED
        if c == mav.DO_SET_HOME:
            return self._cmd_set_home(now_us, cmd, inp, r, out)
        if c == mav.DO_SET_MISSION_CURRENT:
            mr = inp.mission_result
            total = mr.seq_total if mr is not None else 0
            seq = cmd.param1
            if not _finite(seq) or seq != int(seq) or not (-1 <= seq < total):
                self._text(out, now_us, f"Mission current {seq} refused: mission has {total} items",
                           mav.SEVERITY_WARNING)
                return mav.RESULT_DENIED
            self._forward(now_us, cmd, out)
            return mav.RESULT_ACCEPTED
        if c == mav.INJECT_FAILURE:
            return self._cmd_inject_failure(now_us, cmd, out)
        if c == mav.DO_FLIGHTTERMINATION:
            if _finite(cmd.param1) and cmd.param1 >= 0.5:
                self._disarm(now_us, out, "Flight termination by command", mav.SEVERITY_EMERGENCY)
            return mav.RESULT_ACCEPTED
        return mav.RESULT_UNSUPPORTED

    def _cmd_arm(self, now_us, cmd, r, inp, out) -> int:
        force = _finite(cmd.param2) and round(cmd.param2) == mav.ARM_FORCE_MAGIC
        if not _finite(cmd.param1) or cmd.param1 not in (0.0, 1.0):
            return mav.RESULT_DENIED
        if cmd.param1 == 1.0:
            if self.armed:
                return mav.RESULT_ACCEPTED
            reasons = [] if force else preflight_failures(self.user_mode, r, self.p.preflight)
            if reasons:
                for why in reasons:
                    self._text(out, now_us, f"Preflight Fail: {why}", mav.SEVERITY_CRITICAL)
                return mav.RESULT_TEMPORARILY_REJECTED
            self._arm(now_us, out, inp.state, r)
            return mav.RESULT_ACCEPTED
        if not self.armed:
            return mav.RESULT_ACCEPTED
        if not self._landed and not force:
            self._text(out, now_us, "Disarming denied: not landed", mav.SEVERITY_CRITICAL)
            return mav.RESULT_DENIED
        self._disarm(now_us, out, "Disarmed by external command" + (" (forced)" if force else ""),
                     mav.SEVERITY_WARNING if force else mav.SEVERITY_INFO)
        return mav.RESULT_ACCEPTED

    def _cmd_set_mode(self, now_us, cmd, r, out) -> int:
        if not _finite(cmd.param1):
            return mav.RESULT_DENIED
        base = int(cmd.param1)
        if base & mav.MODE_FLAG_CUSTOM_MODE_ENABLED:
            main = int(cmd.param2) if _finite(cmd.param2) else 0
            sub = int(cmd.param3) if _finite(cmd.param3) else 0
            target = nav_state_from_main_sub(main, sub)
        elif base & mav.MODE_FLAG_AUTO_ENABLED:
            target, main, sub = NavState.AUTO_MISSION, mav.MAIN_AUTO, mav.SUB_AUTO_MISSION
        elif base & (mav.MODE_FLAG_GUIDED_ENABLED | mav.MODE_FLAG_MANUAL_INPUT_ENABLED):
            target, main, sub = NavState.POSCTL, mav.MAIN_POSCTL, 0
        else:
            target, main, sub = None, 0, 0
        if target is None or target == NavState.MANUAL:
            self._text(out, now_us, f"Mode main {main} sub {sub} not supported", mav.SEVERITY_WARNING)
            return mav.RESULT_DENIED
        return self._request_mode(now_us, target, r, out)

    def _cmd_reposition(self, now_us, cmd, r, out) -> int:
        flags = int(cmd.param2) if _finite(cmd.param2) else 0
        if flags & ~1:
            return mav.RESULT_DENIED
        lat, lon = cmd.param5, cmd.param6
        if _finite(lat) != _finite(lon) or (_finite(lat) and not (-90 <= lat <= 90 and -180 <= lon <= 180)):
            return mav.RESULT_DENIED
        if not self.armed or self._landed:
            self._text(out, now_us, "Reposition not possible on the ground", mav.SEVERITY_WARNING)
            return mav.RESULT_TEMPORARILY_REJECTED
        if flags & 1:
            res = self._request_mode(now_us, NavState.AUTO_LOITER, r, out)
            if res != mav.RESULT_ACCEPTED:
                return res
        self._forward(now_us, cmd, out)
        return mav.RESULT_ACCEPTED

    def _cmd_set_home(self, now_us, cmd, inp, r, out) -> int:
        if _finite(cmd.param1) and cmd.param1 >= 0.5:
            if not r.position_valid or inp.state is None:
                return mav.RESULT_TEMPORARILY_REJECTED
            self._set_home_from_state(now_us, inp.state)
            self._home_manual = True
        else:
            lat, lon, alt = cmd.param5, cmd.param6, cmd.param7
            if not (_finite(lat, lon, alt) and -90 <= lat <= 90 and -180 <= lon <= 180 and -1000 < alt < 10000):
                return mav.RESULT_DENIED
            self._set_home_geo(now_us, lat, lon, alt)
        self._text(out, now_us, f"Home position set: {self.home.lat_deg:.7f}, {self.home.lon_deg:.7f}, "
                                f"{self.home.alt_m:.1f} m", mav.SEVERITY_INFO)
        return mav.RESULT_ACCEPTED

    def _cmd_inject_failure(self, now_us, cmd, out) -> int:
        if self.p.sys_failure_en == 0:
            self._text(out, now_us, "Failure injection disabled (SYS_FAILURE_EN = 0)", mav.SEVERITY_WARNING)
            return mav.RESULT_DENIED
        if not _finite(cmd.param1, cmd.param2):
            return mav.RESULT_DENIED
        unit, ftype = int(cmd.param1), int(cmd.param2)
        inst = int(cmd.param3) if _finite(cmd.param3) else 0
        p5 = self.p.fail_slow_loss if math.isnan(cmd.param5) else float(cmd.param5)  # MAVSDK sends no param5
        failure = decode_failure(unit, ftype, inst, p5, self.n_motors)
        if isinstance(failure, int):
            return failure
        out.failures.append(FailureInjection(now_us, unit, ftype, inst, failure.fraction))
        self._text(out, now_us, f"Failure injected: {failure.describe()}", mav.SEVERITY_WARNING)
        return mav.RESULT_ACCEPTED
