"""The commander core: arming state machine, mode state machine, failsafe application, land
detection and auto-disarm, home, and the one answer (VehicleCommandAck) to every command.

Pure: `Commander.step(now_us, CommanderInputs) -> CommanderOutputs`; the module wrapper only
gathers topics. Time is simulated time throughout: in lockstep SITL the MAVLink edge stamps
GcsHeartbeat / OffboardSetpoint / ManualControl with simulated time. A ground station sends
its heartbeat once a second of *wall* time: when the simulation lags the wall clock those
arrive more often per simulated second (no false loss); when it runs faster (SIM_SPEED > 1)
they arrive SIM_SPEED simulated seconds apart, so the data-link timeout is COM_DL_LOSS_T x
SIM_SPEED of simulated time, as PX4 scales its SITL timeouts by the speed factor.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from flightstack import mav_enums as mav
from flightstack.lib.commander.failsafe import (FailsafeFlags, FailsafeFramework, FailsafeParams,
                                                failsafe_checks)
from flightstack.lib.commander.land_detector import (LandDetector, LandDetectorInput,
                                                     LandDetectorParams)
from flightstack.lib.commander.modes import mode_name, nav_state_from_main_sub
from flightstack.lib.commander.preflight import (PreflightParams, VehicleReadiness, mode_requirement_failure,
                                                 offboard_available, preflight_failures)
from flightstack.lib.failure_injection import decode as decode_failure
from flightstack.lib.geo import LocalProjection
from flightstack.lib.navigator.geofence import Geofence
from flightstack.model.m4 import N_ROTORS
from flightstack.topics import (ActuatorMotors, ArmingState, BatteryStatus, EstimatorStatus,
                                FailsafeAction, FailureDetectorStatus, FailureInjection,
                                GcsHeartbeat, HomePosition, LandedState, ManualControl,
                                MissionResult, NavigatorCommand, NavigatorStatus, NavState,
                                OffboardSetpoint, SensorGps, SetpointType, StatusText,
                                VehicleCommand, VehicleCommandAck, VehicleLandDetected,
                                VehicleState, VehicleStatus)

A = FailsafeAction
DUPLICATE_WINDOW_US = 5_000_000
STATE_TIMEOUT_US = 1_000_000  # VehicleState / EstimatorStatus older than this are invalid
MAVLINK_LAYER_COMMANDS = (mav.REQUEST_MESSAGE, mav.SET_MESSAGE_INTERVAL)


@dataclass(frozen=True)
class CommanderParams:
    failsafe: FailsafeParams = FailsafeParams()
    preflight: PreflightParams = PreflightParams()
    land: LandDetectorParams = LandDetectorParams()
    com_dl_loss_t: float = 10.0
    sim_speed: float = 1.0  # asked simulated seconds per wall second (0: as fast as possible)
    com_of_loss_t: float = 1.0
    com_rc_loss_t: float = 0.5
    com_disarm_land: float = 2.0
    com_disarm_prflt: float = 10.0
    com_lkdown_tko: float = 3.0
    bat_low_thr: float = 0.15
    bat_crit_thr: float = 0.07
    bat_emergen_thr: float = 0.05
    gf_max_hor_dist: float = 0.0
    gf_max_ver_dist: float = 0.0
    sys_failure_en: int = 0
    fail_slow_loss: float = 0.5

    @classmethod
    def from_store(cls, store) -> "CommanderParams":
        g = store.get
        return cls(
            failsafe=FailsafeParams(nav_dll_act=int(g("NAV_DLL_ACT")), nav_rcl_act=int(g("NAV_RCL_ACT")),
                                    com_low_bat_act=int(g("COM_LOW_BAT_ACT")), gf_action=int(g("GF_ACTION")),
                                    com_act_fail_act=int(g("COM_ACT_FAIL_ACT")),
                                    com_obl_rc_act=int(g("COM_OBL_RC_ACT")),
                                    cbrk_flightterm=int(g("CBRK_FLIGHTTERM")),
                                    com_fail_act_t=float(g("COM_FAIL_ACT_T"))),
            preflight=PreflightParams(com_arm_bat_min=float(g("COM_ARM_BAT_MIN")),
                                      nav_dll_act=int(g("NAV_DLL_ACT")), gf_action=int(g("GF_ACTION"))),
            land=LandDetectorParams(z_vel_max=float(g("LNDMC_Z_VEL_MAX")), xy_vel_max=float(g("LNDMC_XY_VEL_MAX")),
                                    rot_max_rad_s=math.radians(float(g("LNDMC_ROT_MAX"))),
                                    trig_time_s=float(g("LNDMC_TRIG_TIME")),
                                    low_thrust_ratio=float(g("LNDMC_LOW_T_THR"))),
            com_dl_loss_t=float(g("COM_DL_LOSS_T")), sim_speed=float(g("SIM_SPEED")), com_of_loss_t=float(g("COM_OF_LOSS_T")),
            com_rc_loss_t=float(g("COM_RC_LOSS_T")), com_disarm_land=float(g("COM_DISARM_LAND")),
            com_disarm_prflt=float(g("COM_DISARM_PRFLT")), com_lkdown_tko=float(g("COM_LKDOWN_TKO")),
            bat_low_thr=float(g("BAT_LOW_THR")), bat_crit_thr=float(g("BAT_CRIT_THR")),
            bat_emergen_thr=float(g("BAT_EMERGEN_THR")), gf_max_hor_dist=float(g("GF_MAX_HOR_DIST")),
            gf_max_ver_dist=float(g("GF_MAX_VER_DIST")), sys_failure_en=int(g("SYS_FAILURE_EN")),
            fail_slow_loss=float(g("M4_FAIL_SLOW_FR")),
        )


@dataclass(frozen=True)
class CommanderInputs:
    commands: tuple[VehicleCommand, ...] = ()
    state: VehicleState | None = None
    estimator: EstimatorStatus | None = None
    gps: SensorGps | None = None  # fix type when no EstimatorStatus is published (truth state)
    battery: BatteryStatus | None = None
    failure_detector: FailureDetectorStatus | None = None
    motors: ActuatorMotors | None = None
    navigator: NavigatorStatus | None = None
    mission_result: MissionResult | None = None
    gcs_heartbeat: GcsHeartbeat | None = None
    offboard_setpoints: tuple[OffboardSetpoint, ...] = ()
    manual_control: ManualControl | None = None


@dataclass
class CommanderOutputs:
    status: VehicleStatus
    land: VehicleLandDetected
    acks: list[VehicleCommandAck] = field(default_factory=list)
    texts: list[StatusText] = field(default_factory=list)
    nav_commands: list[NavigatorCommand] = field(default_factory=list)
    failures: list[FailureInjection] = field(default_factory=list)
    home: HomePosition | None = None  # set when home changed this step


def _same_params(a: VehicleCommand, b: VehicleCommand) -> bool:
    pa = (a.param1, a.param2, a.param3, a.param4, a.param5, a.param6, a.param7)
    pb = (b.param1, b.param2, b.param3, b.param4, b.param5, b.param6, b.param7)
    return all(x == y or (math.isnan(x) and math.isnan(y)) for x, y in zip(pa, pb))


def _finite(*v: float) -> bool:
    return all(math.isfinite(x) for x in v)


class Commander:
    def __init__(self, params: CommanderParams | None, weight_N: float, n_motors: int = N_ROTORS,
                 origin: LocalProjection | None = None):
        """weight_N and n_motors come from the vehicle model (thrust checks, INJECT_FAILURE)."""
        self.p = params or CommanderParams()
        self.weight_N = weight_N
        self.n_motors = n_motors
        self.origin = origin or LocalProjection()
        self.armed = False
        self.armed_time_us = 0
        self.takeoff_time_us = 0
        self.user_mode = NavState.AUTO_LOITER
        self.nav_state = NavState.AUTO_LOITER
        self.home: HomePosition | None = None
        self._home_manual = False
        self._have_taken_off = False
        self._landed_since_us: int | None = 0
        self._failsafe = FailsafeFramework()
        self._decision_action = A.NONE
        self._land = LandDetector(self.p.land)
        self._geofence = Geofence(projection=self.origin)
        self._gcs_last_us: int | None = None
        self._of_last: OffboardSetpoint | None = None
        self._mc_last_us: int | None = None
        self._battery_level = 0
        self._estimator_was_ok = False
        self._recent: dict[tuple[int, int, int], tuple[VehicleCommand, int, int]] = {}
        self._landed = True

    # ---- configuration ------------------------------------------------------------------
    def set_params(self, params: CommanderParams) -> None:
        self.p = params
        self._land.set_params(params.land)

    def set_fence(self, items) -> None:
        """FENCE plan items (already validated at upload)."""
        self._geofence.set_fence(items)

    # ---- readiness ----------------------------------------------------------------------
    def _readiness(self, now_us: int, inp: CommanderInputs) -> VehicleReadiness:
        st, est = inp.state, inp.estimator
        # A silent estimator is a failed one: stale outputs count as invalid.
        if st is not None and now_us - st.timestamp_us > STATE_TIMEOUT_US:
            st = None
        if est is not None and now_us - est.timestamp_us > STATE_TIMEOUT_US:
            est = EstimatorStatus(est.timestamp_us)
        if est is not None:
            converged, att = est.converged, est.attitude_valid
            pos = est.position_valid and est.height_valid
            vel = est.velocity_valid
            fix = est.gps_fix
        else:  # truth-state runs publish no EstimatorStatus: trust the state's own flags
            converged = att = pos = vel = st is not None
            fix = inp.gps.fix_type if inp.gps is not None else (3 if st is not None else 0)
        if st is not None:
            att, pos, vel = att and st.attitude_valid, pos and st.position_valid, vel and st.velocity_valid
        else:
            att = pos = vel = False
        self._vel_valid = vel
        inside = True
        if pos and st is not None:
            home_p = self.home.p_N if self.home is not None else None
            inside = self._geofence.breach(st.p_N, home_p, self.p.gf_max_hor_dist, self.p.gf_max_ver_dist) is None
        nav = inp.navigator
        mc_ok = self._mc_last_us is not None and now_us - self._mc_last_us <= self.p.com_rc_loss_t * 1e6
        of_ok = offboard_available(self._of_last, now_us, self.p.com_of_loss_t, pos, vel)
        gcs_ok = self._gcs_last_us is not None and now_us - self._gcs_last_us <= self._dl_timeout_us()
        return VehicleReadiness(
            estimator_converged=converged, attitude_valid=att, position_valid=pos, gps_fix=fix,
            home_valid=self.home is not None and self.home.valid,
            battery_remaining=inp.battery.remaining if inp.battery is not None else None,
            motor_failure_mask=inp.failure_detector.motor_failure_mask if inp.failure_detector else 0,
            mission_valid=bool(nav and nav.mission_valid), gcs_connected=gcs_ok, inside_geofence=inside,
            offboard_available=of_ok, manual_control_available=mc_ok)

    def _dl_timeout_us(self) -> float:
        """COM_DL_LOSS_T in simulated time: wall-clock heartbeats come SIM_SPEED x further apart."""
        return self.p.com_dl_loss_t * max(1.0, self.p.sim_speed) * 1e6

    def _ingest(self, inp: CommanderInputs) -> None:
        if inp.gcs_heartbeat is not None:
            self._gcs_last_us = inp.gcs_heartbeat.timestamp_us
        if inp.offboard_setpoints:
            self._of_last = inp.offboard_setpoints[-1]
        if inp.manual_control is not None:
            self._mc_last_us = inp.manual_control.timestamp_us

    # ---- one step -----------------------------------------------------------------------
    def step(self, now_us: int, inp: CommanderInputs) -> CommanderOutputs:
        self._ingest(inp)
        r = self._readiness(now_us, inp)
        nav = inp.navigator
        st = inp.state
        # Stopped rotors (NaN) push nothing; a NaN sum would read as "low thrust" in the air.
        thrust = float(np.nansum(inp.motors.T)) if inp.motors is not None and np.any(np.isfinite(inp.motors.T)) \
            else float("nan")
        descent = bool(nav and nav.setpoint_type == SetpointType.LAND)
        ld = self._land.step(now_us, LandDetectorInput(
            self.armed, st.v_N if st is not None and r.position_valid else None,
            st.w_B if st is not None else None, thrust, self.weight_N, descent))
        self._landed = ld.landed
        if self.armed and not ld.landed and not self._have_taken_off:
            self._have_taken_off, self.takeoff_time_us = True, now_us
        if ld.landed:
            self._landed_since_us = now_us if self._landed_since_us is None else self._landed_since_us
        else:
            self._landed_since_us = None

        out = CommanderOutputs(status=None, land=None)  # type: ignore[arg-type]
        self._home_changed = False
        self._user_change = False
        if not self.home_valid and r.position_valid and st is not None and not self.armed:
            self._set_home_from_state(now_us, st)
        for cmd in inp.commands:
            self._handle(now_us, cmd, r, inp, out)

        # AUTO.TAKEOFF done -> Hold (PX4: navigator reports takeoff finished).
        if (self.user_mode == NavState.AUTO_TAKEOFF and self.nav_state == NavState.AUTO_TAKEOFF
                and nav is not None and nav.nav_state == NavState.AUTO_TAKEOFF and nav.takeoff_done):
            self.user_mode = NavState.AUTO_LOITER

        flags = self._flags(now_us, r, inp, ld.landed)
        dec = self._failsafe.update(now_us, failsafe_checks(flags, self.p.failsafe), self.armed,
                                    ld.landed, self._user_change, self.p.failsafe.com_fail_act_t)
        for text, sev in dec.messages:
            self._text(out, now_us, text, sev)
        self._decision_action = dec.action
        if self.armed and dec.action in (A.DISARM, A.TERMINATE):
            self._disarm(now_us, out, "Flight termination" if dec.action == A.TERMINATE
                         else "Disarmed by failsafe", mav.SEVERITY_EMERGENCY)
        self.nav_state = self._effective_mode(dec.action, r)

        self._auto_disarm(now_us, out, ld.landed)
        prearm_ok = not preflight_failures(self.user_mode, r, self.p.preflight)
        out.status = VehicleStatus(
            timestamp_us=now_us, nav_state=self.nav_state,
            arming_state=ArmingState.ARMED if self.armed else ArmingState.DISARMED,
            failsafe=dec.action >= A.HOLD, failsafe_action=dec.action, prearm_ok=prearm_ok,
            armed_time_us=self.armed_time_us, takeoff_time_us=self.takeoff_time_us)
        out.land = VehicleLandDetected(now_us, ld.landed, ld.maybe_landed,
                                       self._landed_state(ld.landed, nav))
        if self._home_changed:
            out.home = self.home
        return out

    @property
    def home_valid(self) -> bool:
        return self.home is not None and self.home.valid

    def _landed_state(self, landed: bool, nav: NavigatorStatus | None) -> LandedState:
        if landed:
            return LandedState.ON_GROUND
        if nav is not None and nav.setpoint_type == SetpointType.TAKEOFF:
            return LandedState.TAKEOFF
        if nav is not None and nav.setpoint_type == SetpointType.LAND:
            return LandedState.LANDING
        return LandedState.IN_AIR

    def _effective_mode(self, action: FailsafeAction, r: VehicleReadiness) -> NavState:
        if action == A.HOLD:
            return NavState.AUTO_LOITER
        if action == A.RTL:
            return NavState.AUTO_RTL if r.home_valid else NavState.AUTO_LAND
        if action in (A.LAND, A.DISARM, A.TERMINATE):
            return NavState.AUTO_LAND if action == A.LAND else self.user_mode
        return self.user_mode

    def _flags(self, now_us: int, r: VehicleReadiness, inp: CommanderInputs, landed: bool) -> FailsafeFlags:
        p = self.p
        bat = inp.battery
        rem = bat.remaining if bat is not None and now_us - bat.timestamp_us <= 5 * STATE_TIMEOUT_US else None
        if not self.armed:
            self._battery_level = 0
        elif rem is not None and math.isfinite(rem):
            level = 3 if rem <= p.bat_emergen_thr else 2 if rem <= p.bat_crit_thr else 1 if rem <= p.bat_low_thr else 0
            self._battery_level = max(self._battery_level, level)  # battery warnings only escalate
        est_ok = r.estimator_converged and r.attitude_valid and r.position_valid and self._vel_valid
        self._estimator_was_ok |= est_ok
        fd = inp.failure_detector
        in_air = self.armed and not landed
        gcs_lost = self._gcs_last_us is not None and now_us - self._gcs_last_us > self._dl_timeout_us()
        of_lost = self.user_mode == NavState.OFFBOARD and not r.offboard_available
        mc_lost = self.user_mode == NavState.POSCTL and not r.manual_control_available
        return FailsafeFlags(
            gcs_connection_lost=gcs_lost,
            battery_warning=self._battery_level,
            geofence_breached=r.position_valid and not r.inside_geofence,
            motor_failure=bool(fd and fd.motor_failure_mask),
            attitude_failure=bool(fd and (fd.fd_roll or fd.fd_pitch)),
            in_takeoff_window=self._have_taken_off and now_us - self.takeoff_time_us < p.com_lkdown_tko * 1e6,
            estimator_failure=in_air and self._estimator_was_ok and not est_ok,
            offboard_lost=of_lost,
            manual_control_lost=mc_lost,
        )

    # ---- arming -------------------------------------------------------------------------
    def _arm(self, now_us: int, out: CommanderOutputs, st: VehicleState | None, r: VehicleReadiness) -> None:
        self.armed, self.armed_time_us = True, now_us
        self._have_taken_off, self.takeoff_time_us = False, 0
        self._battery_level = 0
        self._failsafe.reset()
        if st is not None and r.position_valid and not self._home_manual:
            self._set_home_from_state(now_us, st)
        self._text(out, now_us, f"Armed in {mode_name(self.user_mode)}", mav.SEVERITY_INFO)

    def _disarm(self, now_us: int, out: CommanderOutputs, why: str, sev: int = mav.SEVERITY_INFO) -> None:
        if self.armed:
            self.armed = False
            self._text(out, now_us, why, sev)

    def _auto_disarm(self, now_us: int, out: CommanderOutputs, landed: bool) -> None:
        if not self.armed or not landed or self._landed_since_us is None:
            return
        p = self.p
        if self._have_taken_off:
            if p.com_disarm_land > 0 and now_us - self._landed_since_us >= p.com_disarm_land * 1e6:
                self._disarm(now_us, out, "Disarmed by landing")
        elif p.com_disarm_prflt > 0 and now_us - self.armed_time_us >= p.com_disarm_prflt * 1e6:
            self._disarm(now_us, out, "Disarmed by auto preflight disarming")

    # ---- home ---------------------------------------------------------------------------
    def _set_home_from_state(self, now_us: int, st: VehicleState) -> None:
        lat, lon, alt = self.origin.to_geo(*map(float, st.p_N))
        self.home = HomePosition(now_us, lat, lon, alt, np.array(st.p_N, dtype=float).copy(), True)
        self._home_changed = True

    def _set_home_geo(self, now_us: int, lat: float, lon: float, alt: float) -> None:
        p = np.array(self.origin.to_ned(lat, lon, alt))
        self.home = HomePosition(now_us, lat, lon, alt, p, True)
        self._home_manual = True
        self._home_changed = True

    # ---- commands -----------------------------------------------------------------------
    def _text(self, out: CommanderOutputs, now_us: int, text: str, sev: int = mav.SEVERITY_INFO) -> None:
        out.texts.append(StatusText(now_us, text, sev))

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
