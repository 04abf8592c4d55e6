"""Mission files: QGroundControl `.plan` JSON and `QGC WPL 110` `.waypoints` text
<-> MissionItems in PX4 numbering (seq 0 = first real item).

    plan = load_mission_file("missions/square_10m.plan")   # MissionPlan(mission, fence, rally, home)
    save_mission_file("out.waypoints", plan)              # by extension: .plan / .waypoints / .txt
    read_plans(path) -> {0: [...], 1: [...], 2: [...]}    # the MAVLink CLI's form
    write_plans(path, {0: [...]})

Conventions: lat/lon are degrees in the files and degrees * 1e7 in MissionItem.x/y (global
frames); a `.waypoints` row 0 is an ordinary first item (PX4, not ArduPilot's home); in a
`.plan`, DO_JUMP param1 is the target's doJumpId and becomes its seq on load (and back on
save); JSON null params are NaN. Every malformed input raises MissionFileError naming the
file and the item or line; nothing is half-read.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass

from flightstack import mav_enums as mav
from flightstack.lib.geo import HOME_ALT_M, HOME_LAT_DEG, HOME_LON_DEG
from flightstack.topics import MissionItem, MissionType

MISSION, FENCE, RALLY = int(MissionType.MISSION), int(MissionType.FENCE), int(MissionType.RALLY)
_FLOAT_TO_INT_FRAME = {mav.FRAME_GLOBAL: mav.FRAME_GLOBAL, mav.FRAME_GLOBAL_RELATIVE_ALT: mav.FRAME_GLOBAL_RELATIVE_ALT,
                       mav.FRAME_GLOBAL_INT: mav.FRAME_GLOBAL, mav.FRAME_GLOBAL_RELATIVE_ALT_INT: mav.FRAME_GLOBAL_RELATIVE_ALT}
_GLOBAL = set(mav.GLOBAL_FRAMES) | {10, 11}  # + terrain frames (refused later by validation)
_LOCAL = {1, 7, 8, 9, 20, 21}


class MissionFileError(ValueError):
    """An unreadable or malformed mission file; the message names the file and item/line."""


@dataclass(frozen=True)
class MissionPlan:
    mission: tuple[MissionItem, ...] = ()
    fence: tuple[MissionItem, ...] = ()
    rally: tuple[MissionItem, ...] = ()
    planned_home: tuple[float, float, float] | None = None  # lat, lon (deg), alt AMSL (m)
    cruise_speed: float = 15.0
    hover_speed: float = 5.0

    def by_type(self) -> dict[int, list[MissionItem]]:
        return {MISSION: list(self.mission), FENCE: list(self.fence), RALLY: list(self.rally)}


# ---- coordinate helpers ---------------------------------------------------------------
def _to_wire(frame: int, v: float) -> int:
    if not math.isfinite(v):
        return 0
    if frame in _GLOBAL:
        return int(round(v * 1e7))
    if frame in _LOCAL:
        return int(round(v * 1e4))
    return int(round(v))


def _from_wire(frame: int, v: int) -> float:
    if frame in _GLOBAL:
        return v / 1e7
    if frame in _LOCAL:
        return v / 1e4
    return float(v)


def _num(v, where: str) -> float:
    if v is None:
        return math.nan
    if isinstance(v, bool) or not isinstance(v, (int, float, str)):
        raise MissionFileError(f"{where}: {v!r} is not a number")
    try:
        return float(v)
    except ValueError:
        raise MissionFileError(f"{where}: {v!r} is not a number") from None


def _item(seq, frame, command, p, autocontinue=1, mission_type=MISSION, current=None) -> MissionItem:
    frame, command = int(frame), int(command)
    return MissionItem(seq=seq, frame=frame, command=command, param1=p[0], param2=p[1], param3=p[2],
                       param4=p[3], x=_to_wire(frame, p[4]), y=_to_wire(frame, p[5]), z=p[6],
                       current=(1 if seq == 0 and mission_type == MISSION else 0) if current is None else int(current),
                       autocontinue=int(bool(autocontinue)), mission_type=mission_type)


def _clean(v: float):
    return None if isinstance(v, float) and math.isnan(v) else v


# ---- QGC .plan ------------------------------------------------------------------------
def parse_plan(text: str, name: str = "<plan>") -> MissionPlan:
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise MissionFileError(f"{name}: not valid JSON ({e.msg} at line {e.lineno})") from None
    if not isinstance(doc, dict) or doc.get("fileType") != "Plan":
        raise MissionFileError(f"{name}: not a QGroundControl plan (fileType is not 'Plan')")
    mission = doc.get("mission") or {}
    if not isinstance(mission, dict):
        raise MissionFileError(f"{name}: 'mission' is not an object")
    raw = mission.get("items", [])
    if not isinstance(raw, list):
        raise MissionFileError(f"{name}: mission 'items' is not a list")
    simple = []
    for i, it in enumerate(raw):
        where = f"{name}: mission item {i}"
        if not isinstance(it, dict):
            raise MissionFileError(f"{where}: not an object")
        if it.get("type") != "SimpleItem":
            raise MissionFileError(f"{where}: {it.get('type')!r} items (survey, corridor, structure scan) "
                                   f"are not supported; only SimpleItem")
        for key in ("command", "params"):
            if key not in it:
                raise MissionFileError(f"{where}: missing {key!r}")
        params = it["params"]
        if not isinstance(params, list) or len(params) != 7:
            raise MissionFileError(f"{where}: params must be a list of 7 values")
        p = [_num(v, f"{where} param{k + 1}") for k, v in enumerate(params)]
        command = _num(it["command"], f"{where} command")
        frame = _num(it.get("frame", mav.FRAME_GLOBAL_RELATIVE_ALT), f"{where} frame")
        if not (command.is_integer() and frame.is_integer()):
            raise MissionFileError(f"{where}: command and frame must be integers")
        simple.append((it, p, int(command), int(frame)))
    # doJumpId -> seq (QGC numbers SimpleItems from 1 unless the file says otherwise).
    jump_ids = {}
    for seq, (it, _, _, _) in enumerate(simple):
        jid = it.get("doJumpId", seq + 1)
        jump_ids[int(jid) if isinstance(jid, (int, float)) and not isinstance(jid, bool) else seq + 1] = seq
    items = []
    for seq, (it, p, command, frame) in enumerate(simple):
        if command == mav.DO_JUMP and math.isfinite(p[0]):
            if int(p[0]) not in jump_ids:
                raise MissionFileError(f"{name}: mission item {seq}: DO_JUMP to doJumpId {int(p[0])}, "
                                       f"which no item has")
            p[0] = float(jump_ids[int(p[0])])
        items.append(_item(seq, frame, command, p, it.get("autoContinue", True)))
    fence = _parse_fence(doc.get("geoFence") or {}, name)
    rally = []
    rp = doc.get("rallyPoints") or {}
    for i, pt in enumerate(rp.get("points", []) if isinstance(rp, dict) else []):
        if not isinstance(pt, list) or len(pt) != 3:
            raise MissionFileError(f"{name}: rally point {i}: expected [lat, lon, alt]")
        lat, lon, alt = (_num(v, f"{name}: rally point {i}") for v in pt)
        rally.append(_item(i, mav.FRAME_GLOBAL_RELATIVE_ALT, mav.NAV_RALLY_POINT, [0, 0, 0, 0, lat, lon, alt],
                           mission_type=RALLY))
    home = mission.get("plannedHomePosition")
    planned = None
    if isinstance(home, list) and len(home) == 3 and all(isinstance(v, (int, float)) for v in home):
        planned = tuple(float(v) for v in home)
    return MissionPlan(tuple(items), tuple(fence), tuple(rally), planned,
                       float(mission.get("cruiseSpeed", 15.0) or 15.0), float(mission.get("hoverSpeed", 5.0) or 5.0))


def _parse_fence(gf, name: str) -> list[MissionItem]:
    if not isinstance(gf, dict):
        raise MissionFileError(f"{name}: 'geoFence' is not an object")
    out: list[MissionItem] = []
    polygons = list(gf.get("polygons", []) or [])
    if gf.get("polygon"):  # version 1 files: one inclusion polygon
        polygons.append({"polygon": gf["polygon"], "inclusion": True})
    for i, poly in enumerate(polygons):
        where = f"{name}: fence polygon {i}"
        pts = poly.get("polygon") if isinstance(poly, dict) else None
        if not isinstance(pts, list) or len(pts) < 3:
            raise MissionFileError(f"{where}: needs at least 3 [lat, lon] vertices")
        cmd = mav.NAV_FENCE_POLYGON_VERTEX_INCLUSION if poly.get("inclusion", True) \
            else mav.NAV_FENCE_POLYGON_VERTEX_EXCLUSION
        for pt in pts:
            if not isinstance(pt, list) or len(pt) != 2:
                raise MissionFileError(f"{where}: vertex {pt!r} is not [lat, lon]")
            lat, lon = (_num(v, where) for v in pt)
            out.append(_item(len(out), mav.FRAME_GLOBAL, cmd, [len(pts), 0, 0, 0, lat, lon, 0], mission_type=FENCE))
    for i, c in enumerate(gf.get("circles", []) or []):
        where = f"{name}: fence circle {i}"
        circ = c.get("circle") if isinstance(c, dict) else None
        if not isinstance(circ, dict) or not isinstance(circ.get("center"), list) or len(circ["center"]) != 2:
            raise MissionFileError(f"{where}: needs circle.center [lat, lon] and circle.radius")
        lat, lon = (_num(v, where) for v in circ["center"])
        radius = _num(circ.get("radius"), f"{where} radius")
        cmd = mav.NAV_FENCE_CIRCLE_INCLUSION if c.get("inclusion", True) else mav.NAV_FENCE_CIRCLE_EXCLUSION
        out.append(_item(len(out), mav.FRAME_GLOBAL, cmd, [radius, 0, 0, 0, lat, lon, 0], mission_type=FENCE))
    return out


def dumps_plan(plan: MissionPlan) -> str:
    home = plan.planned_home or (HOME_LAT_DEG, HOME_LON_DEG, HOME_ALT_M)
    items = []
    for it in plan.mission:
        frame = _FLOAT_TO_INT_FRAME.get(it.frame, it.frame)
        p1 = it.param1
        if it.command == mav.DO_JUMP and math.isfinite(p1):
            p1 = float(int(p1) + 1)  # seq -> doJumpId
        params = [_clean(p1), _clean(it.param2), _clean(it.param3), _clean(it.param4),
                  _from_wire(it.frame, it.x), _from_wire(it.frame, it.y), _clean(it.z)]
        entry = {"type": "SimpleItem", "command": it.command, "frame": frame, "params": params,
                 "autoContinue": bool(it.autocontinue), "doJumpId": it.seq + 1}
        if frame in (mav.FRAME_GLOBAL, mav.FRAME_GLOBAL_RELATIVE_ALT):
            entry.update({"Altitude": _clean(it.z), "AltitudeMode": 1 if frame == mav.FRAME_GLOBAL_RELATIVE_ALT else 2,
                          "AMSLAltAboveTerrain": None})
        items.append(entry)
    polygons, circles = [], []
    k = 0
    fence = list(plan.fence)
    while k < len(fence):
        it = fence[k]
        if it.command in (mav.NAV_FENCE_POLYGON_VERTEX_INCLUSION, mav.NAV_FENCE_POLYGON_VERTEX_EXCLUSION):
            n = max(1, int(it.param1)) if math.isfinite(it.param1) else 1
            verts = fence[k:k + n]
            polygons.append({"polygon": [[v.x / 1e7, v.y / 1e7] for v in verts],
                             "inclusion": it.command == mav.NAV_FENCE_POLYGON_VERTEX_INCLUSION, "version": 1})
            k += n
        else:
            if it.command in (mav.NAV_FENCE_CIRCLE_INCLUSION, mav.NAV_FENCE_CIRCLE_EXCLUSION):
                circles.append({"circle": {"center": [it.x / 1e7, it.y / 1e7], "radius": it.param1},
                                "inclusion": it.command == mav.NAV_FENCE_CIRCLE_INCLUSION, "version": 1})
            k += 1
    doc = {"fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
           "mission": {"version": 2, "firmwareType": 12, "vehicleType": 2, "globalPlanAltitudeMode": 1,
                       "cruiseSpeed": plan.cruise_speed, "hoverSpeed": plan.hover_speed,
                       "plannedHomePosition": list(home), "items": items},
           "geoFence": {"version": 2, "circles": circles, "polygons": polygons},
           "rallyPoints": {"version": 2, "points": [[r.x / 1e7, r.y / 1e7, r.z] for r in plan.rally]}}
    return json.dumps(doc, indent=2, allow_nan=False)


# ---- QGC WPL 110 ----------------------------------------------------------------------
def parse_waypoints(text: str, name: str = "<waypoints>") -> MissionPlan:
    lines = text.splitlines()
    if not lines or not lines[0].strip().startswith("QGC WPL"):
        raise MissionFileError(f"{name}: first line must be 'QGC WPL 110' (or 120)")
    version = lines[0].split()[-1]
    if version not in ("110", "120"):
        raise MissionFileError(f"{name}: unsupported QGC WPL version {version!r}")
    items = []
    for n, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        cols = line.split("\t") if "\t" in line else line.split()
        cols = [c.strip() for c in cols if c.strip() != ""]
        if len(cols) != 12:
            raise MissionFileError(f"{name} line {n}: expected 12 columns, got {len(cols)}")
        try:
            vals = [float(c) for c in cols]
        except ValueError:
            raise MissionFileError(f"{name} line {n}: a column is not a number") from None
        index, current, frame, command = vals[:4]
        if not all(v.is_integer() for v in (index, current, frame, command, vals[11])):
            raise MissionFileError(f"{name} line {n}: index, current, frame, command and autocontinue "
                                   f"must be integers")
        if int(index) != len(items):
            raise MissionFileError(f"{name} line {n}: index {int(index)}, expected {len(items)}")
        items.append(_item(len(items), frame, command, vals[4:11], int(vals[11]), current=int(current)))
    return MissionPlan(tuple(items))


def dumps_waypoints(plan: MissionPlan) -> str:
    if plan.fence or plan.rally:
        raise MissionFileError("a .waypoints file holds only the mission; save fence/rally points as .plan")
    out = ["QGC WPL 110"]
    for it in plan.mission:
        frame = it.frame
        x, y = _from_wire(frame, it.x), _from_wire(frame, it.y)
        row = [str(it.seq), str(it.current), str(frame), str(it.command)] + \
              [_fmt(v) for v in (it.param1, it.param2, it.param3, it.param4)] + \
              [f"{x:.8f}", f"{y:.8f}", _fmt(it.z), str(it.autocontinue)]
        out.append("\t".join(row))
    return "\r\n".join(out) + "\r\n"


def _fmt(v: float) -> str:
    return "nan" if math.isnan(v) else repr(float(v))


# ---- files ----------------------------------------------------------------------------
def _read(path: str) -> str:
    try:
        with open(path, encoding="utf-8") as f:
            return f.read()
    except FileNotFoundError:
        raise MissionFileError(f"mission file {path} does not exist") from None
    except (OSError, UnicodeDecodeError) as e:
        raise MissionFileError(f"cannot read mission file {path}: {e}") from None


def _write(path: str, text: str) -> None:
    d = os.path.dirname(os.path.abspath(path))
    os.makedirs(d, exist_ok=True)
    tmp = os.path.join(d, f".{os.path.basename(path)}.tmp")
    with open(tmp, "w", encoding="utf-8", newline="") as f:
        f.write(text)
    os.replace(tmp, path)


def load_plan(path: str) -> MissionPlan:
    return parse_plan(_read(path), path)


def load_waypoints(path: str) -> MissionPlan:
    return parse_waypoints(_read(path), path)


def load_mission_file(path: str) -> MissionPlan:
    """.plan or .waypoints/.txt, recognised by content (a 'QGC WPL' header or JSON)."""
    text = _read(path)
    if text.lstrip().startswith("QGC WPL"):
        return parse_waypoints(text, path)
    if text.lstrip().startswith("{"):
        return parse_plan(text, path)
    raise MissionFileError(f"{path}: neither a QGC .plan (JSON) nor a QGC WPL .waypoints file")


read_mission_file = load_mission_file  # the scenario runner's name for it


def save_plan(path: str, plan: MissionPlan) -> None:
    _write(path, dumps_plan(plan))


def save_waypoints(path: str, plan: MissionPlan) -> None:
    _write(path, dumps_waypoints(plan))


def save_mission_file(path: str, plan: MissionPlan) -> None:
    if path.endswith((".waypoints", ".txt")):
        save_waypoints(path, plan)
    else:
        save_plan(path, plan)


# ---- the MAVLink CLI's interface ------------------------------------------------------
def read_plans(path: str) -> dict[int, list[MissionItem]]:
    return load_mission_file(path).by_type()


def write_plans(path: str, plans: dict[int, list[MissionItem]], home=None) -> None:
    plan = MissionPlan(tuple(plans.get(MISSION, ())), tuple(plans.get(FENCE, ())), tuple(plans.get(RALLY, ())),
                       tuple(home) if home is not None else None)
    if path.endswith((".waypoints", ".txt")):
        plan = MissionPlan(plan.mission)  # the text format has no fence / rally
    save_mission_file(path, plan)
