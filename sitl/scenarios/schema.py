"""Scenario files: TOML, strictly validated before any simulation runs.

A scenario says how the robot is configured (articulation, NMPC configuration), what it
flies (a hover, a mission file, inline waypoints or a turn manoeuvre), what goes wrong
(a fault schedule, wind, sensor noise) and what counts as a pass. Scenario time t = 0 is
the moment the take-off completes (the robot hovers at the take-off altitude); faults and
the duration count from there.

Unknown keys, wrong types and impossible values are refused with the key and the file named.
"""
from __future__ import annotations

import copy
import math
import os
import tomllib
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

BUILTIN_DIR = Path(__file__).resolve().parents[2] / "missions" / "scenarios"


class ScenarioError(ValueError):
    """A scenario file or override that cannot be flown; the message names key and file."""


@dataclass(frozen=True)
class Fault:
    time_s: float | None = None  # scenario time; None with at_waypoint set
    at_waypoint: int | None = None  # 1-based waypoint index that triggers it on arrival
    rotor: int = 4  # 1-based
    lost_fraction: float = 1.0  # 0..1 loss of effectiveness
    time_window_s: tuple[float, float] | None = None  # uniform random time (seeded)


@dataclass(frozen=True)
class Turn:
    angle_deg: float = 90.0
    speed_m_s: float = 14.5
    entry_m: float = 60.0  # straight leg before the corner
    exit_m: float = 50.0
    # Acceptance radius of the corner waypoint: the navigator rounds the corner with an arc
    # passing 0.4 of it from the vertex, which sets the corner speed sqrt(a_lat * r).
    acceptance_m: float = 1.0


@dataclass(frozen=True)
class Waypoints:
    points_N: tuple[tuple[float, float, float], ...] = ()  # local NED from home, m
    hold_s: float = 1.0
    speed_m_s: float = 3.0
    acceptance_m: float = 0.3
    land: bool = True  # land at the last point


@dataclass(frozen=True)
class Criteria:
    """Pass criteria; None = not checked."""

    max_tilt_after_fault_deg: float | None = None
    max_pos_err_m: float | None = None  # hover: distance from the hold point after faults
    max_alt_err_m: float | None = None
    yaw_rate_recover_dps: float | None = None  # |yaw rate| below this ...
    yaw_rate_recover_within_s: float | None = None  # ... within this time of complete loss
    waypoint_tol_m: float | None = None
    land_tol_m: float | None = None
    max_cross_track_m: float | None = None
    min_speed_in_turn_m_s: float | None = None
    max_yaw_err_deg: float | None = None
    max_body_rate_dps: float | None = None  # |body rate| after the first fault (whole flight if none)
    max_hpos_err_m: float | None = None  # hover: horizontal distance from the hold point after faults
    max_touchdown_speed_m_s: float | None = None  # speed at the first ground contact
    no_crash: bool = True
    no_false_alarm: bool = True  # no rotor flagged failed before the plant lost any of it


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str = ""
    articulation: str = "full"
    config: str = "fault_tolerant"
    kind: str = "hover"  # hover | waypoints | mission | turn
    duration_s: float = 10.0
    seed: int = 1
    takeoff_alt_m: float = 5.0
    truth_state: bool = False
    sensor_noise_scale: float = 1.0
    wind_N: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_std_m_s: float = 0.0
    mission_file: str | None = None
    waypoints: Waypoints = field(default_factory=Waypoints)
    turn: Turn = field(default_factory=Turn)
    faults: tuple[Fault, ...] = ()
    params: dict[str, float] = field(default_factory=dict)
    criteria: Criteria = field(default_factory=Criteria)
    source: str = "<inline>"


_KINDS = ("hover", "waypoints", "mission", "turn")
_ARTICULATIONS = ("full", "sagittal")
_CONFIGS = ("fault_tolerant", "agile")


def _fail(src: str, key: str, why: str) -> ScenarioError:
    return ScenarioError(f"{src}: {key}: {why}")


def _num(src, key, v, lo=-math.inf, hi=math.inf, integer=False):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise _fail(src, key, f"expected a number, got {type(v).__name__} {v!r}")
    if integer and int(v) != v:
        raise _fail(src, key, f"expected an integer, got {v!r}")
    if not math.isfinite(v) or not lo <= v <= hi:
        raise _fail(src, key, f"{v!r} is outside [{lo}, {hi}]")
    return int(v) if integer else float(v)


def _choice(src, key, v, options):
    if v not in options:
        raise _fail(src, key, f"{v!r} is not one of {', '.join(options)}")
    return v


def _vec3(src, key, v):
    if not isinstance(v, list) or len(v) != 3:
        raise _fail(src, key, f"expected a list of 3 numbers, got {v!r}")
    return tuple(_num(src, f"{key}[{i}]", x) for i, x in enumerate(v))


