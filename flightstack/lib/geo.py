"""Geodetic <-> local NED, as PX4's map_projection (azimuthal equidistant on a sphere)."""
from __future__ import annotations

import math
from dataclasses import dataclass

EARTH_RADIUS_M = 6371000.0

# PX4 SITL's default home.
HOME_LAT_DEG = 47.397742
HOME_LON_DEG = 8.545594
HOME_ALT_M = 488.0


@dataclass(frozen=True)
class LocalProjection:
    """Reference point for NED <-> lat/lon; altitude is AMSL with z = ref_alt - alt."""

    ref_lat_deg: float = HOME_LAT_DEG
    ref_lon_deg: float = HOME_LON_DEG
    ref_alt_m: float = HOME_ALT_M

    def to_ned(self, lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
        lat0, lon0 = math.radians(self.ref_lat_deg), math.radians(self.ref_lon_deg)
        lat, lon = math.radians(lat_deg), math.radians(lon_deg)
        cos_c = math.sin(lat0) * math.sin(lat) + math.cos(lat0) * math.cos(lat) * math.cos(lon - lon0)
        cos_c = max(-1.0, min(1.0, cos_c))
        c = math.acos(cos_c)
        k = c / math.sin(c) if c > 1e-12 else 1.0
        x = k * (math.cos(lat0) * math.sin(lat) - math.sin(lat0) * math.cos(lat) * math.cos(lon - lon0))
        y = k * math.cos(lat) * math.sin(lon - lon0)
        return x * EARTH_RADIUS_M, y * EARTH_RADIUS_M, self.ref_alt_m - alt_m

    def to_geo(self, x_m: float, y_m: float, z_m: float) -> tuple[float, float, float]:
        lat0, lon0 = math.radians(self.ref_lat_deg), math.radians(self.ref_lon_deg)
        xr, yr = x_m / EARTH_RADIUS_M, y_m / EARTH_RADIUS_M
        c = math.hypot(xr, yr)
        if c < 1e-15:
            return self.ref_lat_deg, self.ref_lon_deg, self.ref_alt_m - z_m
        sin_c, cos_c = math.sin(c), math.cos(c)
        lat = math.asin(cos_c * math.sin(lat0) + xr * sin_c * math.cos(lat0) / c)
        lon = lon0 + math.atan2(yr * sin_c, c * math.cos(lat0) * cos_c - xr * math.sin(lat0) * sin_c)
        return math.degrees(lat), math.degrees(lon), self.ref_alt_m - z_m
