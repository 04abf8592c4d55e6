"""MAV_CMD_INJECT_FAILURE decoded once, for the commander (accept/refuse) and the SITL (apply)."""
import math

import pytest

from flightstack import mav_enums as mav
from flightstack.lib.failure_injection import decode

MOTOR, OK, OFF, SLOW = mav.FAILURE_UNIT_SYSTEM_MOTOR, mav.FAILURE_TYPE_OK, mav.FAILURE_TYPE_OFF, mav.FAILURE_TYPE_SLOW


def test_motor_failures_name_their_motors_and_effectiveness():
    d = decode(MOTOR, OFF, 0, 1.0, 4)
    assert (d.motors, d.effectiveness, d.stop, d.describe()) == ((0, 1, 2, 3), 0.0, True, "all motors off")
    d = decode(MOTOR, SLOW, 3, 0.25, 4)
    assert (d.motors, d.effectiveness, d.stop, d.describe()) == ((2,), 0.75, None, "motor 3 slow (lose 25%)")
    d = decode(MOTOR, OK, 4, float("nan"), 4)  # the fraction only matters for SLOW
    assert (d.motors, d.effectiveness, d.stop, d.fraction) == ((3,), 1.0, False, 1.0)


def test_sensor_failures_name_the_sensor():
    d = decode(mav.FAILURE_UNIT_SENSOR_GPS, OFF, 0, 1.0, 4)
    assert (d.sensor, d.stop, d.motors, d.describe()) == ("gps", True, (), "gps off")
    assert decode(mav.FAILURE_UNIT_SENSOR_GYRO, OK, 1, 1.0, 4).sensor == "gyro"


@pytest.mark.parametrize("unit,ftype,inst,frac,result", [
    (MOTOR, SLOW, 2, 1.5, mav.RESULT_DENIED),  # a fraction outside [0, 1]
    (MOTOR, SLOW, 2, math.nan, mav.RESULT_DENIED),
    (MOTOR, OFF, 5, 1.0, mav.RESULT_DENIED),  # no motor 5 on a quad
    (MOTOR, OFF, -1, 1.0, mav.RESULT_DENIED),
    (MOTOR, 2, 1, 1.0, mav.RESULT_UNSUPPORTED),  # FAILURE_TYPE_STUCK: not modelled
    (mav.FAILURE_UNIT_SENSOR_BARO, SLOW, 0, 0.5, mav.RESULT_UNSUPPORTED),
    (mav.FAILURE_UNIT_SENSOR_MAG, OFF, 2, 1.0, mav.RESULT_DENIED),  # one magnetometer
    (7, OFF, 0, 1.0, mav.RESULT_UNSUPPORTED),  # SENSOR_AIRSPEED: not modelled
])
def test_refusals_carry_the_mav_result(unit, ftype, inst, frac, result):
    assert decode(unit, ftype, inst, frac, 4) == result
