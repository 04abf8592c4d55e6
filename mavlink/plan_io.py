"""Mission files for the GCS CLI: QGroundControl `.plan` JSON and `QGC WPL 110` text.

A stand-in until flightstack.lib.mission_files lands (then `read_plans` / `write_plans`
delegate to it). Plans are {mission_type: [MissionItem, ...]} in PX4 numbering; a
`.waypoints` file's row 0 is an ordinary first item (PX4), not home.
"""
from __future__ import annotations

import json
import math
import os

from flightstack.topics import MissionItem
from mavlink.dialect import GLOBAL_FRAMES, MISSION_FRAME

MISSION, FENCE, RALLY = 0, 1, 2
FENCE_POLY_INC, FENCE_POLY_EXC, FENCE_CIRCLE_INC, FENCE_CIRCLE_EXC, RALLY_POINT = 5001, 5002, 5003, 5004, 5100
REL_ALT = 3


def _xy(frame: int, v: float) -> int:
    if v is None or not math.isfinite(float(v)):
        return 0
    scale = 1e7 if frame in GLOBAL_FRAMES else (1.0 if frame == MISSION_FRAME else 1e4)
    return int(round(float(v) * scale))


def _from_xy(frame: int, v: int) -> float:
    scale = 1e7 if frame in GLOBAL_FRAMES else (1.0 if frame == MISSION_FRAME else 1e4)
    return v / scale


def _num(v, default=0.0) -> float:
    return float("nan") if v is None else float(default if v == "" else v)


def _item(seq, frame, command, params, autocontinue=1, mission_type=MISSION) -> MissionItem:
    p = [_num(v) for v in params] + [0.0] * (7 - len(params))
    return MissionItem(seq=seq, frame=int(frame), command=int(command), param1=p[0], param2=p[1], param3=p[2],
                       param4=p[3], x=_xy(int(frame), p[4]), y=_xy(int(frame), p[5]), z=p[6],
                       current=1 if (seq == 0 and mission_type == MISSION) else 0,
                       autocontinue=int(bool(autocontinue)), mission_type=mission_type)


def read_plans(path: str) -> dict[int, list[MissionItem]]:
    try:
        from flightstack.lib import mission_files  # noqa: F401  (switch over once it exists)
        if hasattr(mission_files, "read_plans"):
            return mission_files.read_plans(path)
    except ImportError:
        pass
    if not os.path.exists(path):
        raise ValueError(f"mission file {path} does not exist")
    with open(path, encoding="utf-8", errors="replace") as f:
        text = f.read()
    if text.lstrip().startswith("QGC WPL"):
        return {MISSION: _read_wpl(text, path)}
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: neither a QGC WPL file nor JSON ({e.msg} at line {e.lineno})") from None
    if not isinstance(doc, dict) or doc.get("fileType") != "Plan":
        raise ValueError(f"{path}: not a QGroundControl plan (fileType is not 'Plan')")
    return _read_plan(doc, path)


def _read_wpl(text: str, path: str) -> list[MissionItem]:
    items = []
    for n, line in enumerate(text.splitlines()[1:], start=2):
        if not line.strip():
            continue
        cols = line.replace("\t", " ").split()
        if len(cols) != 12:
            raise ValueError(f"{path} line {n}: expected 12 columns, got {len(cols)}")
        try:
            _, _, frame, cmd = (int(float(c)) for c in cols[:4])
            params = [float(c) for c in cols[4:11]]
            auto = int(float(cols[11]))
        except ValueError:
            raise ValueError(f"{path} line {n}: a column is not a number") from None
        items.append(_item(len(items), frame, cmd, params, auto))
    return items


