"""EstimatorModule: wires the sensor topics into the EKF (flightstack.lib.ekf.Estimator).

Inputs (queued, every sample used, in sample-time order): SensorImu, SensorGps, SensorBaro,
SensorMag, JointEncoders. Outputs: VehicleState after each update that brought IMU data
(none until ground alignment is done; timestamp_sample_us = the IMU sample time) and
EstimatorStatus every update.

opts: origin (or projection) = LocalProjection of the NED origin (default PX4 SITL home).
"""
from __future__ import annotations

from flightstack.lib.ekf import Estimator, EstimatorConfig
from flightstack.lib.geo import LocalProjection
from flightstack.topics import (EstimatorStatus, JointEncoders, SensorBaro, SensorGps, SensorImu, SensorMag,
                                VehicleState)

SENSOR_TOPICS = (SensorImu, SensorGps, SensorBaro, SensorMag, JointEncoders)


class EstimatorModule:
    name = "estimator"
    rate_hz = 250.0
    reads = SENSOR_TOPICS
    writes = (VehicleState, EstimatorStatus)

    def __init__(self, bus, params, model=None, **opts):
        self.bus, self.params, self.model = bus, params, model
        origin = opts.get("origin") or opts.get("projection") or LocalProjection()
        self.core = Estimator(EstimatorConfig.from_params(params), origin)
        self._generation = params.generation
        self._subs = [bus.subscribe(t, maxlen=1024) for t in SENSOR_TOPICS]
        self._last_state_t_us = None

    def update_params(self) -> None:
        self.core.configure(EstimatorConfig.from_params(self.params))
        self._generation = self.params.generation

    def update(self, now_us: int) -> None:
        if self.params.generation != self._generation:
            self.update_params()
        samples = []
        for sub in self._subs:
            samples.extend(sub.drain())
        state, status = self.core.step(now_us, samples)
        if state is not None and state.timestamp_sample_us != self._last_state_t_us:
            self._last_state_t_us = state.timestamp_sample_us
            self.bus.publish(state)
        self.bus.publish(status)
