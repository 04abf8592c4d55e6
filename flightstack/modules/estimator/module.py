"""EstimatorModule: wires the sensor topics into the EKF (flightstack.lib.ekf.Estimator).

Inputs (queued, every sample used, in sample-time order): SensorImu, SensorGps, SensorBaro,
SensorMag, JointEncoders, and VehicleLandDetected from the land detector (the estimator's only
knowledge of being on the ground: zero-velocity fusion while landed and at rest). Outputs:
VehicleState after each update that brought IMU data (none until ground alignment is done;
timestamp_sample_us = the IMU sample time), EstimatorStatus every update and EstimatorStates
(PX4 estimator_states) every STATES_PERIOD_US.

opts: origin (or projection) = LocalProjection of the NED origin (default PX4 SITL home).
"""
from __future__ import annotations

from flightstack.lib.ekf import Estimator
from flightstack.lib.geo import LocalProjection
from flightstack.modules.estimator.config import estimator_config
from flightstack.topics import (EstimatorStates, EstimatorStatus, JointEncoders, SensorBaro, SensorGps,
                                SensorImu, SensorMag, VehicleLandDetected, VehicleState)

SENSOR_TOPICS = (SensorImu, SensorGps, SensorBaro, SensorMag, JointEncoders, VehicleLandDetected)
STATES_PERIOD_US = 20_000  # 50 Hz: enough to see the states move, cheap at 250 Hz


class EstimatorModule:
    name = "estimator"
    rate_hz = 250.0
    reads = SENSOR_TOPICS
    writes = (VehicleState, EstimatorStatus, EstimatorStates)

    def __init__(self, bus, params, model=None, **opts):
        self.bus, self.params, self.model = bus, params, model
        origin = opts.get("origin") or opts.get("projection") or LocalProjection()
        self.core = Estimator(estimator_config(params), origin)
        self._generation = params.generation
        self._subs = [bus.subscribe(t, maxlen=1024) for t in SENSOR_TOPICS]
        self._last_state_t_us = None
        self._next_states_us = 0

    def update_params(self) -> None:
        if self.params.generation != self._generation:
            self._generation = self.params.generation
            self.core.configure(estimator_config(self.params))

    def update(self, now_us: int) -> None:
        self.update_params()
        samples = []
        for sub in self._subs:
            samples.extend(sub.drain())
        state, status = self.core.step(now_us, samples)
        if state is not None and state.timestamp_sample_us != self._last_state_t_us:
            self._last_state_t_us = state.timestamp_sample_us
            self.bus.publish(state)
        self.bus.publish(status)
        if state is not None and now_us >= self._next_states_us:
            self._next_states_us = now_us + STATES_PERIOD_US
            self.bus.publish(self.core.states(now_us))