def _check_keys(src, section, table, allowed):
    if not isinstance(table, dict):
        raise _fail(src, section, f"expected a table, got {type(table).__name__}")
    for k in table:
        if k not in allowed:
            raise _fail(src, f"{section}.{k}" if section else k,
                        f"unknown key (allowed: {', '.join(sorted(allowed))})")


_TOP = {"scenario", "initial", "mission", "waypoints", "turn", "fault", "wind", "sensors",
        "params", "pass"}


def parse(data: dict[str, Any], src: str = "<inline>") -> Scenario:
    _check_keys(src, "", data, _TOP)
    s = data.get("scenario", {})
    _check_keys(src, "scenario", s, {"name", "description", "articulation", "config", "kind",
                                     "duration_s", "seed", "truth_state"})
    if "name" not in s:
        raise _fail(src, "scenario.name", "missing")
    kw: dict[str, Any] = {"name": str(s["name"]), "source": src,
                          "description": str(s.get("description", ""))}
    if "articulation" in s:
        kw["articulation"] = _choice(src, "scenario.articulation", s["articulation"], _ARTICULATIONS)
    if "config" in s:
        kw["config"] = _choice(src, "scenario.config", s["config"], _CONFIGS)
    if "kind" in s:
        kw["kind"] = _choice(src, "scenario.kind", s["kind"], _KINDS)
    if "duration_s" in s:
        kw["duration_s"] = _num(src, "scenario.duration_s", s["duration_s"], 0.1, 3600)
    if "seed" in s:
        kw["seed"] = _num(src, "scenario.seed", s["seed"], 0, 2**31 - 1, integer=True)
    if "truth_state" in s:
        if not isinstance(s["truth_state"], bool):
            raise _fail(src, "scenario.truth_state", "expected true or false")
        kw["truth_state"] = s["truth_state"]

    ini = data.get("initial", {})
    _check_keys(src, "initial", ini, {"takeoff_alt_m"})
    if "takeoff_alt_m" in ini:
        kw["takeoff_alt_m"] = _num(src, "initial.takeoff_alt_m", ini["takeoff_alt_m"], 1.0, 100.0)

    m = data.get("mission", {})
    _check_keys(src, "mission", m, {"file"})
    if "file" in m:
        path = Path(m["file"])
        if not path.is_absolute():
            base = Path(src).parent if os.path.exists(src) else Path.cwd()
            cand = [base / path, BUILTIN_DIR.parent / path, Path.cwd() / path]
            path = next((c for c in cand if c.exists()), cand[0])
        if not path.exists():
            raise _fail(src, "mission.file", f"no such mission file {m['file']!r}")
        kw["mission_file"] = str(path)

    w = data.get("waypoints", {})
    _check_keys(src, "waypoints", w, {"points_N", "hold_s", "speed_m_s", "acceptance_m", "land"})
    if w:
        pts = w.get("points_N", [])
        if not isinstance(pts, list) or not pts:
            raise _fail(src, "waypoints.points_N", "expected a non-empty list of [x, y, z]")
        wkw: dict[str, Any] = {"points_N": tuple(_vec3(src, f"waypoints.points_N[{i}]", p)
                                                 for i, p in enumerate(pts))}
        for k, lo, hi in (("hold_s", 0, 600), ("speed_m_s", 0.1, 30), ("acceptance_m", 0.05, 50)):
            if k in w:
                wkw[k] = _num(src, f"waypoints.{k}", w[k], lo, hi)
        if "land" in w:
            wkw["land"] = bool(w["land"])
        kw["waypoints"] = Waypoints(**wkw)

    t = data.get("turn", {})
    _check_keys(src, "turn", t, {"angle_deg", "speed_m_s", "entry_m", "exit_m", "acceptance_m"})
    if t:
        kw["turn"] = Turn(**{k: _num(src, f"turn.{k}", v, *{
            "angle_deg": (0, 180), "speed_m_s": (0.5, 30), "entry_m": (5, 500), "exit_m": (5, 500),
            "acceptance_m": (0.1, 50)}[k])
            for k, v in t.items()})

    faults = data.get("fault", [])
    if isinstance(faults, dict):
        faults = [faults]
    if not isinstance(faults, list):
        raise _fail(src, "fault", "expected [[fault]] tables")
    parsed = []
    for i, f in enumerate(faults):
        key = f"fault[{i}]"
        _check_keys(src, key, f, {"time_s", "at_waypoint", "rotor", "lost_fraction"})
        fkw: dict[str, Any] = {}
        if "rotor" in f:
            fkw["rotor"] = _num(src, f"{key}.rotor", f["rotor"], 1, 4, integer=True)
        if "lost_fraction" in f:
            fkw["lost_fraction"] = _num(src, f"{key}.lost_fraction", f["lost_fraction"], 0.0, 1.0)
        if "time_s" in f:
            ts = f["time_s"]
            if isinstance(ts, list):
                if len(ts) != 2:
                    raise _fail(src, f"{key}.time_s", "a random window is [min, max]")
                lo = _num(src, f"{key}.time_s[0]", ts[0], 0, 3600)
                hi = _num(src, f"{key}.time_s[1]", ts[1], lo, 3600)
                fkw["time_window_s"] = (lo, hi)
            else:
                fkw["time_s"] = _num(src, f"{key}.time_s", ts, 0, 3600)
        if "at_waypoint" in f:
            fkw["at_waypoint"] = _num(src, f"{key}.at_waypoint", f["at_waypoint"], 1, 1000, integer=True)
        if ("time_s" in f) == ("at_waypoint" in f):
            raise _fail(src, key, "give exactly one of time_s or at_waypoint")
        parsed.append(Fault(**fkw))
    kw["faults"] = tuple(parsed)

    wind = data.get("wind", {})
    _check_keys(src, "wind", wind, {"N", "gust_std_m_s"})
    if "N" in wind:
        kw["wind_N"] = _vec3(src, "wind.N", wind["N"])
    if "gust_std_m_s" in wind:
        kw["gust_std_m_s"] = _num(src, "wind.gust_std_m_s", wind["gust_std_m_s"], 0, 20)

    sens = data.get("sensors", {})
    _check_keys(src, "sensors", sens, {"noise_scale"})
    if "noise_scale" in sens:
        kw["sensor_noise_scale"] = _num(src, "sensors.noise_scale", sens["noise_scale"], 0, 100)

    prm = data.get("params", {})
    if not isinstance(prm, dict):
        raise _fail(src, "params", "expected a table NAME = value")
    for k, v in prm.items():
        _num(src, f"params.{k}", v)
    kw["params"] = dict(prm)

    crit = data.get("pass", {})
    allowed = {f.name for f in fields(Criteria)}
    _check_keys(src, "pass", crit, allowed)
    ckw = {}
    for k, v in crit.items():
        ckw[k] = bool(v) if k in ("no_crash", "no_false_alarm") else _num(src, f"pass.{k}", v, 0, 1e6)
    kw["criteria"] = Criteria(**ckw)

    scn = Scenario(**kw)
    if scn.kind == "mission" and not scn.mission_file:
        raise _fail(src, "mission.file", "scenario.kind = 'mission' needs a mission file")
    if scn.kind == "waypoints" and not scn.waypoints.points_N:
        raise _fail(src, "waypoints.points_N", "scenario.kind = 'waypoints' needs waypoints")
    for i, f in enumerate(scn.faults):
        if f.at_waypoint is not None and scn.kind not in ("waypoints", "mission"):
            raise _fail(src, f"fault[{i}].at_waypoint", "only waypoint scenarios have waypoints")
    return scn


