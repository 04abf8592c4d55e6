"""AUTO.MISSION execution (PX4 mission.cpp in small).

MissionRunner keeps what survives mode changes: the items, the current index, DO_JUMP
counters, the speed set by DO_CHANGE_SPEED, and the MISSION_STATE. MissionActivity flies it:

* consecutive pass-through waypoints form one *chain*, planned as one path with cornering arcs
  (passing 0.4 x the acceptance radius from each corner); the chain ends at a stop: hold time,
  loiter, autocontinue 0, or any item that is not a waypoint;
* an item is reached when the vehicle is inside its acceptance radius (horizontal, p2 or
  NAV_ACC_RAD) and NAV_MC_ALT_RAD (vertical); a pass-through corner also counts as reached
  once the reference is an acceptance radius past it, so the mission never stalls;
* DO items run at once: DO_CHANGE_SPEED, DO_SET_HOME (as an internal VehicleCommand),
  DO_JUMP (repeat count p2, no MISSION_ITEM_REACHED of its own);
* a mission started on the ground whose first item is not a takeoff first climbs to
  max(MIS_TAKEOFF_ALT above ground, first item altitude) (PX4 calculate_takeoff_altitude).
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from flightstack import mav_enums as mav
from flightstack.lib.navigator.activities import Activity, Land, NavContext, Rtl, Takeoff, hold_or_brake
from flightstack.lib.navigator.items import item_position_ned, item_yaw_rad
from flightstack.lib.navigator.refs import HoldRef, PlanRef, RefSource
from flightstack.lib.trajectory.path import Path
from flightstack.lib.trajectory.profile import TimedPath
from flightstack.topics import Mission, MissionItem, SetpointType, VehicleCommand

CHAIN_ITEMS = (mav.NAV_WAYPOINT, mav.NAV_LOITER_TIME, mav.NAV_LOITER_UNLIM)
MAX_CHAIN = 50
MAX_STEPS_PER_CYCLE = 200
CORNER_MARGIN = 0.4  # corner arcs pass 0.4 acceptance radii from the waypoint


class MissionRunner:
    def __init__(self, mission: Mission | None = None):
        self.items: tuple[MissionItem, ...] = tuple(mission.items) if mission is not None else ()
        self.mission_id = mission.mission_id if mission is not None else 0
        first = next((i for i, it in enumerate(self.items) if it.current), 0)
        self.reset(first)

    def reset(self, current: int = 0) -> None:
        self.current = current if 0 <= current < max(1, len(self.items)) else 0
        self.jump_counts: dict[int, int] = {}
        self.speed: float | None = None
        self.state = mav.MISSION_STATE_NOT_STARTED if self.items else mav.MISSION_STATE_NO_MISSION
        self.was_active = False

    @property
    def valid(self) -> bool:
        return bool(self.items)

    @property
    def finished(self) -> bool:
        return self.state == mav.MISSION_STATE_COMPLETE

    def set_current(self, seq: int, reset_jumps: bool = False) -> None:
        if 0 <= seq < len(self.items):
            self.current = seq
        if reset_jumps:
            self.jump_counts = {}
        if self.state == mav.MISSION_STATE_COMPLETE:
            self.state = mav.MISSION_STATE_PAUSED if self.was_active else mav.MISSION_STATE_NOT_STARTED

    def change_speed(self, p2: float) -> None:
        if p2 > 0:
            self.speed = float(p2)
        elif p2 == -2.0:
            self.speed = None  # back to MPC_XY_CRUISE


def _acc_rad(it: MissionItem, default: float) -> float:
    return float(it.param2) if it.command == mav.NAV_WAYPOINT and math.isfinite(it.param2) and it.param2 > 0 \
        else default


def _is_stop(it: MissionItem) -> bool:
    if it.command in (mav.NAV_LOITER_TIME, mav.NAV_LOITER_UNLIM):
        return True
    return it.autocontinue == 0 or (math.isfinite(it.param1) and it.param1 > 0)


class MissionActivity(Activity):
    def __init__(self, ctx: NavContext, runner: MissionRunner):
        super().__init__(ctx)
        self.runner = runner
        self.grounded = False
        self.reached: list[int] = []  # seqs reached this step (MISSION_ITEM_REACHED each)
        self.commands: list[VehicleCommand] = []
        self.texts: list[str] = []
        self._sub: Activity | None = None  # takeoff / land / RTL in progress
        self._sub_seq = -1
        self._chain: list[int] = []
        self._chain_k = 0
        self._chain_pts: np.ndarray | None = None
        self._plan: PlanRef | None = None
        self._hold_until_us: int | None = None
        self._last_end = ctx.p.copy()
        self._complete_hold: RefSource | None = None
        self._paused_seq = -1
        if not runner.valid:
            self.src = hold_or_brake(ctx) if not ctx.landed else HoldRef(ctx.p)
            self._complete_hold = self.src
            return
        if runner.finished:
            if ctx.landed:
                runner.reset()
            else:
                self._complete_hold = self.src = HoldRef(ctx.p)
                return
        if not ctx.armed:  # waiting to be armed in AUTO.MISSION: not started yet
            self._complete_hold = self.src
            return
        runner.state = mav.MISSION_STATE_ACTIVE
        runner.was_active = True
        self._pre_takeoff = None
        if ctx.landed:
            first = self._first_positional(runner.current)
            if first is None or runner.items[first].command != mav.NAV_TAKEOFF:
                z_item = item_position_ned(runner.items[first], ctx.origin, ctx.home)[2] if first is not None \
                    else ctx.p[2]
                target_z = min(ctx.p[2] - ctx.params.mis_takeoff_alt, z_item)
                self._pre_takeoff = Takeoff(ctx, target_z)
                self.src = self._pre_takeoff.src

    def _first_positional(self, start: int) -> int | None:
        for it in self.runner.items[start:]:
            if it.command in (mav.DO_JUMP, mav.DO_CHANGE_SPEED, mav.DO_SET_HOME, mav.NAV_DELAY):
                continue
            return it.seq
        return None

    def idle(self, ctx):
        if self._complete_hold is not None or self.runner.finished:
            return ctx.landed
        return False

    # ---- one cycle ----------------------------------------------------------------------
    def step(self, ctx: NavContext) -> RefSource:
        self.reached, self.commands, self.texts = [], [], []
        r = self.runner
        if self._complete_hold is not None:
            self.kind = SetpointType.LOITER
            self._complete_hold.advance(ctx.now_us, ctx.p, ctx.v)
            return self._complete_hold
        if self._pre_takeoff is not None:
            self.kind = SetpointType.TAKEOFF
            self.src = self._pre_takeoff.step(ctx)
            if not self._pre_takeoff.finished:
                return self.src
            self._last_end = self._pre_takeoff.target.copy()
            self._pre_takeoff = None
        for _ in range(MAX_STEPS_PER_CYCLE):
            if r.current >= len(r.items):
                self._complete(ctx)
                return self.src
            it = r.items[r.current]
            c = it.command
            if c == mav.DO_CHANGE_SPEED:
                r.change_speed(float(it.param2))
                self._advance(reached=True)
                continue
            if c == mav.DO_JUMP:
                n = r.jump_counts.get(r.current, 0)
                if n < int(it.param2):
                    r.jump_counts[r.current] = n + 1
                    r.current = int(it.param1)
                else:
                    r.current += 1
                continue
            if c == mav.DO_SET_HOME:
                self.commands.append(self._set_home_command(ctx, it))
                self._advance(reached=True)
                return self.src  # let the commander publish the new home before flying on
            if c == mav.NAV_DELAY:
                self.kind = SetpointType.LOITER
                if self._hold_until_us is None:
                    self.src = HoldRef(self._last_end if self._near(ctx, self._last_end) else ctx.p)
                    self._hold_until_us = ctx.now_us + int(it.param1 * 1e6)
                if ctx.now_us < self._hold_until_us:
                    return self.src
                self._hold_until_us = None
                self._advance(reached=True)
                continue
            if c in (mav.NAV_TAKEOFF, mav.NAV_LAND, mav.NAV_RETURN_TO_LAUNCH):
                if self._sub_seq != r.current:
                    self._sub = self._make_sub(ctx, it)
                    self._sub_seq = r.current
                self.src = self._sub.step(ctx)
                self.kind, self.landing = self._sub.kind, self._sub.landing
                self.follows_path, self.yaw = self._sub.follows_path, self._sub.yaw
                if not self._sub.finished:
                    return self.src
                self._last_end = self.src.end if c == mav.NAV_TAKEOFF else ctx.p.copy()
                self._sub, self._sub_seq = None, -1
                self._advance(reached=True)
                continue
            return self._fly_chain(ctx, it)
        return self.src

    def _near(self, ctx: NavContext, p) -> bool:
        return float(np.linalg.norm(ctx.p - p)) < 2 * ctx.params.nav_acc_rad

    def _advance(self, reached: bool) -> None:
        if reached:
            self.reached.append(self.runner.current)
        self.runner.current += 1

    def _complete(self, ctx: NavContext) -> None:
        r = self.runner
        r.current = max(0, len(r.items) - 1)
        if r.state != mav.MISSION_STATE_COMPLETE:
            r.state = mav.MISSION_STATE_COMPLETE
            self.texts.append("Mission finished" + ("" if ctx.landed else ", loitering"))
        hold = self._last_end if self._near(ctx, self._last_end) else ctx.p
        self._complete_hold = self.src = self.src if isinstance(self.src, HoldRef) else HoldRef(hold)
        self.kind, self.landing, self.follows_path = SetpointType.LOITER, False, False

    def _make_sub(self, ctx: NavContext, it: MissionItem) -> Activity:
        if it.command == mav.NAV_TAKEOFF:
            z = item_position_ned(it, ctx.origin, ctx.home)[2]
            ground_z = ctx.p[2] if ctx.landed else ctx.home_p[2]
            sub = Takeoff(ctx, min(z, ground_z - ctx.params.mis_takeoff_alt))
        elif it.command == mav.NAV_LAND:
            pos = item_position_ned(it, ctx.origin, ctx.home)
            sub = Land(ctx, pos[:2] if np.all(np.isfinite(pos[:2])) else None)
        else:
            sub = Rtl(ctx)
        sub.yaw = item_yaw_rad(it) if math.isnan(sub.yaw) else sub.yaw
        return sub

    def _set_home_command(self, ctx: NavContext, it: MissionItem) -> VehicleCommand:
        if math.isfinite(it.param1) and it.param1 >= 0.5:
            return VehicleCommand(ctx.now_us, mav.DO_SET_HOME, param1=1.0)
        home_alt = ctx.home.alt_m if ctx.home is not None else ctx.origin.ref_alt_m
        alt = it.z + (home_alt if it.frame in mav.RELATIVE_FRAMES else 0.0)
        return VehicleCommand(ctx.now_us, mav.DO_SET_HOME, param1=0.0, param5=it.x * 1e-7, param6=it.y * 1e-7,
                              param7=float(alt))

    # ---- waypoint chains ----------------------------------------------------------------
    def _build_chain(self, ctx: NavContext) -> None:
        r = self.runner
        items = r.items
        cruise = r.speed or ctx.params.limits.cruise
        chain, speeds = [r.current], [cruise]
        jumps = dict(r.jump_counts)
        j = r.current
        speed = cruise
        if not _is_stop(items[j]):
            j += 1
            while len(chain) < MAX_CHAIN and j < len(items):
                it = items[j]
                if it.command == mav.DO_CHANGE_SPEED:
                    s = float(it.param2)
                    speed = s if s > 0 else (ctx.params.limits.cruise if s == -2.0 else speed)
                    j += 1
                elif it.command == mav.DO_JUMP:
                    n = jumps.get(j, 0)
                    if n < int(it.param2):
                        jumps[j] = n + 1
                        j = int(it.param1)
                    else:
                        j += 1
                elif it.command in CHAIN_ITEMS:
                    chain.append(j)
                    speeds.append(speed)
                    if _is_stop(it):
                        break
                    j += 1
                else:
                    break
        start = self._last_end if self._near(ctx, self._last_end) else ctx.p.copy()
        pts = [start] + [item_position_ned(items[k], ctx.origin, ctx.home) for k in chain]
        margins = [CORNER_MARGIN * _acc_rad(items[k], ctx.params.nav_acc_rad) for k in chain[:-1]]
        path = Path(pts, margins)
        v0 = 0.0
        if len(path.points) > 1:
            u = path.points[1] - path.points[0]
            v0 = max(0.0, float(np.dot(ctx.v, u / np.linalg.norm(u))))
            if not self._near(ctx, start) or float(np.linalg.norm(ctx.v)) < 0.5:
                v0 = 0.0
        lim = replace(ctx.params.limits, cruise=max(speeds))
        self._plan = PlanRef(TimedPath(path, lim, leg_speeds=_leg_speeds(path, pts, speeds), v_start=v0),
                             ctx.now_us, ctx.params.lag_max)
        self._chain, self._chain_k, self._chain_pts = chain, 0, np.array(pts)
        self._vertex_s = _vertex_s_for(path, pts)
        self._hold_until_us = None

    def _fly_chain(self, ctx: NavContext, it: MissionItem) -> RefSource:
        r = self.runner
        if self._plan is None or self._chain_k >= len(self._chain) or self._chain[self._chain_k] != r.current:
            self._build_chain(ctx)
        plan = self._plan
        plan.advance(ctx.now_us, ctx.p, ctx.v)
        self.src = plan
        self.kind = SetpointType.POSITION
        self.follows_path = True
        self.yaw = item_yaw_rad(it)
        self.landing = False
        k = self._chain_k
        target = self._chain_pts[k + 1]
        acc = _acc_rad(it, ctx.params.nav_acc_rad)
        last = k == len(self._chain) - 1
        inside = (math.hypot(*(ctx.p[:2] - target[:2])) <= acc
                  and abs(ctx.p[2] - target[2]) <= ctx.params.nav_mc_alt_rad)
        passed = not last and plan.s_now >= self._vertex_s[k + 1] + acc
        if self._hold_until_us is None and not (inside or passed):
            return plan
        if it.command == mav.NAV_LOITER_UNLIM:
            self.kind = SetpointType.LOITER
            return plan  # PX4: a loiter-unlimited item is never "reached"
        hold_s = float(it.param1) if math.isfinite(it.param1) and it.command in (mav.NAV_WAYPOINT,
                                                                                 mav.NAV_LOITER_TIME) else 0.0
        if hold_s > 0:
            if self._hold_until_us is None:
                self._hold_until_us = ctx.now_us + int(hold_s * 1e6)
            self.kind = SetpointType.LOITER
            if ctx.now_us < self._hold_until_us:
                return plan
            self._hold_until_us = None
        if it.autocontinue == 0:  # reached, but waits for DO_SET_MISSION_CURRENT / MISSION_START
            if self._paused_seq != r.current:
                self.reached.append(r.current)
                self._paused_seq = r.current
            self.kind = SetpointType.LOITER
            return plan
        self._last_end = target.copy()
        self._chain_k += 1
        self._advance(reached=True)
        return self.step_continue(ctx)

    def step_continue(self, ctx: NavContext) -> RefSource:
        """Run the next items in the same cycle (DO items, the next chain item)."""
        reached, commands, texts = self.reached, self.commands, self.texts
        src = self.step(ctx)
        self.reached = reached + self.reached
        self.commands = commands + self.commands
        self.texts = texts + self.texts
        return src


def _leg_speeds(path: Path, pts, speeds) -> np.ndarray:
    """Per-leg cruise speeds of the deduplicated path (legs toward chain item k use speeds[k])."""
    out = []
    pts = np.asarray(pts, dtype=float)
    k = 0
    for q in path.points[1:]:
        while k < len(pts) - 1 and np.linalg.norm(pts[k + 1] - q) > 2e-3:
            k += 1
        out.append(speeds[min(k, len(speeds) - 1)])
    return np.array(out) if out else np.array([speeds[0]])


def _vertex_s_for(path: Path, pts) -> np.ndarray:
    """Arc length of the closest point to each original point (duplicates share it)."""
    out = np.zeros(len(pts))
    j = 0
    for i, q in enumerate(np.asarray(pts, dtype=float)):
        while j < len(path.points) - 1 and np.linalg.norm(path.points[j] - q) > 2e-3:
            j += 1
        out[i] = path.vertex_s[min(j, len(path.vertex_s) - 1)]
    return out
