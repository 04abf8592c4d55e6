"""A pure-python closed loop for commander/navigator timelines: the real CommanderModule and
NavigatorModule on a Bus, flying a KinematicFollower (point mass tracking the reference).
The 'estimator' is perfect and converged; thrust for the land detector is m (g - a_z)."""
from __future__ import annotations

import math

import numpy as np

from flightstack.bus import Bus
from flightstack import mav_enums as mav
from flightstack.lib.geo import LocalProjection
from flightstack.lib.trajectory.follower import KinematicFollower
from flightstack.model.m4 import NOMINAL
from flightstack.modules.commander import CommanderModule
from flightstack.modules.navigator import NavigatorModule
from flightstack.params import ParamStore
from flightstack.scheduler import Scheduler
from flightstack.topics import (ActuatorMotors, ArmingState, BatteryStatus, EstimatorStatus, GcsHeartbeat,
                                Mission, MissionItem, MissionResult, ReferenceTrajectory, StatusText,
                                VehicleCommand, VehicleCommandAck, VehicleLandDetected, VehicleStatus)

ORIGIN = LocalProjection()
DT_US = 10_000


def item_at(seq, north, east, alt_rel, command=mav.NAV_WAYPOINT, **kw) -> MissionItem:
    lat, lon, _ = ORIGIN.to_geo(north, east, 0.0)
    return MissionItem(seq=seq, frame=mav.FRAME_GLOBAL_RELATIVE_ALT_INT, command=command,
                       x=int(round(lat * 1e7)), y=int(round(lon * 1e7)), z=float(alt_rel), **kw)


def do_item(seq, command, **kw) -> MissionItem:
    return MissionItem(seq=seq, frame=mav.FRAME_MISSION, command=command, **kw)


def square_mission(side=10.0, alt=10.0, hold=0.0, takeoff=True) -> tuple[MissionItem, ...]:
    items = []
    if takeoff:
        items.append(item_at(0, 0, 0, alt, mav.NAV_TAKEOFF))
    for n, e in ((side, 0), (side, side), (0, side), (0, 0)):
        items.append(item_at(len(items), n, e, alt, param1=hold))
    return tuple(items)


class Sim:
    def __init__(self, params: dict | None = None, storage_dir=None, gcs=False, battery=1.0):
        self.bus = Bus()
        self.params = ParamStore.default()
        for k, v in (params or {}).items():
            self.params.set(k, v)
        self.sched = Scheduler()
        self.cmdr = self.sched.add(CommanderModule(self.bus, self.params, NOMINAL))
        self.nav = self.sched.add(NavigatorModule(self.bus, self.params, NOMINAL, storage_dir=storage_dir))
        self.vehicle = KinematicFollower()
        self.now_us = 0
        self.gcs = gcs
        self.battery = battery
        self.acks = self.bus.subscribe(VehicleCommandAck, maxlen=1000)
        self.texts_sub = self.bus.subscribe(StatusText, maxlen=1000)
        self.results = self.bus.subscribe(MissionResult, maxlen=10000)
        self.texts: list[str] = []
        self.reached: list[int] = []
        self.reached_at: list[int] = []
        self._last_reached = -1
        self.states: list[int] = []
        self.track: list[np.ndarray] = []
        self.min_dist: dict[int, float] = {}
        self._publish_sensors()

    # ---- inputs -------------------------------------------------------------------------
    def _publish_sensors(self):
        b, t = self.bus, self.now_us
        b.publish(self.vehicle.state(t))
        b.publish(EstimatorStatus(t, converged=True, attitude_valid=True, velocity_valid=True,
                                  position_valid=True, height_valid=True, gps_fix=3))
        b.publish(BatteryStatus(t, 24.0, 10.0, self.battery))
        a_z = self.vehicle.a[2]
        thrust = max(0.0, NOMINAL.mass_kg * (9.81 - a_z)) if self.armed else 0.0
        if self.vehicle.on_ground and a_z > 0:
            thrust = max(0.0, NOMINAL.mass_kg * (9.81 - 3 * a_z))
        b.publish(ActuatorMotors(t, np.full(4, thrust / 4), np.full(4, 0.5)))
        if self.gcs and t % 1_000_000 == 0:
            b.publish(GcsHeartbeat(t))

    @property
    def status(self) -> VehicleStatus:
        return self.bus.latest(VehicleStatus)

    @property
    def armed(self) -> bool:
        s = self.bus.latest(VehicleStatus)
        return s is not None and s.arming_state == ArmingState.ARMED

    def command(self, cmd: int, **params) -> int:
        """Send a VehicleCommand, run one tick, return the ack result."""
        self.bus.publish(VehicleCommand(self.now_us, cmd, source_system=255, source_component=190, **params))
        self.run(0.02)
        acks = [a for a in self._drain_acks() if a.command == cmd]
        assert len(acks) == 1, f"expected one ack for {cmd}, got {acks}"
        return acks[0].result

    def _drain_acks(self):
        return list(self.acks.drain())

    def upload(self, items, mission_type=0):
        self.bus.publish(Mission(self.now_us, mission_type, tuple(items)))
        self.run(0.1)

    def arm(self, force=False) -> int:
        return self.command(mav.COMPONENT_ARM_DISARM, param1=1.0, param2=21196.0 if force else 0.0)

    def set_mode(self, main, sub=0) -> int:
        return self.command(mav.DO_SET_MODE, param1=1.0, param2=float(main), param3=float(sub))

    # ---- time ---------------------------------------------------------------------------
    def run(self, seconds: float, until=None) -> bool:
        end = self.now_us + int(seconds * 1e6)
        while self.now_us < end:
            self.now_us += DT_US
            ref = self.bus.latest(ReferenceTrajectory)
            self.vehicle.step(self.now_us, DT_US * 1e-6, ref, thrust_on=self.armed)
            self._publish_sensors()
            self.sched.run_until(self.now_us)
            self._collect()
            if until is not None and until(self):
                return True
        return until is None

    def _collect(self):
        for r in self.results.drain():  # MISSION_ITEM_REACHED as PX4 sends it: on change
            if r.seq_reached >= 0 and r.seq_reached != self._last_reached:
                self.reached.append(r.seq_reached)
                self.reached_at.append(self.now_us)
            self._last_reached = r.seq_reached
            if not self.states or self.states[-1] != r.mission_state:
                self.states.append(r.mission_state)
        for t in self.texts_sub.drain():
            self.texts.append(t.text)
        self.track.append(self.vehicle.p.copy())

    @property
    def landed(self) -> bool:
        ld = self.bus.latest(VehicleLandDetected)
        return ld is None or ld.landed

    def min_distance_to(self, p) -> float:
        tr = np.array(self.track)
        return float(np.min(np.linalg.norm(tr - np.asarray(p), axis=1)))


def ned(north, east, alt):
    return np.array([north, east, -alt])


def wp_ned(item) -> np.ndarray:
    n, e, d = ORIGIN.to_ned(item.x * 1e-7, item.y * 1e-7, ORIGIN.ref_alt_m + item.z)
    return np.array([n, e, d])


def yaw_of(q) -> float:
    w, x, y, z = q
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
