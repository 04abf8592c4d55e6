"""Scenario files: TOML, strictly validated before any simulation runs.

A scenario says how the robot is configured (articulation, NMPC configuration), what it
flies (a hover, a mission file, inline waypoints or a turn manoeuvre), what goes wrong
(a fault schedule, wind, sensor noise) and what counts as a pass. Scenario time t = 0 is
the moment the take-off completes (the robot hovers at the take-off altitude); faults and
the duration count from there.

Every plain setting is one row of `KEYS`: its place in the file, the Scenario field that
holds it, the values it takes and its `--set` name. Parsing, command-line overrides and the
TOML written to a run folder all read that table. Unknown keys, wrong types, impossible
values and fault schedules that contradict themselves are refused with the key and the file
named.
"""
from __future__ import annotations

import copy
import math
import os
import tomllib
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

from flightstack.model.m4 import N_ROTORS
from sitl.scenarios.checks import ScenarioError, fail, number, vec3
from sitl.scenarios.scenario import Criteria, Fault, Scenario, Turn, Waypoints

__all__ = ["Criteria", "Fault", "Key", "KEYS", "Scenario", "ScenarioError", "Turn", "Waypoints", "apply_overrides",
           "builtin_names", "load", "parse", "parse_set_args", "to_toml_dict", "validate_key"]

BUILTIN_DIR = Path(__file__).resolve().parents[2] / "missions" / "scenarios"
# Per-axis bound of a wind setting; the plant's air model (sitl.aero.check_wind) then
# refuses what it cannot represent (mean wind, Dryden intensity) in _check_whole.
WIND_MAX_M_S = 30.0

_KINDS = ("hover", "waypoints", "mission", "turn")
_ARTICULATIONS = ("full", "sagittal")
_CONFIGS = ("fault_tolerant", "agile")


@dataclass(frozen=True)
class Key:
    """One plain scenario setting."""

    toml: str  # "section.key" in the file
    attr: str  # Scenario field; "turn.x" / "waypoints.x" for the sub-tables
    kind: str  # "float" | "int" | "bool" | "str" | "choice" | "vec3"
    lo: float = -math.inf
    hi: float = math.inf
    options: tuple = ()
    override: str | None = None  # the --set (and campaign axis) name, if it can be overridden
    why: str = ""  # what a value outside [lo, hi] means, for the refusal

    def check(self, src: str, key: str, v: Any, from_cli: bool = False) -> Any:
        try:
            if self.kind == "str":
                return str(v)
            if self.kind == "bool":
                if from_cli and v in (1, "1", "true", "True", 0, "0", "false", "False"):
                    return v in (1, "1", "true", "True")
                if not isinstance(v, bool):
                    raise fail(src, key, "expected true or false")
                return v
            if self.kind == "choice":
                if v not in self.options:
                    raise fail(src, key, f"{v!r} is not one of {', '.join(self.options)}")
                return v
            if self.kind == "vec3":
                return vec3(src, key, v, self.lo, self.hi)
            return number(src, key, v, self.lo, self.hi, integer=self.kind == "int")
        except ScenarioError as e:
            raise ScenarioError(f"{e} ({self.why})") if self.why else e from None


