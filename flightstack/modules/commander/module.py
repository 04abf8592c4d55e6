"""CommanderModule: wires topics into the pure Commander (flightstack.lib.commander).

Inputs: VehicleCommand (queued: every command gets exactly one VehicleCommandAck),
VehicleState, EstimatorStatus, SensorGps, BatteryStatus, FailureDetectorStatus,
ActuatorMotors, NavigatorStatus, MissionResult, GcsHeartbeat, OffboardSetpoint (queued),
ManualControl, Mission (queued; FENCE plans feed the geofence).
Outputs: VehicleStatus and VehicleLandDetected (on change and at 2 Hz), HomePosition (on
change), VehicleCommandAck, StatusText, NavigatorCommand, FailureInjection.

opts: origin = LocalProjection of the estimator's NED origin (default PX4 SITL home).
"""
from __future__ import annotations

from flightstack.lib.commander.commander import Commander, CommanderInputs
from flightstack.lib.geo import LocalProjection
from flightstack.modules.commander.config import commander_config
from flightstack.topics import (ActuatorMotors, BatteryStatus, EstimatorStatus, FailureDetectorStatus,
                                FailureInjection, GcsHeartbeat, HomePosition, ManualControl, Mission,
                                MissionResult, MissionType, NavigatorCommand, NavigatorStatus,
                                OffboardSetpoint, SensorGps, StatusText, VehicleCommand, VehicleCommandAck,
                                VehicleLandDetected, VehicleState, VehicleStatus)

PERIODIC_US = 500_000


class CommanderModule:
    name = "commander"
    rate_hz = 50.0
    reads = (VehicleCommand, OffboardSetpoint, Mission, VehicleState, EstimatorStatus, SensorGps,
             BatteryStatus, FailureDetectorStatus, ActuatorMotors, NavigatorStatus, MissionResult,
             GcsHeartbeat, ManualControl)
    writes = (VehicleStatus, VehicleLandDetected, HomePosition, VehicleCommandAck, StatusText,
              NavigatorCommand, FailureInjection)

    def __init__(self, bus, params, model, **opts):
        self.bus, self.params, self.model = bus, params, model
        origin = opts.get("origin") or LocalProjection()
        self.core = Commander(commander_config(params), weight_N=model.weight_N, origin=origin)
        self._generation = params.generation
        self._cmd_sub = bus.subscribe(VehicleCommand, maxlen=256)
        self._of_sub = bus.subscribe(OffboardSetpoint, maxlen=256)
        self._mission_sub = bus.subscribe(Mission, maxlen=16)
        self._last_status = None
        self._last_land = None
        self._last_pub_us = -PERIODIC_US

    def update_params(self) -> None:
        if self.params.generation != self._generation:
            self._generation = self.params.generation
            self.core.set_params(commander_config(self.params))

    def update(self, now_us: int) -> None:
        self.update_params()
        for m in self._mission_sub.drain():
            if m.mission_type == MissionType.FENCE:
                self.core.set_fence(m.items)
        b = self.bus
        inp = CommanderInputs(
            commands=tuple(self._cmd_sub.drain()), state=b.latest(VehicleState),
            estimator=b.latest(EstimatorStatus), gps=b.latest(SensorGps), battery=b.latest(BatteryStatus),
            failure_detector=b.latest(FailureDetectorStatus), motors=b.latest(ActuatorMotors),
            navigator=b.latest(NavigatorStatus), mission_result=b.latest(MissionResult),
            gcs_heartbeat=b.latest(GcsHeartbeat), offboard_setpoints=tuple(self._of_sub.drain()),
            manual_control=b.latest(ManualControl))
        out = self.core.step(now_us, inp)
        for t in out.texts:
            b.publish(t)
        for a in out.acks:
            b.publish(a)
        for f in out.failures:
            b.publish(f)
        for c in out.nav_commands:
            b.publish(c)
        if out.home is not None:
            b.publish(out.home)
        periodic = now_us - self._last_pub_us >= PERIODIC_US
        s, l = out.status, out.land
        if periodic or self._last_status is None or _status_key(s) != _status_key(self._last_status):
            b.publish(s)
            self._last_status = s
        if periodic or self._last_land is None or _land_key(l) != _land_key(self._last_land):
            b.publish(l)
            self._last_land = l
        if periodic:
            self._last_pub_us = now_us


def _status_key(s):
    return (s.nav_state, s.arming_state, s.failsafe, s.failsafe_action, s.prearm_ok)


def _land_key(l):
    return (l.landed, l.maybe_landed, l.landed_state)
