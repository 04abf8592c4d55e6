"""MAV_CMD_INJECT_FAILURE decoded once: which motors or which sensor, and what happens to them.

The commander decodes a command to accept or refuse it; the SITL (plant effectiveness,
sensor dropout) decodes the FailureInjection the commander published with the same function,
so the two can never read a command differently. Nothing in the flight software reads an
injection: the failure detector must find a lost rotor from the IMU. Instance 0 means all
units of that kind, otherwise it is 1-based.
"""
from __future__ import annotations

from dataclasses import dataclass

from flightstack import mav_enums as mav

# The sensor units the SITL models -> SensorSuite names.
SENSOR_UNITS = {mav.FAILURE_UNIT_SENSOR_GYRO: "gyro", mav.FAILURE_UNIT_SENSOR_ACCEL: "accel",
                mav.FAILURE_UNIT_SENSOR_MAG: "mag", mav.FAILURE_UNIT_SENSOR_BARO: "baro",
                mav.FAILURE_UNIT_SENSOR_GPS: "gps"}
MOTOR_TYPES = (mav.FAILURE_TYPE_OK, mav.FAILURE_TYPE_OFF, mav.FAILURE_TYPE_SLOW)
SENSOR_TYPES = (mav.FAILURE_TYPE_OK, mav.FAILURE_TYPE_OFF)


@dataclass(frozen=True)
class DecodedFailure:
    failure_type: int
    instance: int
    motors: tuple[int, ...] = ()  # 0-based motor indices (SYSTEM_MOTOR)
    sensor: str | None = None  # SensorSuite name (sensor units)
    fraction: float = 1.0  # SLOW: share of the thrust lost

    @property
    def effectiveness(self) -> float:
        """The motors' thrust effectiveness afterwards: OK 1, OFF 0, SLOW 1 - fraction."""
        if self.failure_type == mav.FAILURE_TYPE_OFF:
            return 0.0
        if self.failure_type == mav.FAILURE_TYPE_SLOW:
            return 1.0 - self.fraction
        return 1.0

    @property
    def stop(self) -> bool | None:
        """OFF stops the motors, OK restarts them, SLOW leaves the stop state alone."""
        return {mav.FAILURE_TYPE_OFF: True, mav.FAILURE_TYPE_OK: False}.get(self.failure_type)

    def describe(self) -> str:
        if self.sensor is not None:
            what = self.sensor
        else:
            what = "all motors" if self.instance == 0 else f"motor {self.instance}"
        kind = {mav.FAILURE_TYPE_OK: "ok", mav.FAILURE_TYPE_OFF: "off",
                mav.FAILURE_TYPE_SLOW: f"slow (lose {self.fraction * 100:.0f}%)"}[self.failure_type]
        return f"{what} {kind}"


def decode(unit: int, failure_type: int, instance: int, fraction: float, n_motors: int
           ) -> DecodedFailure | int:
    """The failure, or the MAV_RESULT that refuses it (UNSUPPORTED for a unit or type we do
    not model, DENIED for an instance that does not exist or a SLOW fraction outside [0, 1])."""
    if unit == mav.FAILURE_UNIT_SYSTEM_MOTOR:
        if failure_type not in MOTOR_TYPES:
            return mav.RESULT_UNSUPPORTED
        if not 0 <= instance <= n_motors:
            return mav.RESULT_DENIED
        if failure_type == mav.FAILURE_TYPE_SLOW:
            if not (fraction == fraction and 0.0 <= fraction <= 1.0):  # NaN fails the first test
                return mav.RESULT_DENIED
        else:
            fraction = 1.0
        motors = tuple(range(n_motors)) if instance == 0 else (instance - 1,)
        return DecodedFailure(failure_type, instance, motors=motors, fraction=float(fraction))
    if unit in SENSOR_UNITS:
        if failure_type not in SENSOR_TYPES:
            return mav.RESULT_UNSUPPORTED
        if instance not in (0, 1):
            return mav.RESULT_DENIED
        return DecodedFailure(failure_type, instance, sensor=SENSOR_UNITS[unit])
    return mav.RESULT_UNSUPPORTED