def load(name_or_path: str) -> Scenario:
    """A built-in name (missions/scenarios/<name>.toml) or a path to a TOML file."""
    path = Path(name_or_path)
    if not path.exists():
        cand = BUILTIN_DIR / f"{name_or_path}.toml"
        if not cand.exists():
            raise ScenarioError(f"no scenario named {name_or_path!r} (built-ins: {', '.join(builtin_names())})")
        path = cand
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(f"{path}: cannot read: {e}") from None
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{path}: not valid TOML: {e}") from None
    return parse(data, str(path))


def builtin_names() -> list[str]:
    return sorted(p.stem for p in BUILTIN_DIR.glob("*.toml"))


# ---- command-line overrides -------------------------------------------------------------
OVERRIDE_KEYS = ("seed", "duration_s", "articulation", "config", "truth_state", "takeoff_alt_m",
                 "sensor_noise_scale", "fault.rotor", "fault.time_s", "fault.lost_fraction",
                 "wind.N", "wind.north_m_s", "wind.east_m_s", "turn.angle_deg", "turn.speed_m_s")


def validate_key(key: str) -> None:
    """Raise ScenarioError if `key` is not an override this module understands."""
    if key not in OVERRIDE_KEYS and not key.startswith("params."):
        raise ScenarioError(f"unknown scenario parameter {key!r} (known: {', '.join(OVERRIDE_KEYS)}, params.NAME)")


