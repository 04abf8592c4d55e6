"""What a scenario flies: its mission items (built from the scenario's kind, or read from a
mission file), the reference path for the cross-track error, the scored waypoints and the
landing goal."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flightstack import mav_enums as mav
from flightstack.lib.geo import LocalProjection
from flightstack.lib.navigator.items import has_horizontal, item_position_ned
from flightstack.topics import MissionItem
from sitl.scenarios.schema import Scenario, ScenarioError


@dataclass
class Plan:
    items: tuple[MissionItem, ...]
    path_N: np.ndarray  # reference polyline for cross-track error
    waypoints_N: np.ndarray  # points whose closest approach is scored
    goal_N: np.ndarray | None  # landing goal (x, y), if the plan lands
    corner_N: np.ndarray | None = None
    wp_item_seq: tuple[int, ...] = ()  # mission seq of each scored waypoint
    takeoff_alt_m: float | None = None  # a mission file's own take-off altitude


def _item(seq, command, proj: LocalProjection | None = None, p_N=None, alt_rel=0.0, **params) -> MissionItem:
    x = y = 0
    frame = mav.FRAME_MISSION
    z = 0.0
    if p_N is not None:
        lat, lon, _ = proj.to_geo(p_N[0], p_N[1], 0.0)
        x, y = int(round(lat * 1e7)), int(round(lon * 1e7))
        frame, z = mav.FRAME_GLOBAL_RELATIVE_ALT_INT, float(alt_rel)
    return MissionItem(seq=seq, frame=frame, command=command, x=x, y=y, z=z,
                       current=1 if seq == 0 else 0, **params)


def build_plan(scn: Scenario, proj: LocalProjection) -> Plan:
    alt = scn.takeoff_alt_m
    start = np.array([0.0, 0.0, -alt])
    if scn.kind == "hover":
        return Plan(items=(), path_N=start[None, :], waypoints_N=np.zeros((0, 3)), goal_N=None)
    items: list[MissionItem] = [_item(0, mav.NAV_TAKEOFF, proj, start, alt)]
    if scn.kind == "waypoints":
        w = scn.waypoints
        pts = np.array(w.points_N, dtype=float)
        items.append(_item(1, mav.DO_CHANGE_SPEED, param1=1.0, param2=w.speed_m_s, param3=-1.0))
        seqs = []
        for p in pts:
            seqs.append(len(items))
            items.append(_item(len(items), mav.NAV_WAYPOINT, proj, p, -p[2],
                               param1=w.hold_s, param2=w.acceptance_m))
        goal = None
        path = np.vstack([start, pts])
        if w.land:
            items.append(_item(len(items), mav.NAV_LAND, proj, pts[-1], 0.0))
            goal = pts[-1].copy()
            path = np.vstack([path, [pts[-1][0], pts[-1][1], 0.0]])
        return Plan(tuple(items), path, pts, goal, wp_item_seq=tuple(seqs))
    if scn.kind == "turn":
        tr = scn.turn
        corner = start + np.array([tr.entry_m, 0.0, 0.0])
        th = math.radians(tr.angle_deg)
        end = corner + tr.exit_m * np.array([math.cos(th), math.sin(th), 0.0])
        items.append(_item(1, mav.DO_CHANGE_SPEED, param1=1.0, param2=tr.speed_m_s, param3=-1.0))
        items.append(_item(2, mav.NAV_WAYPOINT, proj, corner, alt, param2=tr.acceptance_m))
        items.append(_item(3, mav.NAV_WAYPOINT, proj, end, alt, param2=1.0))
        return Plan(tuple(items), np.vstack([start, corner, end]), np.zeros((0, 3)), None,
                    corner_N=corner)
    if scn.kind == "mission":
        from flightstack.lib.mission_files import read_mission_file
        plan = read_mission_file(scn.mission_file)
        items = tuple(plan.mission)
        pts = _mission_points(items, proj)
        wps = np.array([p for p, it in zip(pts, items) if it.command == mav.NAV_WAYPOINT]) if pts else np.zeros((0, 3))
        lands = [it for it in items if it.command == mav.NAV_LAND]
        goal = np.array(pts[-1]) if lands and pts else None
        if items and items[-1].command == mav.NAV_RETURN_TO_LAUNCH:
            goal = np.zeros(3)  # RTL lands at home, where it armed
        tko = next((it for it in items if it.command == mav.NAV_TAKEOFF), None)
        tko_alt = None
        if tko is not None:
            tko_alt = tko.z if tko.frame in mav.RELATIVE_FRAMES else tko.z - proj.ref_alt_m
            start = np.array([0.0, 0.0, -tko_alt])
        return Plan(items, np.vstack([start, np.array(pts)]) if pts else start[None, :],
                    wps.reshape(-1, 3), goal, takeoff_alt_m=tko_alt)
    raise ScenarioError(f"{scn.source}: scenario.kind {scn.kind!r} is not flyable")


def _mission_points(items, proj: LocalProjection) -> list[list[float]]:
    """Where a mission file's take-off, waypoint and land items fly to, as the navigator reads
    them (items.item_position_ned): lat = lon = 0 on a take-off or land item means "here",
    i.e. home for the take-off and the previous point for a land; a land item ends on the ground."""
    pts: list[list[float]] = []
    for it in items:
        if it.frame in mav.GLOBAL_FRAMES and it.command in (mav.NAV_WAYPOINT, mav.NAV_TAKEOFF, mav.NAV_LAND):
            x, y, z = item_position_ned(it, proj, None)
            if not has_horizontal(it):
                x, y = (pts[-1][0], pts[-1][1]) if pts and it.command == mav.NAV_LAND else (0.0, 0.0)
            pts.append([x, y, 0.0 if it.command == mav.NAV_LAND else z])
    return pts
