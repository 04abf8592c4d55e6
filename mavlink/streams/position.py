"""Position telemetry: LOCAL_POSITION_NED, GLOBAL_POSITION_INT, GPS_RAW_INT, HOME_POSITION,
ALTITUDE, VFR_HUD. Geodetic values come from the local NED estimate projected about home
(flightstack.lib.geo), so they agree with HOME_POSITION by construction."""
from __future__ import annotations

import math

import numpy as np

from flightstack.lib.rotation import quat_to_euler
from flightstack.topics import ActuatorMotors, SensorBaro, SensorGps, VehicleState
from mavlink.dialect import MAV
from mavlink.streams.base import Stream, clamp_int, finite

I32, U16 = (-2**31, 2**31 - 1), (0, 65535)


def _heading_cdeg(q) -> int:
    yaw = float(quat_to_euler(q)[2])
    return clamp_int(math.degrees(yaw) % 360.0 * 100, 0, 35999)


class LocalPositionNed(Stream):
    name, msg_id, source = "LOCAL_POSITION_NED", MAV.MAVLINK_MSG_ID_LOCAL_POSITION_NED, VehicleState

    def make(self, ctx):
        s = ctx.latest(VehicleState)
        p, v = s.p_N, s.v_N
        return MAV.MAVLink_local_position_ned_message(ctx.time_boot_ms, float(p[0]), float(p[1]), float(p[2]),
                                                      float(v[0]), float(v[1]), float(v[2]))


class GlobalPositionInt(Stream):
    name, msg_id, source = "GLOBAL_POSITION_INT", MAV.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, VehicleState

    def make(self, ctx):
        s = ctx.latest(VehicleState)
        lat, lon, alt = ctx.geo(s.p_N)
        rel = alt - ctx.home_alt()
        v = s.v_N
        return MAV.MAVLink_global_position_int_message(
            ctx.time_boot_ms, clamp_int(lat * 1e7, *I32), clamp_int(lon * 1e7, *I32), clamp_int(alt * 1000, *I32),
            clamp_int(rel * 1000, *I32), clamp_int(v[0] * 100, -32768, 32767), clamp_int(v[1] * 100, -32768, 32767),
            clamp_int(v[2] * 100, -32768, 32767), _heading_cdeg(s.q_NB))


class GpsRawInt(Stream):
    name, msg_id, source = "GPS_RAW_INT", MAV.MAVLINK_MSG_ID_GPS_RAW_INT, SensorGps

    def make(self, ctx):
        g = ctx.latest(SensorGps)
        vn, ve = float(g.v_N[0]), float(g.v_N[1])
        speed = math.hypot(vn, ve)
        cog = clamp_int(math.degrees(math.atan2(ve, vn)) % 360.0 * 100, 0, 35999) if speed > 0.1 else 65535
        return MAV.MAVLink_gps_raw_int_message(
            int(g.timestamp_sample_us), clamp_int(g.fix_type, 0, 8), clamp_int(g.lat_deg * 1e7, *I32),
            clamp_int(g.lon_deg * 1e7, *I32), clamp_int(g.alt_m * 1000, *I32),
            clamp_int(g.eph_m * 100, *U16, 65535), clamp_int(g.epv_m * 100, *U16, 65535),
            clamp_int(speed * 100, *U16, 65535), cog, clamp_int(g.satellites, 0, 255, 255),
            clamp_int(g.alt_m * 1000, *I32), clamp_int(g.eph_m * 1000, 0, 2**32 - 1),
            clamp_int(g.epv_m * 1000, 0, 2**32 - 1), 0, 0, 0)


class HomePositionStream(Stream):
    name, msg_id = "HOME_POSITION", MAV.MAVLINK_MSG_ID_HOME_POSITION

    def make(self, ctx):
        h = ctx.home()
        if h is None:
            return None
        p = h.p_N
        return MAV.MAVLink_home_position_message(
            clamp_int(h.lat_deg * 1e7, *I32), clamp_int(h.lon_deg * 1e7, *I32), clamp_int(h.alt_m * 1000, *I32),
            float(p[0]), float(p[1]), float(p[2]), [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, int(h.timestamp_us))


class Altitude(Stream):
    name, msg_id, source = "ALTITUDE", MAV.MAVLINK_MSG_ID_ALTITUDE, VehicleState

    def make(self, ctx):
        s = ctx.latest(VehicleState)
        _, _, alt = ctx.geo(s.p_N)
        baro = ctx.latest(SensorBaro)
        monotonic = float(baro.alt_m) if baro is not None else alt
        return MAV.MAVLink_altitude_message(int(ctx.now_us), monotonic, alt, -float(s.p_N[2]),
                                            alt - ctx.home_alt(), math.nan, math.nan)


class VfrHud(Stream):
    name, msg_id, source = "VFR_HUD", MAV.MAVLINK_MSG_ID_VFR_HUD, VehicleState

    def make(self, ctx):
        s = ctx.latest(VehicleState)
        _, _, alt = ctx.geo(s.p_N)
        ground = math.hypot(float(s.v_N[0]), float(s.v_N[1]))
        motors = ctx.latest(ActuatorMotors)
        throttle = 0
        if motors is not None and len(motors.control):
            c = np.nan_to_num(np.asarray(motors.control, dtype=float), nan=0.0)
            throttle = clamp_int(float(np.mean(c)) * 100, 0, 100)
        return MAV.MAVLink_vfr_hud_message(ground, ground, _heading_cdeg(s.q_NB) // 100, throttle, alt,
                                           -finite(s.v_N[2], 0.0))
