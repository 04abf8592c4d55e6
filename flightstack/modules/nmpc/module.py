"""NmpcModule: VehicleState + ReferenceTrajectory + FailureDetectorStatus + VehicleStatus ->
NmpcPlan, at 100 Hz (the mixer turns its joint accelerations into the one JointCommand).
The maths is flightstack.lib.nmpc.controller.

Effectiveness: FailureDetectorStatus.effectiveness (eta) is the one source; two knobs read it.
M4_NMPC_FAULT chooses what the NMPC plans with: 0 nothing (all rotors healthy), 1 eta (each
rotor's delivered thrust bounded by eta T_max, 0 below eta 0.05), 2 a disturbance wrench it
estimates itself. The plan is delivered thrust, published as it is. CA_FAILURE_MODE chooses
how the mixer, the one place that does it, turns delivered thrust into commands: 0 as if healthy, 1 flagged rotors removed, 2 eta (rotors below
M4_CA_ETA_MIN removed). So with M4_NMPC_FAULT 0 and CA_FAILURE_MODE 2 the mixer alone
compensates; with 1 and 0 the plan avoids a weak rotor but its commands are not scaled up; a
rotor with eta between 0.05 and M4_CA_ETA_MIN is planned by the NMPC and removed by the mixer,
which re-allocates its share."""
from __future__ import annotations

import math

from flightstack.bus import Bus
from flightstack.lib.nmpc.controller import NmpcController
from flightstack.model.m4 import M4Model
from flightstack.modules.envelope.config import battery_share
from flightstack.modules.nmpc.config import nmpc_config
from flightstack.params import ParamStore
from flightstack.topics import (ArmingState, BatteryStatus, ControlAllocatorStatus, FailureDetectorStatus,
                                NmpcPlan, ReferenceTrajectory, VehicleLandDetected, VehicleState, VehicleStatus,
                                Wind)

class NmpcModule:
    name = "nmpc"
    rate_hz = 100.0
    reads = (VehicleState, ReferenceTrajectory, FailureDetectorStatus, VehicleStatus, ControlAllocatorStatus,
             VehicleLandDetected, BatteryStatus, Wind)
    writes = (NmpcPlan,)

    def __init__(self, bus: Bus, params: ParamStore, model: M4Model, **opts):
        """opts: solver ('rti' | 'ipopt'), backend ('auto' | 'native' | 'osqp'), rate_hz,
        articulation ('full' | 'sagittal', overrides M4_ARTICULATION)."""
        self.bus, self.params, self.model = bus, params, model
        self.articulation = opts.get("articulation")
        self.solver = opts.get("solver", "rti")
        self.backend = opts.get("backend", "auto")
        if "rate_hz" in opts:
            self.rate_hz = float(opts["rate_hz"])
        self._generation = None
        self.controller: NmpcController | None = None
        self.last_plan: NmpcPlan | None = None
        self.update_params()

    def update_params(self) -> None:
        if self.params.generation == self._generation:
            return
        self._generation = self.params.generation
        cfg = nmpc_config(self.params, self.articulation)
        self._tilt_flt = math.radians(float(self.params.get("M4_NMPC_TILT_FLT")))
        self._wind_en = bool(self.params.get("M4_NMPC_WIND")) and cfg.rom_drag
        if self.controller is not None and self.controller.cfg == cfg:
            return
        # A new configuration builds a new OCP (compiled code is cached on disk by its hash);
        # the thrust limits come from the profile (cfg.limits), the physics from the model.
        self.controller = NmpcController(self.model, cfg, solver=self.solver, backend=self.backend)

    def _wind(self, w: Wind | None) -> tuple[float, float] | None:
        """The detector's wind for the ROM's drag, once it is learnt (finite, variance known)."""
        if not self._wind_en or w is None:
            return None
        n, e = w.windspeed_north, w.windspeed_east
        if not (math.isfinite(n) and math.isfinite(e) and math.isfinite(w.variance_north)):
            return None
        return n, e

    def update(self, now_us: int) -> None:
        self.update_params()
        b = self.bus
        vs = b.latest(VehicleStatus)
        armed = vs is not None and vs.arming_state == ArmingState.ARMED
        fd = b.latest(FailureDetectorStatus)
        applied = None
        alloc = b.latest(ControlAllocatorStatus)
        if self.controller.observer is not None and alloc is not None:
            applied = alloc.thrust_delivered_N  # delivered, as the mixer believes it
        ld = b.latest(VehicleLandDetected)
        landed = ld is not None and (ld.landed or ld.maybe_landed)
        # Each rotor's reachable thrust at the measured pack voltage bounds the plan.
        share = battery_share(self.params, b.latest(BatteryStatus))
        # While a rotor is flagged failed the plan banks no further than M4_NMPC_TILT_FLT.
        degraded = fd is not None and fd.motor_failure_mask != 0
        self.controller.set_tilt_max(self._tilt_flt if degraded else None)
        plan = self.controller.step(now_us, b.latest(VehicleState), b.latest(ReferenceTrajectory),
                                    fd.effectiveness if fd is not None else None, armed, applied, landed,
                                    thrust_scale=share, wind_N=self._wind(b.latest(Wind)))
        self.last_plan = plan
        b.publish(plan)
