"""Geofence: the GF_MAX_HOR_DIST / GF_MAX_VER_DIST cylinder around home plus the circle and
polygon fences of a FENCE plan (PX4 geofence.cpp semantics: inside at least one inclusion
area, if there is any, and outside every exclusion area)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flightstack import mav_enums as mav
from flightstack.lib.geo import LocalProjection
from flightstack.topics import MissionItem

POLYGON_COMMANDS = (mav.NAV_FENCE_POLYGON_VERTEX_INCLUSION, mav.NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
CIRCLE_COMMANDS = (mav.NAV_FENCE_CIRCLE_INCLUSION, mav.NAV_FENCE_CIRCLE_EXCLUSION)
FENCE_COMMANDS = POLYGON_COMMANDS + CIRCLE_COMMANDS + (mav.NAV_FENCE_RETURN_POINT,)


class FenceError(ValueError):
    def __init__(self, index: int, code: int, text: str):
        super().__init__(f"item {index}: {text}")
        self.index, self.code = index, code


@dataclass(frozen=True)
class FenceShape:
    inclusion: bool
    latlon_deg: tuple[tuple[float, float], ...]  # polygon vertices, or (center,) for a circle
    radius_m: float = 0.0  # > 0 for a circle
    first_index: int = 0

    @property
    def is_circle(self) -> bool:
        return self.radius_m > 0


def parse_fence(items: tuple[MissionItem, ...] | list[MissionItem]) -> list[FenceShape]:
    """FENCE items -> shapes. Raises FenceError naming the item on inconsistent polygons,
    bad radii or coordinates."""
    shapes: list[FenceShape] = []
    i, n = 0, len(items)
    while i < n:
        it = items[i]
        if it.command == mav.NAV_FENCE_RETURN_POINT:
            _latlon(it, i)
            i += 1
        elif it.command in CIRCLE_COMMANDS:
            if not (math.isfinite(it.param1) and it.param1 > 0):
                raise FenceError(i, mav.MISSION_INVALID_PARAM1, f"circle radius {it.param1} must be > 0")
            shapes.append(FenceShape(it.command == mav.NAV_FENCE_CIRCLE_INCLUSION, (_latlon(it, i),),
                                     float(it.param1), i))
            i += 1
        elif it.command in POLYGON_COMMANDS:
            count = it.param1
            if not (math.isfinite(count) and count >= 3 and float(count).is_integer()):
                raise FenceError(i, mav.MISSION_INVALID_PARAM1, f"polygon vertex count {count} must be >= 3")
            count = int(count)
            if i + count > n:
                raise FenceError(i, mav.MISSION_INVALID, f"polygon needs {count} vertices, only {n - i} items left")
            verts = []
            for j in range(i, i + count):
                v = items[j]
                if v.command != it.command or v.param1 != it.param1:
                    raise FenceError(j, mav.MISSION_INVALID, "polygon vertex does not match its polygon's "
                                     "command / vertex count")
                verts.append(_latlon(v, j))
            shapes.append(FenceShape(it.command == mav.NAV_FENCE_POLYGON_VERTEX_INCLUSION, tuple(verts), 0.0, i))
            i += count
        else:
            raise FenceError(i, mav.MISSION_UNSUPPORTED, f"command {it.command} is not a fence item")
    return shapes


def _latlon(it: MissionItem, index: int) -> tuple[float, float]:
    lat, lon = float(it.x) * 1e-7, float(it.y) * 1e-7
    if not (math.isfinite(lat) and -90.0 <= lat <= 90.0):
        raise FenceError(index, mav.MISSION_INVALID_PARAM5_X, f"latitude {lat} out of range")
    if not (math.isfinite(lon) and -180.0 <= lon <= 180.0):
        raise FenceError(index, mav.MISSION_INVALID_PARAM6_Y, f"longitude {lon} out of range")
    return lat, lon


def point_in_polygon(x: float, y: float, poly: np.ndarray) -> bool:
    """Ray casting in the local N-E plane; poly is [n, 2]."""
    inside = False
    n = len(poly)
    for k in range(n):
        x1, y1 = poly[k]
        x2, y2 = poly[(k + 1) % n]
        if (y1 > y) != (y2 > y):
            x_cross = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
            if x < x_cross:
                inside = not inside
    return inside


class Geofence:
    def __init__(self, items=(), projection: LocalProjection | None = None):
        self.projection = projection or LocalProjection()
        self.set_fence(items)

    def set_fence(self, items) -> None:
        self.shapes = parse_fence(tuple(items))
        self._local = []
        for s in self.shapes:
            pts = np.array([self.projection.to_ned(lat, lon, self.projection.ref_alt_m)[:2]
                            for lat, lon in s.latlon_deg])
            self._local.append(pts)

    def inside_shapes(self, p_N) -> bool:
        x, y = float(p_N[0]), float(p_N[1])
        had_inclusion = inside_inclusion = False
        for s, pts in zip(self.shapes, self._local):
            if s.is_circle:
                inside = math.hypot(x - pts[0, 0], y - pts[0, 1]) <= s.radius_m
            else:
                inside = point_in_polygon(x, y, pts)
            if s.inclusion:
                had_inclusion = True
                inside_inclusion |= inside
            elif inside:
                return False
        return inside_inclusion or not had_inclusion

    def breach(self, p_N, home_p_N, max_hor_m: float, max_ver_m: float) -> str | None:
        """Why p_N is outside the fence, or None."""
        if home_p_N is not None:
            d_hor = math.hypot(p_N[0] - home_p_N[0], p_N[1] - home_p_N[1])
            if max_hor_m > 0 and d_hor > max_hor_m:
                return f"{d_hor:.1f} m from home > GF_MAX_HOR_DIST {max_hor_m:g} m"
            height = home_p_N[2] - p_N[2]
            if max_ver_m > 0 and height > max_ver_m:
                return f"{height:.1f} m above home > GF_MAX_VER_DIST {max_ver_m:g} m"
        if not self.inside_shapes(p_N):
            return "outside the fence area"
        return None
