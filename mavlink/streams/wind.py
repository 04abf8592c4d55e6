"""WIND_COV: the wind the failure detector learns from drag, as PX4 sends its estimator's
(north and east, no vertical component, their summed variance, at the vehicle's altitude)."""
from __future__ import annotations

import math

from flightstack.topics import VehicleState, Wind
from mavlink.dialect import MAV
from mavlink.streams.base import Stream, clamp_int, finite


class WindCov(Stream):
    name, msg_id, source = "WIND_COV", MAV.MAVLINK_MSG_ID_WIND_COV, Wind

    def make(self, ctx):
        w = ctx.latest(Wind)
        s = ctx.latest(VehicleState)
        alt = ctx.geo(s.p_N)[2] if s is not None else math.nan
        var = finite(w.variance_north + w.variance_east, math.nan)
        return MAV.MAVLink_wind_cov_message(clamp_int(w.timestamp_sample_us, 0, 2**64 - 1), finite(w.windspeed_north),
                                            finite(w.windspeed_east), 0.0, var, 0.0, finite(alt, math.nan),
                                            0.0, 0.0)
