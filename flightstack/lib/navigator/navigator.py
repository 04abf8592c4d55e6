"""The navigator core: follows the commander's nav_state, runs the matching activity, and turns
its reference source into a ReferenceTrajectory (the next M4_TRAJ_HORIZON seconds every
M4_TRAJ_DT), with yaw per MPC_YAW_MODE rate-limited to MPC_YAWRAUTO_MAX and, in the agile
configuration, the thesis's collocated intermediate references.

Pure: `Navigator.step(now_us, NavigatorInputs) -> NavigatorOutputs`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from flightstack import mav_enums as mav
from flightstack.lib.geo import LocalProjection
from flightstack.lib.navigator.activities import Activity, Land, Loiter, NavContext, Rtl, Takeoff
from flightstack.lib.navigator.config import NavigatorParams
from flightstack.lib.navigator.external import Offboard, PosCtl
from flightstack.lib.navigator.mission import MissionActivity, MissionRunner
from flightstack.lib.navigator.mission_store import MissionStore
from flightstack.lib.navigator.refs import IdleRef
from flightstack.lib.rotation import quat_to_euler, wrap_pi
from flightstack.lib.trajectory.collocation import collocate
from flightstack.topics import (ArmingState, FlightEnvelope, HomePosition, ManualControl, Mission, MissionResult,
                                MissionType, NavigatorCommand, NavigatorStatus, NavState,
                                OffboardSetpoint, ReferenceTrajectory, SetpointType, VehicleCommand,
                                VehicleLandDetected, VehicleState, VehicleStatus)

MISSION_RESULT_PERIOD_US = 1_000_000
MANUAL_STALE_US = 500_000


@dataclass(frozen=True)
class NavigatorInputs:
    status: VehicleStatus | None = None
    state: VehicleState | None = None
    land: VehicleLandDetected | None = None
    home: HomePosition | None = None
    commands: tuple[NavigatorCommand, ...] = ()
    missions: tuple[Mission, ...] = ()
    manual: ManualControl | None = None
    offboard: OffboardSetpoint | None = None
    envelope: FlightEnvelope | None = None


@dataclass
class NavigatorOutputs:
    status: NavigatorStatus
    reference: ReferenceTrajectory | None = None
    mission_results: list[MissionResult] = field(default_factory=list)
    commands: list[VehicleCommand] = field(default_factory=list)  # internal, e.g. DO_SET_HOME items
    texts: list[str] = field(default_factory=list)


class Navigator:
    def __init__(self, params: NavigatorParams | None = None, origin: LocalProjection | None = None,
                 store: MissionStore | None = None):
        self.p = self._base = params or NavigatorParams()
        self._envelope: FlightEnvelope | None = None
        self._envelope_key: tuple | None = None  # None: healthy, the configured limits apply
        self.origin = origin or LocalProjection()
        self.store = store or MissionStore()
        self.runner = MissionRunner(self.store.get(MissionType.MISSION))
        self.activity: Activity | None = None
        self._mode: NavState | None = None
        self._armed = False
        self._failsafe = False
        self._takeoff_cmd: NavigatorCommand | None = None
        self._land_cmd: NavigatorCommand | None = None
        self._yaw_ref: float | None = None
        self._last_us: int | None = None
        self._last_result: MissionResult | None = None
        self._last_result_us = -MISSION_RESULT_PERIOD_US
        self._idle = IdleRef(np.zeros(3))

    def set_params(self, params: NavigatorParams) -> None:
        self._base = params
        self.p = params.capped(self._envelope)

    def _apply_envelope(self, env: FlightEnvelope | None) -> bool:
        """Cap the limits by a changed envelope; True when the flown plan must be remade."""
        # The verdict and the battery: a sagging pack shrinks the envelope with no new loss.
        key = ((tuple(np.asarray(env.effectiveness).tolist()), env.thrust_max_N, env.climb_max_m_s,
                env.speed_max_m_s) if env is not None and env.degraded else None)
        if key == self._envelope_key:
            return False
        self._envelope, self._envelope_key = env, key
        self.p = self._base.capped(env)
        return True

    # ---- helpers ------------------------------------------------------------------------
    def _context(self, now_us, st: VehicleState, land, home, armed) -> NavContext:
        home_ok = home is not None and home.valid
        home_p = np.asarray(home.p_N, dtype=float) if home_ok else np.zeros(3)
        return NavContext(now_us, np.asarray(st.p_N, dtype=float).copy(), np.asarray(st.v_N, dtype=float).copy(),
                          float(quat_to_euler(st.q_NB)[2]), bool(land.landed) if land is not None else True,
                          armed, home if home_ok else None, home_p, self.p, self.origin)

    def _global_to_ned(self, ctx: NavContext, lat, lon, alt, frame: int) -> np.ndarray:
        """Command coordinates (deg, AMSL or relative) -> NED; NaN components stay NaN."""
        if math.isfinite(alt):
            if frame in mav.RELATIVE_FRAMES:
                alt = alt + (ctx.home.alt_m if ctx.home is not None else self.origin.ref_alt_m)
            z = self.origin.ref_alt_m - alt
        else:
            z = math.nan
        if math.isfinite(lat) and math.isfinite(lon):
            n, e, _ = self.origin.to_ned(lat, lon, self.origin.ref_alt_m)
        else:
            n = e = math.nan
        return np.array([n, e, z])

    def _takeoff_target_z(self, ctx: NavContext) -> tuple[float, np.ndarray | None]:
        cmd = self._takeoff_cmd  # kept while in AUTO.TAKEOFF: arming re-creates the activity
        ground_z = ctx.home_p[2] if ctx.home is not None else ctx.p[2]
        z = ground_z - self.p.mis_takeoff_alt
        xy = None
        if cmd is not None:
            tgt = self._global_to_ned(ctx, cmd.param5, cmd.param6, cmd.param7, cmd.frame)
            if math.isfinite(tgt[2]):
                z = tgt[2]
            xy = tgt[:2] if np.all(np.isfinite(tgt[:2])) else None
        return z, xy

    def _make_activity(self, ctx: NavContext, mode: NavState) -> Activity:
        if mode == NavState.AUTO_TAKEOFF:
            z, xy = self._takeoff_target_z(ctx)
            return Takeoff(ctx, z, xy)
        if mode == NavState.AUTO_MISSION:
            return MissionActivity(ctx, self.runner)
        if mode == NavState.AUTO_RTL:
            return Rtl(ctx)
        if mode == NavState.AUTO_LAND:
            cmd = self._land_cmd
            xy = None
            if cmd is not None:
                xy = self._global_to_ned(ctx, cmd.param5, cmd.param6, math.nan, cmd.frame)[:2]
            return Land(ctx, xy)
        if mode == NavState.POSCTL:
            return PosCtl(ctx)
        if mode == NavState.OFFBOARD:
            return Offboard(ctx)
        return Loiter(ctx)

    # ---- one step -----------------------------------------------------------------------
    def step(self, now_us: int, inp: NavigatorInputs) -> NavigatorOutputs:
        out = NavigatorOutputs(status=None)  # type: ignore[arg-type]
        mode_changed = self._ingest_missions(now_us, inp, out)
        status = inp.status
        mode = NavState(status.nav_state) if status is not None else NavState.AUTO_LOITER
        armed = status is not None and status.arming_state == ArmingState.ARMED
        failsafe = status is not None and status.failsafe
        st = inp.state
        if st is None:
            self._commands_without_state(inp)
            out.status = self._nav_status(now_us, mode)
            self._mission_result(now_us, out)
            return out
        replan = self._apply_envelope(inp.envelope) and armed
        ctx = self._context(now_us, st, inp.land, inp.home, armed)
        reposition = self._commands(ctx, inp.commands, mode, out)
        if self._armed and not armed and self.runner.was_active:
            self.runner.reset()  # PX4: a flown mission starts over after disarming
            self._last_result = None
        # A failsafe that lands in the mode we are already in (Hold while repositioning) still
        # restarts it: the vehicle stops instead of flying on.
        fs_started = failsafe and not self._failsafe
        self._failsafe = failsafe
        if mode != self._mode or armed != self._armed or self.activity is None or mode_changed or fs_started \
                or replan:
            if isinstance(self.activity, MissionActivity) and mode != NavState.AUTO_MISSION \
                    and self.runner.state == mav.MISSION_STATE_ACTIVE:
                self.runner.state = mav.MISSION_STATE_PAUSED
            self.activity = self._make_activity(ctx, mode)
            if mode != NavState.AUTO_TAKEOFF:
                self._takeoff_cmd = None
            if mode != NavState.AUTO_LAND:
                self._land_cmd = None
        self._mode, self._armed = mode, armed
        act = self.activity
        if reposition is not None and isinstance(act, Loiter):
            act.reposition(ctx, *reposition)
        if isinstance(act, PosCtl):
            stale = inp.manual is None or now_us - inp.manual.timestamp_us > MANUAL_STALE_US
            src = act.step_manual(ctx, inp.manual, stale)
        elif isinstance(act, Offboard):
            src = act.step_offboard(ctx, inp.offboard)
        else:
            src = act.step(ctx)
        if isinstance(act, MissionActivity):
            self._mission_events(now_us, act, out)
        idle = not armed or act.idle(ctx)
        if idle:
            self._idle.advance(now_us, ctx.p, ctx.v)
            src = self._idle
        out.reference = self._reference(ctx, src, act, idle)
        out.status = self._nav_status(now_us, mode, act, idle)
        self._mission_result(now_us, out)
        return out

    def _ingest_missions(self, now_us: int, inp: NavigatorInputs, out: NavigatorOutputs) -> bool:
        changed = False
        for m in inp.missions:
            if not self.store.put(m) or m.mission_type != MissionType.MISSION:
                continue
            self.runner = MissionRunner(self.store.get(MissionType.MISSION))
            out.texts.append(f"New mission with {len(m.items)} items" if m.items else "Mission cleared")
            changed = self._mode == NavState.AUTO_MISSION
        return changed

    def _commands_without_state(self, inp: NavigatorInputs) -> None:
        for c in inp.commands:
            if c.command == mav.NAV_TAKEOFF:
                self._takeoff_cmd = c
            elif c.command == mav.NAV_LAND:
                self._land_cmd = c
            elif c.command in (mav.DO_SET_MISSION_CURRENT, mav.MISSION_START):
                self._set_current(c)
            elif c.command == mav.DO_CHANGE_SPEED:
                self.runner.change_speed(float(c.param2))

    def _set_current(self, c: NavigatorCommand) -> bool:
        seq = c.param1
        reset = c.command == mav.DO_SET_MISSION_CURRENT and math.isfinite(c.param2) and c.param2 >= 0.5
        if math.isfinite(seq) and seq >= 0:
            self.runner.set_current(int(seq), reset)
            return True
        if reset:
            self.runner.set_current(-1, True)
        return False

    def _commands(self, ctx, commands, mode, out):
        """Apply NavigatorCommands; returns a pending reposition (target, speed, yaw) or None."""
        reposition = None
        for c in commands:
            if c.command == mav.NAV_TAKEOFF:
                self._takeoff_cmd = c
                if mode == NavState.AUTO_TAKEOFF and self._mode == NavState.AUTO_TAKEOFF:
                    self.activity = None  # a new takeoff target while taking off
            elif c.command == mav.NAV_LAND:
                self._land_cmd = c
            elif c.command == mav.DO_REPOSITION:  # no speed given: the one DO_CHANGE_SPEED set (PX4)
                tgt = self._global_to_ned(ctx, c.param5, c.param6, c.param7, c.frame)
                speed = c.param1 if math.isfinite(c.param1) and c.param1 > 0 else self._cruise()
                reposition = (tgt, speed, c.param4)
            elif c.command == mav.DO_CHANGE_SPEED:
                self.runner.change_speed(float(c.param2))
                if isinstance(self.activity, MissionActivity):
                    self.activity._plan = None  # replan the current chain at the new speed
                elif isinstance(self.activity, Loiter) and self.activity.target is not None and reposition is None:
                    reposition = (self.activity.target, self._cruise(), self.activity.yaw)  # on at the new speed
            elif c.command in (mav.DO_SET_MISSION_CURRENT, mav.MISSION_START):
                if self._set_current(c) and mode == NavState.AUTO_MISSION and self._mode == mode:
                    self.activity = None  # restart execution at the new item
        return reposition

    def _cruise(self) -> float:
        return self.runner.speed if self.runner.speed is not None else math.nan

    # ---- outputs ------------------------------------------------------------------------
    def _reference(self, ctx: NavContext, src, act: Activity, idle: bool) -> ReferenceTrajectory:
        p = self.p
        k = int(round(p.horizon_s / p.dt_s)) + 1
        t_rel = np.arange(k) * p.dt_s
        P, V, A = src.sample(t_rel)
        if p.collocation and not idle:
            P, V, A = collocate(t_rel, P, V, A, ctx.p, ctx.v, blend_s=min(p.collocation_s, t_rel[-1]))
        yaw = self._yaw_samples(ctx, act, P, V, t_rel, idle)
        t_us = ctx.now_us + np.round(t_rel * 1e6).astype(np.int64)
        return ReferenceTrajectory(ctx.now_us, t_us, P, V, yaw, A)

    def _yaw_samples(self, ctx: NavContext, act: Activity, P, V, t_rel, idle: bool) -> np.ndarray:
        p = self.p
        dt = 0.0 if self._last_us is None else max(0.0, (ctx.now_us - self._last_us) * 1e-6)
        self._last_us = ctx.now_us
        if self._yaw_ref is None or idle:
            self._yaw_ref = ctx.yaw
        k = len(t_rel)
        if isinstance(act, (PosCtl, Offboard)):
            target = np.full(k, act.yaw)
        elif math.isfinite(act.yaw):
            target = np.full(k, act.yaw)
        elif act.follows_path and p.yaw_mode != 5:
            if p.yaw_mode == 1:
                d = ctx.home_p[None, :2] - P[:, :2]
            elif p.yaw_mode == 2:
                d = P[:, :2] - ctx.home_p[None, :2]
            else:
                d = V[:, :2]
            target = np.full(k, np.nan)
            ok = np.hypot(d[:, 0], d[:, 1]) > (0.5 if p.yaw_mode in (0, 3, 4) else 1.0)
            target[ok] = np.arctan2(d[ok, 1], d[ok, 0])
        else:
            target = np.full(k, np.nan)
        max_step = p.yawrate_max * p.dt_s
        y = self._yaw_ref
        if math.isfinite(target[0]):
            y = y + max(-p.yawrate_max * dt, min(p.yawrate_max * dt, wrap_pi(target[0] - y)))
        self._yaw_ref = wrap_pi(y)
        out = np.empty(k)
        out[0] = self._yaw_ref
        for i in range(1, k):
            tgt = target[i] if math.isfinite(target[i]) else out[i - 1]
            out[i] = out[i - 1] + max(-max_step, min(max_step, wrap_pi(tgt - out[i - 1])))
        return np.array([wrap_pi(a) for a in out])

    def _nav_status(self, now_us: int, mode: NavState, act: Activity | None = None,
                    idle: bool = True) -> NavigatorStatus:
        kind = SetpointType.IDLE if idle or act is None else act.kind
        takeoff_done = isinstance(act, Takeoff) and act.finished
        return NavigatorStatus(now_us, int(mode), kind, self.runner.valid, takeoff_done,
                               bool(act is not None and act.landing and not idle))

    def _mission_events(self, now_us: int, act: MissionActivity, out: NavigatorOutputs) -> None:
        out.commands.extend(act.commands)
        out.texts.extend(act.texts)
        for seq in act.reached:
            out.mission_results.append(self._result(now_us, seq))

    def _result(self, now_us: int, seq_reached: int | None = None) -> MissionResult:
        r = self.runner
        last = self._last_result
        reached = seq_reached if seq_reached is not None else (last.seq_reached if last is not None else -1)
        res = MissionResult(now_us, seq_current=min(r.current, max(0, len(r.items) - 1)),
                            seq_total=len(r.items), seq_reached=reached, mission_state=r.state,
                            finished=r.finished, mission_id=r.mission_id)
        self._last_result = res
        return res

    def _mission_result(self, now_us: int, out: NavigatorOutputs) -> None:
        """One MissionResult per reached item, plus one on any change and at 1 Hz."""
        last = self._last_result
        r = self.runner
        key = (min(r.current, max(0, len(r.items) - 1)), len(r.items), r.state, r.mission_id)
        changed = last is None or key != (last.seq_current, last.seq_total, last.mission_state, last.mission_id)
        if out.mission_results and not changed:
            return
        if changed or now_us - self._last_result_us >= MISSION_RESULT_PERIOD_US:
            if last is not None and (last.seq_total, last.mission_id) != (len(r.items), r.mission_id):
                self._last_result = None  # a new plan: nothing reached yet
            out.mission_results.append(self._result(now_us))
            self._last_result_us = now_us