KEYS: tuple[Key, ...] = (
    Key("scenario.name", "name", "str"),
    Key("scenario.description", "description", "str"),
    Key("scenario.articulation", "articulation", "choice", options=_ARTICULATIONS, override="articulation"),
    Key("scenario.config", "config", "choice", options=_CONFIGS, override="config"),
    Key("scenario.kind", "kind", "choice", options=_KINDS),
    Key("scenario.duration_s", "duration_s", "float", 0.1, 3600, override="duration_s"),
    Key("scenario.seed", "seed", "int", 0, 2**31 - 1, override="seed"),
    Key("scenario.truth_state", "truth_state", "bool", override="truth_state"),
    Key("scenario.aero", "aero", "bool", override="aero"),
    Key("scenario.battery_limit", "battery_limit", "bool", override="battery_limit",
        why="with aero: each rotor's maximum thrust follows the pack voltage"),
    Key("initial.takeoff_alt_m", "takeoff_alt_m", "float", 1.0, 100.0, override="takeoff_alt_m"),
    Key("wind.N", "wind_N", "vec3", -WIND_MAX_M_S, WIND_MAX_M_S, override="wind.N",
        why="steady wind per axis, m/s"),
    Key("wind.gust_std_m_s", "gust_std_m_s", "float", 0.0, 5.0, override="wind.gust_std_m_s",
        why="Dryden turbulence, horizontal intensity, m/s"),
    Key("sensors.noise_scale", "sensor_noise_scale", "float", 0, 100, override="sensor_noise_scale"),
    Key("waypoints.hold_s", "waypoints.hold_s", "float", 0, 600),
    Key("waypoints.speed_m_s", "waypoints.speed_m_s", "float", 0.1, 30),
    Key("waypoints.acceptance_m", "waypoints.acceptance_m", "float", 0.05, 50),
    Key("waypoints.land", "waypoints.land", "bool"),
    Key("turn.angle_deg", "turn.angle_deg", "float", 0, 180, override="turn.angle_deg"),
    Key("turn.speed_m_s", "turn.speed_m_s", "float", 0.5, 30, override="turn.speed_m_s"),
    Key("turn.entry_m", "turn.entry_m", "float", 5, 500), Key("turn.exit_m", "turn.exit_m", "float", 5, 500),
    Key("turn.acceptance_m", "turn.acceptance_m", "float", 0.1, 50),
)
# One [[fault]] table (time_s may also be a [min, max] window).
FAULT_KEYS: tuple[Key, ...] = (
    Key("fault.time_s", "time_s", "float", 0, 3600, override="fault.time_s"),
    Key("fault.at_waypoint", "at_waypoint", "int", 1, 1000),
    Key("fault.rotor", "rotor", "int", 1, N_ROTORS, override="fault.rotor", why=f"the M4 has rotors 1..{N_ROTORS}"),
    Key("fault.lost_fraction", "lost_fraction", "float", 0.0, 1.0, override="fault.lost_fraction",
        why="share of the rotor's thrust lost"),
    Key("fault.progressive", "progressive", "bool", override="fault.progressive"),  # in thirds, 2 s apart
)
# Each section: the table keys besides the plain ones, and when the TOML writer includes it.
_SECTIONS: dict[str, tuple[tuple[str, ...], Any]] = {
    "scenario": ((), lambda s: True),
    "initial": ((), lambda s: True),
    "wind": ((), lambda s: True),
    "sensors": ((), lambda s: True),
    "mission": (("file",), lambda s: bool(s.mission_file)),
    "waypoints": (("points_N",), lambda s: s.kind == "waypoints"),
    "turn": ((), lambda s: s.kind == "turn"),
}
_TOP = set(_SECTIONS) | {"fault", "params", "pass"}
_BY_OVERRIDE = {k.override: k for k in KEYS + FAULT_KEYS if k.override}
_WIND_AXES = {"wind.north_m_s": 0, "wind.east_m_s": 1}
OVERRIDE_KEYS = tuple(_BY_OVERRIDE) + tuple(_WIND_AXES)


def _keys_of(section: str) -> dict[str, Key]:
    return {k.toml.split(".", 1)[1]: k for k in KEYS if k.toml.startswith(section + ".")}


def _check_keys(src, section, table, allowed):
    if not isinstance(table, dict):
        raise fail(src, section, f"expected a table, got {type(table).__name__}")
    for k in table:
        if k not in allowed:
            raise fail(src, f"{section}.{k}" if section else k,
                        f"unknown key (allowed: {', '.join(sorted(allowed))})")


def _set(obj, attr: str, value):
    """replace() along a dotted Scenario field path ("turn.angle_deg")."""
    head, _, rest = attr.partition(".")
    return replace(obj, **{head: _set(getattr(obj, head), rest, value) if rest else value})


def _mission_file(src: str, name: str) -> str:
    path = Path(name)
    if not path.is_absolute():
        base = Path(src).parent if os.path.exists(src) else Path.cwd()
        cand = [base / path, BUILTIN_DIR.parent / path, Path.cwd() / path]
        path = next((c for c in cand if c.exists()), cand[0])
    if not path.exists():
        raise fail(src, "mission.file", f"no such mission file {name!r}")
    return str(path)