def apply_overrides(scn: Scenario, overrides: dict[str, Any]) -> Scenario:
    """`--set key=value` semantics. fault.rotor applies to every fault; fault.time_s moves
    the schedule so its first fault happens then; fault.lost_fraction sets the final one."""
    src = f"{scn.source} (override)"
    out = scn
    for key, v in overrides.items():
        validate_key(key)
        if key == "seed":
            out = replace(out, seed=_num(src, key, v, 0, 2**31 - 1, integer=True))
        elif key == "duration_s":
            out = replace(out, duration_s=_num(src, key, v, 0.1, 3600))
        elif key == "takeoff_alt_m":
            out = replace(out, takeoff_alt_m=_num(src, key, v, 1, 100))
        elif key == "sensor_noise_scale":
            out = replace(out, sensor_noise_scale=_num(src, key, v, 0, 100))
        elif key == "articulation":
            out = replace(out, articulation=_choice(src, key, v, _ARTICULATIONS))
        elif key == "config":
            out = replace(out, config=_choice(src, key, v, _CONFIGS))
        elif key == "truth_state":
            out = replace(out, truth_state=v in (True, 1, "1", "true", "True"))
        elif key.startswith("params."):
            out = replace(out, params={**out.params, key[7:]: _num(src, key, v)})
        elif key == "wind.N":
            out = replace(out, wind_N=_vec3(src, key, v))
        elif key in ("wind.north_m_s", "wind.east_m_s"):
            w = list(out.wind_N)
            w[0 if key == "wind.north_m_s" else 1] = _num(src, key, v, -30, 30)
            out = replace(out, wind_N=tuple(w))
        elif key in ("turn.angle_deg", "turn.speed_m_s"):
            lo, hi = (0, 180) if key == "turn.angle_deg" else (0.5, 30)
            out = replace(out, turn=replace(out.turn, **{key[5:]: _num(src, key, v, lo, hi)}))
        elif key.startswith("fault."):
            if not out.faults:
                out = replace(out, faults=(Fault(time_s=0.0),))
            faults = list(out.faults)
            if key == "fault.rotor":
                r = _num(src, key, v, 1, 4, integer=True)
                faults = [replace(f, rotor=r) for f in faults]
            elif key == "fault.lost_fraction":
                faults[-1] = replace(faults[-1], lost_fraction=_num(src, key, v, 0, 1))
            elif key == "fault.time_s":
                t = _num(src, key, v, 0, 3600)
                first = faults[0].time_s if faults[0].time_s is not None else (
                    faults[0].time_window_s[0] if faults[0].time_window_s else t)
                faults = [replace(f, time_s=(f.time_s - first + t) if f.time_s is not None else t,
                                  time_window_s=None) if f.at_waypoint is None else f for f in faults]
            out = replace(out, faults=tuple(faults))
    return out


def parse_set_args(items: list[str]) -> dict[str, Any]:
    """['fault.rotor=2', 'wind.N=[1,0,0]'] -> {'fault.rotor': 2, 'wind.N': [1, 0, 0]}."""
    out: dict[str, Any] = {}
    for it in items:
        if "=" not in it:
            raise ScenarioError(f"--set {it!r}: expected KEY=VALUE")
        k, v = it.split("=", 1)
        try:
            out[k.strip()] = tomllib.loads(f"v = {v.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            out[k.strip()] = v.strip()
        validate_key(k.strip())
    return out


def to_toml_dict(scn: Scenario) -> dict[str, Any]:
    """The resolved scenario, as written to a run folder's scenario.toml."""
    d: dict[str, Any] = {"scenario": {"name": scn.name, "description": scn.description,
                                      "articulation": scn.articulation, "config": scn.config,
                                      "kind": scn.kind, "duration_s": scn.duration_s,
                                      "seed": scn.seed, "truth_state": scn.truth_state},
                         "initial": {"takeoff_alt_m": scn.takeoff_alt_m},
                         "wind": {"N": list(scn.wind_N), "gust_std_m_s": scn.gust_std_m_s},
                         "sensors": {"noise_scale": scn.sensor_noise_scale}}
    if scn.mission_file:
        d["mission"] = {"file": scn.mission_file}
    if scn.kind == "waypoints":
        w = scn.waypoints
        d["waypoints"] = {"points_N": [list(p) for p in w.points_N], "hold_s": w.hold_s,
                          "speed_m_s": w.speed_m_s, "acceptance_m": w.acceptance_m, "land": w.land}
    if scn.kind == "turn":
        d["turn"] = {k.name: getattr(scn.turn, k.name) for k in fields(Turn)}
    fl = []
    for f in scn.faults:
        e: dict[str, Any] = {"rotor": f.rotor, "lost_fraction": f.lost_fraction}
        if f.at_waypoint is not None:
            e["at_waypoint"] = f.at_waypoint
        elif f.time_window_s is not None:
            e["time_s"] = list(f.time_window_s)
        else:
            e["time_s"] = f.time_s
        fl.append(e)
    if fl:
        d["fault"] = fl
    if scn.params:
        d["params"] = dict(scn.params)
    d["pass"] = {k.name: getattr(scn.criteria, k.name) for k in fields(Criteria)
                 if getattr(scn.criteria, k.name) is not None}
    return copy.deepcopy(d)
