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
from flightstack.lib.commander.commands import CommandHandling
from flightstack.lib.commander.config import CommanderParams
from flightstack.lib.commander.failsafe import FailsafeFlags, FailsafeFramework, failsafe_checks
from flightstack.lib.commander.land_detector import LandDetector, LandDetectorInput
from flightstack.lib.commander.modes import mode_name
from flightstack.lib.commander.preflight import VehicleReadiness, offboard_available, preflight_failures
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

__all__ = ["Commander", "CommanderInputs", "CommanderOutputs", "CommanderParams"]

A = FailsafeAction
STATE_TIMEOUT_US = 1_000_000  # VehicleState / EstimatorStatus older than this are invalid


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


class Commander(CommandHandling):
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