def _parse_fault(src: str, key: str, f: Any) -> Fault:
    keys = {k.toml.split(".", 1)[1]: k for k in FAULT_KEYS}
    _check_keys(src, key, f, set(keys))
    fkw: dict[str, Any] = {}
    for name, v in f.items():
        if name == "time_s" and isinstance(v, list):
            if len(v) != 2:
                raise fail(src, f"{key}.time_s", "a random window is [min, max]")
            lo = number(src, f"{key}.time_s[0]", v[0], 0, 3600)
            fkw["time_window_s"] = (lo, number(src, f"{key}.time_s[1]", v[1], lo, 3600))
        else:
            fkw[name] = keys[name].check(src, f"{key}.{name}", v)
    if ("time_s" in f) == ("at_waypoint" in f):
        raise fail(src, key, "give exactly one of time_s or at_waypoint")
    return Fault(**fkw)


def _check_schedule(src: str, faults: tuple[Fault, ...]) -> None:
    """One rotor, one fault at a time: two faults on the same rotor may not share a time,
    a time window or a trigger waypoint (the order they act in would be undefined)."""
    for i, a in enumerate(faults):
        for j, b in enumerate(faults[:i]):
            if a.rotor != b.rotor:
                continue
            if a.at_waypoint is not None or b.at_waypoint is not None:
                if a.at_waypoint == b.at_waypoint:
                    raise fail(src, f"fault[{i}].at_waypoint", f"rotor {a.rotor} already fails at waypoint "
                                f"{b.at_waypoint} (fault[{j}]): one fault per rotor at a time")
                continue
            lo_a, hi_a = a.time_window_s or (a.time_s, a.time_s)
            lo_b, hi_b = b.time_window_s or (b.time_s, b.time_s)
            if lo_a <= hi_b and lo_b <= hi_a:
                raise fail(src, f"fault[{i}].time_s", f"rotor {a.rotor} already fails at {lo_b:g}"
                            f"{'' if lo_b == hi_b else f'..{hi_b:g}'} s (fault[{j}]): one fault per rotor at a time")


def _check_whole(src: str, scn: Scenario) -> Scenario:
    if scn.kind == "mission" and not scn.mission_file:
        raise fail(src, "mission.file", "scenario.kind = 'mission' needs a mission file")
    if scn.kind == "waypoints" and not scn.waypoints.points_N:
        raise fail(src, "waypoints.points_N", "scenario.kind = 'waypoints' needs waypoints")
    for i, f in enumerate(scn.faults):
        if f.at_waypoint is not None and scn.kind not in ("waypoints", "mission"):
            raise fail(src, f"fault[{i}].at_waypoint", "only waypoint scenarios have waypoints")
        if f.progressive and f.time_s is None:
            raise fail(src, f"fault[{i}].progressive", "a progressive loss needs a fixed time_s to start from")
    _check_schedule(src, scn.faults)
    from sitl.aero import WindError, check_wind
    try:
        check_wind(scn.wind_N, scn.gust_std_m_s)
    except WindError as e:
        raise fail(src, e.key, e.why) from None
    if scn.gust_std_m_s > 0 and not scn.aero:
        raise fail(src, "wind.gust_std_m_s", "turbulence needs the plant aerodynamics (scenario.aero = true)")
    return scn


def parse(data: dict[str, Any], src: str = "<inline>") -> Scenario:
    _check_keys(src, "", data, _TOP)
    for section, (extra, _) in _SECTIONS.items():
        _check_keys(src, section, data.get(section, {}), set(_keys_of(section)) | set(extra))
    if "name" not in data.get("scenario", {}):
        raise fail(src, "scenario.name", "missing")
    scn = Scenario(name="", source=src)
    for k in KEYS:
        section, name = k.toml.split(".", 1)
        table = data.get(section, {})
        if name in table:
            scn = _set(scn, k.attr, k.check(src, k.toml, table[name]))
    if "file" in data.get("mission", {}):
        scn = replace(scn, mission_file=_mission_file(src, data["mission"]["file"]))
    w = data.get("waypoints", {})
    if w:
        pts = w.get("points_N", [])
        if not isinstance(pts, list) or not pts:
            raise fail(src, "waypoints.points_N", "expected a non-empty list of [x, y, z]")
        scn = _set(scn, "waypoints.points_N", tuple(vec3(src, f"waypoints.points_N[{i}]", p)
                                                      for i, p in enumerate(pts)))

    faults = data.get("fault", [])
    if isinstance(faults, dict):
        faults = [faults]
    if not isinstance(faults, list):
        raise fail(src, "fault", "expected [[fault]] tables")
    scn = replace(scn, faults=tuple(_parse_fault(src, f"fault[{i}]", f) for i, f in enumerate(faults)))

    prm = data.get("params", {})
    if not isinstance(prm, dict):
        raise fail(src, "params", "expected a table NAME = value")
    for k, v in prm.items():
        number(src, f"params.{k}", v)
    scn = replace(scn, params=dict(prm))

    crit = data.get("pass", {})
    _check_keys(src, "pass", crit, {f.name for f in fields(Criteria)})
    flags = {k for k, v in Criteria().__dict__.items() if isinstance(v, bool)}  # no_crash, no_false_alarm
    scn = replace(scn, criteria=Criteria(**{k: bool(v) if k in flags else number(src, f"pass.{k}", v, 0, 1e6)
                                            for k, v in crit.items()}))
    return _check_whole(src, scn)


