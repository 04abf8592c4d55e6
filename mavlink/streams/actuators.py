"""ACTUATOR_OUTPUT_STATUS (on request, e.g. SET_MESSAGE_INTERVAL at 20 Hz as PX4's CI):
per-rotor PWM, 900 us for a stopped or disarmed rotor."""
from __future__ import annotations

import math

from flightstack.topics import ActuatorMotors
from mavlink.dialect import MAV
from mavlink.streams.base import Stream

DISARMED_PWM = 900.0


class ActuatorOutputStatus(Stream):
    name, msg_id, source = "ACTUATOR_OUTPUT_STATUS", MAV.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS, ActuatorMotors

    def make(self, ctx):
        a = ctx.latest(ActuatorMotors)
        pwm = [float(v) if math.isfinite(float(v)) else DISARMED_PWM for v in a.pwm_us][:32]
        return MAV.MAVLink_actuator_output_status_message(int(a.timestamp_us), len(pwm),
                                                          pwm + [0.0] * (32 - len(pwm)))
