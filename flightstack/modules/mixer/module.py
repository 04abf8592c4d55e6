"""MixerModule: NMPC plan + state + failure detector -> ActuatorMotors, ControlAllocatorStatus,
JointCommand, at 250 Hz."""
from __future__ import annotations

from flightstack.bus import Bus
from flightstack.lib.allocation.mixer import Mixer, MixerInputs
from flightstack.model.m4 import M4Model
from flightstack.modules.envelope.config import battery_share
from flightstack.modules.mixer.config import mixer_config
from flightstack.params import ParamStore
from flightstack.topics import (ActuatorMotors, ArmingState, BatteryStatus, ControlAllocatorStatus,
                                FailureDetectorStatus, JointCommand, NmpcPlan, VehicleLandDetected, VehicleState,
                                VehicleStatus)

class MixerModule:
    name = "mixer"
    rate_hz = 250.0
    reads = (NmpcPlan, VehicleState, FailureDetectorStatus, VehicleStatus, VehicleLandDetected, BatteryStatus)
    writes = (ActuatorMotors, ControlAllocatorStatus, JointCommand)

    def __init__(self, bus: Bus, params: ParamStore, model: M4Model, **opts):
        """opts: posture (the stack's shared PostureTerms)."""
        self.bus, self.params, self.model = bus, params, model
        self.core = Mixer(model, mixer_config(params), posture=opts.get("posture"))
        self._generation = params.generation
        self.last = None  # the last MixerOutputs (tests, telemetry)

    def update_params(self) -> None:
        if self.params.generation != self._generation:
            self._generation = self.params.generation
            self.core.configure(mixer_config(self.params))

    def update(self, now_us: int) -> None:
        self.update_params()
        b = self.bus
        vs = b.latest(VehicleStatus)
        ld = b.latest(VehicleLandDetected)
        out = self.core.step(now_us, MixerInputs(
            armed=vs is not None and vs.arming_state == ArmingState.ARMED,
            plan=b.latest(NmpcPlan), state=b.latest(VehicleState),
            failure=b.latest(FailureDetectorStatus),
            landed=bool(ld.landed) if ld is not None else False,
            thrust_scale=battery_share(self.params, b.latest(BatteryStatus))))
        self.last = out
        b.publish(out.motors)
        b.publish(out.status)
        b.publish(out.joints)
