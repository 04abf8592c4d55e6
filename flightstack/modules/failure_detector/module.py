"""FailureDetectorModule: wires IMU, state and motor commands to the FDI core (never an injection)."""
from __future__ import annotations

from flightstack.bus import Bus
from flightstack.lib.failure_detector.failure_detector import FailureDetector, FailureDetectorInputs
from flightstack.model.m4 import M4Model
from flightstack.modules.envelope.config import battery_share
from flightstack.modules.failure_detector.config import failure_detector_config
from flightstack.params import ParamStore
from flightstack.topics import (ActuatorMotors, ArmingState, BatteryStatus, FailureDetectorStatus, HomePosition,
                                NavigatorStatus, SensorImu, StatusText, VehicleLandDetected, VehicleState,
                                VehicleStatus, Wind)

GROUND_CLEARANCE_M = 1.0  # below this height in a landing, contact forces may begin


class FailureDetectorModule:
    name = "failure_detector"
    rate_hz = 250.0
    reads = (SensorImu, ActuatorMotors, VehicleStatus, VehicleLandDetected, NavigatorStatus, VehicleState,
             HomePosition, BatteryStatus)
    writes = (FailureDetectorStatus, Wind, StatusText)
    wind_period_us = 100_000  # PX4 publishes its wind estimate at the estimator's rate; 10 Hz is enough here

    def __init__(self, bus: Bus, params: ParamStore, model: M4Model, **opts):
        self.bus, self.params, self.model = bus, params, model
        self.core = FailureDetector(model, self.rate_hz, failure_detector_config(params), posture=opts.get("posture"))
        self._generation = params.generation
        self._imu = bus.subscribe(SensorImu, maxlen=32)
        self._motors = bus.subscribe(ActuatorMotors, maxlen=32)
        self._next_wind_us = 0

    def update_params(self) -> None:
        if self.params.generation != self._generation:
            self._generation = self.params.generation
            self.core.configure(failure_detector_config(self.params))

    def update(self, now_us: int) -> None:
        self.update_params()
        b = self.bus
        vs = b.latest(VehicleStatus)
        ld = b.latest(VehicleLandDetected)
        nav = b.latest(NavigatorStatus)
        st = b.latest(VehicleState)
        home = b.latest(HomePosition)
        # Ground contact forces look like lost thrust: learn only clear of the ground, so
        # not while (maybe) landed nor in the last metre of a landing.
        low = st is None or home is None or home.p_N[2] - st.p_N[2] < GROUND_CLEARANCE_M
        near_ground = (ld is not None and (ld.landed or ld.maybe_landed)) or \
            (nav is not None and nav.landing and low)
        inp = FailureDetectorInputs(
            imu=self._imu.drain(), state=st,
            motor_commands=[(m.timestamp_us, m.T) for m in self._motors.drain()],
            armed=vs is not None and vs.arming_state == ArmingState.ARMED,
            landed=bool(near_ground), thrust_scale=battery_share(self.params, b.latest(BatteryStatus)))
        status, texts = self.core.step(now_us, inp)
        b.publish(status)
        if now_us >= self._next_wind_us:
            self._next_wind_us = now_us + self.wind_period_us
            b.publish(self.core.wind_status(now_us))
        for t in texts:
            b.publish(t)
