"""NavigatorModule: wires topics into the pure Navigator (flightstack.lib.navigator).

Inputs: VehicleStatus, VehicleState, VehicleLandDetected, HomePosition, NavigatorCommand
(queued), Mission (queued; every type is stored, MISSION is flown), ManualControl,
OffboardSetpoint. Outputs: ReferenceTrajectory (every cycle), NavigatorStatus, MissionResult
(one per reached item, on change and at 1 Hz: subscribe queued to see every
MISSION_ITEM_REACHED), StatusText, VehicleCommand (internal DO_SET_HOME from mission items,
source_system 0). At the first update the stored plans are republished as Mission topics
so the MAVLink layer and the geofence see what survived a restart.

opts: storage_dir (persist plans there, reload at start), origin (LocalProjection of the
estimator's NED origin, default PX4 SITL home).
"""
from __future__ import annotations

from flightstack import mav_enums as mav
from flightstack.lib.geo import LocalProjection
from flightstack.lib.navigator.mission_store import MissionStore
from flightstack.lib.navigator.navigator import Navigator, NavigatorInputs
from flightstack.modules.navigator.config import navigator_config
from flightstack.topics import (FlightEnvelope, HomePosition, ManualControl, Mission, MissionResult, MissionType,
                                NavigatorCommand, NavigatorStatus, OffboardSetpoint, ReferenceTrajectory,
                                StatusText, VehicleCommand, VehicleLandDetected, VehicleState, VehicleStatus)


class NavigatorModule:
    name = "navigator"
    rate_hz = 20.0
    reads = (VehicleStatus, VehicleState, VehicleLandDetected, HomePosition, NavigatorCommand, Mission,
             ManualControl, OffboardSetpoint, FlightEnvelope)
    writes = (ReferenceTrajectory, NavigatorStatus, MissionResult, StatusText, VehicleCommand, Mission)

    def __init__(self, bus, params, model, **opts):
        self.bus, self.params, self.model = bus, params, model
        self.store = MissionStore(opts.get("storage_dir"))
        self.core = Navigator(navigator_config(params, model), opts.get("origin") or LocalProjection(),
                              self.store)
        self._generation = params.generation
        self._cmd_sub = bus.subscribe(NavigatorCommand, maxlen=64)
        self._mission_sub = bus.subscribe(Mission, maxlen=16)
        self._republished = False

    def update_params(self) -> None:
        if self.params.generation != self._generation:
            self._generation = self.params.generation
            self.core.set_params(navigator_config(self.params, self.model))

    def update(self, now_us: int) -> None:
        b = self.bus
        self.update_params()
        if not self._republished:
            self._republished = True
            for e in self.store.load_errors:
                b.publish(StatusText(now_us, f"Mission storage: {e}", mav.SEVERITY_WARNING))
            for t in (MissionType.MISSION, MissionType.FENCE, MissionType.RALLY):
                m = self.store.get(t)
                if m is not None and m.items:
                    b.publish(m)
        inp = NavigatorInputs(status=b.latest(VehicleStatus), state=b.latest(VehicleState),
                              land=b.latest(VehicleLandDetected), home=b.latest(HomePosition),
                              commands=tuple(self._cmd_sub.drain()), missions=tuple(self._mission_sub.drain()),
                              manual=b.latest(ManualControl), offboard=b.latest(OffboardSetpoint),
                              envelope=b.latest(FlightEnvelope))
        out = self.core.step(now_us, inp)
        for t in out.texts:
            b.publish(StatusText(now_us, t, mav.SEVERITY_INFO))
        for c in out.commands:
            b.publish(c)
        if out.reference is not None:
            b.publish(out.reference)
        b.publish(out.status)
        for r in out.mission_results:
            b.publish(r)