def load(name_or_path: str) -> Scenario:
    """A built-in name (missions/scenarios/<name>.toml) or a path to a TOML file, from here or
    from the repository's root (as a campaign names its scenario files)."""
    cands = [Path(name_or_path), BUILTIN_DIR.parents[1] / name_or_path, BUILTIN_DIR / f"{name_or_path}.toml"]
    path = next((c for c in cands if c.is_file()), None)
    if path is None:
        raise ScenarioError(f"no scenario named {name_or_path!r} (built-ins: {', '.join(builtin_names())})")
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
def validate_key(key: str) -> None:
    """Raise ScenarioError if `key` is not an override this module understands."""
    if key not in OVERRIDE_KEYS and not key.startswith("params."):
        raise ScenarioError(f"unknown scenario parameter {key!r} (known: {', '.join(OVERRIDE_KEYS)}, params.NAME)")


def _override_faults(src: str, key: str, v, faults: list[Fault]) -> list[Fault]:
    """fault.rotor applies to every fault; fault.time_s moves the schedule so its first
    fault happens then; fault.lost_fraction sets the final one."""
    value = _BY_OVERRIDE[key].check(src, key, v, from_cli=True)
    if key == "fault.rotor":
        return [replace(f, rotor=value) for f in faults]
    if key == "fault.lost_fraction":
        return faults[:-1] + [replace(faults[-1], lost_fraction=value)]
    if key == "fault.progressive":
        return [replace(f, progressive=value) for f in faults]
    first = faults[0].time_s if faults[0].time_s is not None else (
        faults[0].time_window_s[0] if faults[0].time_window_s else value)
    return [replace(f, time_s=(f.time_s - first + value) if f.time_s is not None else value,
                    time_window_s=None) if f.at_waypoint is None else f for f in faults]


def apply_overrides(scn: Scenario, overrides: dict[str, Any]) -> Scenario:
    """`--set key=value` semantics (the campaign's axes too), checked as the file is."""
    src = f"{scn.source} (override)"
    out = scn
    for key, v in overrides.items():
        validate_key(key)
        if key.startswith("params."):
            out = replace(out, params={**out.params, key[7:]: number(src, key, v)})
        elif key in _WIND_AXES:
            w = list(out.wind_N)
            w[_WIND_AXES[key]] = number(src, key, v, -WIND_MAX_M_S, WIND_MAX_M_S)
            out = replace(out, wind_N=tuple(w))
        elif key.startswith("fault."):
            faults = list(out.faults) or [Fault(time_s=0.0)]
            out = replace(out, faults=tuple(_override_faults(src, key, v, faults)))
        else:
            k = _BY_OVERRIDE[key]
            if k.attr.startswith("turn.") and out.kind != "turn":
                raise fail(src, key, f"scenario kind {out.kind!r} flies no turn manoeuvre")
            out = _set(out, k.attr, k.check(src, key, v, from_cli=True))
    return _check_whole(src, out)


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


def _get(obj, attr: str):
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


def to_toml_dict(scn: Scenario) -> dict[str, Any]:
    """The resolved scenario, as written to a run folder's scenario.toml."""
    d: dict[str, Any] = {}
    for section, (_, written) in _SECTIONS.items():
        if not written(scn):
            continue
        t: dict[str, Any] = {}
        if section == "mission":
            t["file"] = scn.mission_file
        if section == "waypoints":
            t["points_N"] = [list(p) for p in scn.waypoints.points_N]
        for name, k in _keys_of(section).items():
            v = _get(scn, k.attr)
            t[name] = list(v) if k.kind == "vec3" else v
        d[section] = t
    fl = []
    for f in scn.faults:
        e: dict[str, Any] = {"rotor": f.rotor, "lost_fraction": f.lost_fraction}
        e.update({"progressive": True} if f.progressive else {})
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