def _read_plan(doc: dict, path: str) -> dict[int, list[MissionItem]]:
    plans: dict[int, list[MissionItem]] = {MISSION: [], FENCE: [], RALLY: []}
    for i, it in enumerate((doc.get("mission") or {}).get("items", [])):
        if it.get("type") != "SimpleItem":
            raise ValueError(f"{path}: mission item {i} is a {it.get('type')!r}; only SimpleItem is supported")
        params = it.get("params", [])
        if len(params) != 7:
            raise ValueError(f"{path}: mission item {i} needs 7 params, has {len(params)}")
        plans[MISSION].append(_item(len(plans[MISSION]), it.get("frame", REL_ALT), it["command"], params,
                                    it.get("autoContinue", True)))
    fence = doc.get("geoFence") or {}
    for poly in fence.get("polygons", []):
        cmd = FENCE_POLY_INC if poly.get("inclusion", True) else FENCE_POLY_EXC
        pts = poly.get("polygon", [])
        for lat, lon in pts:
            plans[FENCE].append(_item(len(plans[FENCE]), 0, cmd, [len(pts), 0, 0, 0, lat, lon, 0],
                                      mission_type=FENCE))
    for c in fence.get("circles", []):
        circ = c.get("circle", {})
        lat, lon = circ.get("center", [0, 0])
        cmd = FENCE_CIRCLE_INC if c.get("inclusion", True) else FENCE_CIRCLE_EXC
        plans[FENCE].append(_item(len(plans[FENCE]), 0, cmd, [circ.get("radius", 0), 0, 0, 0, lat, lon, 0],
                                  mission_type=FENCE))
    for pt in (doc.get("rallyPoints") or {}).get("points", []):
        plans[RALLY].append(_item(len(plans[RALLY]), REL_ALT, RALLY_POINT, [0, 0, 0, 0, pt[0], pt[1], pt[2]],
                                  mission_type=RALLY))
    return plans


def write_plans(path: str, plans: dict[int, list[MissionItem]], home=(47.397742, 8.545594, 488.0)) -> None:
    try:
        from flightstack.lib import mission_files
        if hasattr(mission_files, "write_plans"):
            return mission_files.write_plans(path, plans)
    except ImportError:
        pass
    mission = plans.get(MISSION, [])
    if path.endswith((".waypoints", ".txt")):
        lines = ["QGC WPL 110"]
        for it in mission:
            vals = [it.seq, it.current, it.frame, it.command, it.param1, it.param2, it.param3, it.param4,
                    _from_xy(it.frame, it.x), _from_xy(it.frame, it.y), it.z, it.autocontinue]
            lines.append("\t".join(f"{v:.8f}" if isinstance(v, float) else str(v) for v in vals))
        text = "\r\n".join(lines) + "\r\n"
    else:
        def p(v):
            return None if isinstance(v, float) and math.isnan(v) else v
        items = [{"type": "SimpleItem", "command": it.command, "frame": it.frame, "autoContinue": bool(it.autocontinue),
                  "doJumpId": i + 1,
                  "params": [p(it.param1), p(it.param2), p(it.param3), p(it.param4), _from_xy(it.frame, it.x),
                             _from_xy(it.frame, it.y), p(it.z)]} for i, it in enumerate(mission)]
        polygons, circles, cur = [], [], []
        for it in plans.get(FENCE, []):
            lat, lon = _from_xy(it.frame, it.x), _from_xy(it.frame, it.y)
            if it.command in (FENCE_POLY_INC, FENCE_POLY_EXC):
                cur.append([lat, lon])
                if len(cur) >= int(it.param1):
                    polygons.append({"polygon": cur, "inclusion": it.command == FENCE_POLY_INC, "version": 1})
                    cur = []
            elif it.command in (FENCE_CIRCLE_INC, FENCE_CIRCLE_EXC):
                circles.append({"circle": {"center": [lat, lon], "radius": it.param1},
                                "inclusion": it.command == FENCE_CIRCLE_INC, "version": 1})
        rally = [[_from_xy(it.frame, it.x), _from_xy(it.frame, it.y), it.z] for it in plans.get(RALLY, [])]
        doc = {"fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
               "mission": {"version": 2, "firmwareType": 12, "vehicleType": 2, "globalPlanAltitudeMode": 1,
                           "cruiseSpeed": 15, "hoverSpeed": 5, "plannedHomePosition": list(home), "items": items},
               "geoFence": {"version": 2, "circles": circles, "polygons": polygons},
               "rallyPoints": {"version": 2, "points": rally}}
        text = json.dumps(doc, indent=2)
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, path)
