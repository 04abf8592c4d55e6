"""Campaign (sweep) files: TOML, validated completely before any run starts.

    [campaign]
    name = "rotor-loss-200"
    scenario = "stage2-hover"      # built-in scenario name or a file
    runs = 200                     # random sampling count (a grid needs none)
    seed = 1
    # optional: mode = "random"|"grid", runner = "pkg.module:function" (or "file.py:function"),
    #           timeout_s = 600 (per run), worst_metric = "max_pos_err_m", worst_count = 10
    [sweep]
    "fault.rotor" = [1, 2, 3, 4]          # list = a choice (a grid axis in grid mode)
    "fault.time_s" = {min = 2.0, max = 6.0}   # uniform draw
    "fault.lost_fraction" = {min = 0.5, max = 1.0, step = 0.25}   # the values 0.5, 0.75, 1.0
    "articulation" = "full"               # a constant
    "scenario" = ["stage2-hover", "stage2-waypoints"]   # the scenario itself may be swept
    "seed" = [1, 2, 3]                    # the run seeds (else drawn from the campaign seed)

Mode: random when any entry is a {min, max} range (then `runs` is required), else grid:
the cartesian product of the lists, repeated with fresh seeds until `runs` runs if `runs`
is larger. Run i's values depend only on (campaign seed, i), so raising `runs` later keeps
every finished run valid (resume).
"""
from __future__ import annotations

import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

DEFAULT_RUNNER = "sitl.scenarios.runner:run_case"
REPO = Path(__file__).resolve().parents[2]
SPECIAL_KEYS = ("scenario", "seed")  # not scenario overrides: which scenario, which seed


class CampaignError(ValueError):
    """A campaign file that cannot be run; the message names the file and the key."""


def validate_key(key: str) -> None:
    """Raise CampaignError for a key the scenario runner would not understand (the scenario
    schema's override keys)."""
    if key in SPECIAL_KEYS:
        return
    from sitl.scenarios.schema import validate_key as schema_validate
    try:
        schema_validate(key)
    except ValueError as e:
        raise CampaignError(str(e)) from None


def validate_run(scenario: str, overrides: dict[str, Any], _cache: dict | None = None) -> None:
    """Dry-run the overrides against the scenario (loads and applies, flies nothing), so a
    value the scenario refuses (rotor 5, a fraction of 1.5) stops the campaign up front."""
    from sitl.scenarios import schema
    cache = {} if _cache is None else _cache
    try:
        if scenario not in cache:
            cache[scenario] = schema.load(scenario)
        schema.apply_overrides(cache[scenario], {k: v for k, v in overrides.items()
                                                 if k not in SPECIAL_KEYS})
    except ValueError as e:
        raise CampaignError(str(e)) from None


@dataclass(frozen=True)
class Dimension:
    key: str
    kind: str  # "choice" | "uniform" | "const"
    values: tuple = ()
    lo: float = 0.0
    hi: float = 0.0

    def draw(self, rng: np.random.Generator):
        if self.kind == "uniform":
            return float(rng.uniform(self.lo, self.hi))
        if self.kind == "const":
            return self.values[0]
        return self.values[int(rng.integers(len(self.values)))]


@dataclass(frozen=True)
class RunSpec:
    run_id: str
    index: int
    scenario: str
    overrides: dict[str, Any]  # what run_one gets (includes "scenario")
    seed: int

    def key(self) -> str:
        """Identity for resume checks: same id must mean the same run."""
        return json.dumps({"o": self.overrides, "s": self.seed}, sort_keys=True)


@dataclass(frozen=True)
class Campaign:
    name: str
    scenario: str
    dims: tuple[Dimension, ...]
    runs: int | None = None
    seed: int = 0
    mode: str = "grid"
    runner: str = DEFAULT_RUNNER
    timeout_s: float | None = None
    worst_metric: str | None = None
    worst_count: int = 10
    source: str = "<inline>"
    text: str = field(default="", repr=False)

    @property
    def override_keys(self) -> list[str]:
        return sorted(d.key for d in self.dims if d.key != "seed")

    def expand(self) -> list[RunSpec]:
        specs = []
        if self.mode == "grid":
            axes = [d for d in self.dims]
            grid = list(itertools.product(*[d.values for d in axes]))
            n = self.runs if self.runs is not None else len(grid)
            for i in range(n):
                values = dict(zip((d.key for d in axes), grid[i % len(grid)]))
                specs.append(self._spec(i, values, np.random.default_rng([self.seed, i])))
        else:
            for i in range(self.runs or 0):
                rng = np.random.default_rng([self.seed, i])
                values = {d.key: d.draw(rng) for d in sorted(self.dims, key=lambda d: d.key)}
                specs.append(self._spec(i, values, rng))
        return specs

    def _spec(self, i: int, values: dict, rng: np.random.Generator) -> RunSpec:
        seed = values.pop("seed", None)
        if seed is None:
            seed = int(rng.integers(0, 2**31 - 1))
        scenario = values.pop("scenario", self.scenario)
        overrides = {"scenario": scenario, **dict(sorted(values.items()))}
        return RunSpec(f"{i:05d}", i, scenario, overrides, int(seed))


def _dimension(src: str, key: str, v: Any) -> Dimension:
    where = f"{src}: [sweep] {key!r}"
    if isinstance(v, list):
        if not v:
            raise CampaignError(f"{where}: an empty list has nothing to choose from")
        return Dimension(key, "choice", tuple(v))
    if isinstance(v, dict):
        extra = set(v) - {"min", "max", "step"}
        if extra or not {"min", "max"} <= set(v):
            raise CampaignError(f"{where}: a range is {{min = .., max = .. [, step = ..]}}, got {v!r}")
        lo, hi = v["min"], v["max"]
        for name, x in (("min", lo), ("max", hi), ("step", v.get("step", 1.0))):
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                raise CampaignError(f"{where}: {name} must be a finite number, got {x!r}")
        if lo > hi:
            raise CampaignError(f"{where}: min {lo} is above max {hi}")
        if "step" in v:
            step = v["step"]
            if step <= 0:
                raise CampaignError(f"{where}: step must be positive")
            n = int(math.floor((hi - lo) / step + 1e-9)) + 1
            if n > 10000:
                raise CampaignError(f"{where}: {n} values is too many for one axis")
            vals = [lo + k * step for k in range(n)]
            if all(isinstance(x, int) for x in (lo, hi, step)):
                vals = [int(x) for x in vals]
            else:
                vals = [round(x, 12) for x in vals]
            return Dimension(key, "choice", tuple(vals))
        return Dimension(key, "uniform", lo=float(lo), hi=float(hi))
    return Dimension(key, "const", (v,))


def _beside(src: str, v: Any) -> Any:
    """Scenario files named relative to the campaign file (built-in names pass unchanged), kept
    relative to the repository when inside it: every node of a cluster finds them in its own
    checkout, whatever its working directory."""
    if isinstance(v, list):
        return [_beside(src, x) for x in v]
    if isinstance(v, str) and v.endswith(".toml") and not Path(v).is_absolute() and src != "<inline>" \
            and (Path(src).parent / v).exists():
        p = (Path(src).parent / v).resolve()
        return str(p.relative_to(REPO)) if p.is_relative_to(REPO) else str(p)
    return v


def parse(data: dict[str, Any], src: str = "<inline>", text: str = "") -> Campaign:
    unknown = set(data) - {"campaign", "sweep"}
    if unknown:
        raise CampaignError(f"{src}: unknown table(s) {', '.join(sorted(unknown))} (allowed: campaign, sweep)")
    c = data.get("campaign")
    if not isinstance(c, dict):
        raise CampaignError(f"{src}: missing [campaign] table")
    allowed = {"name", "scenario", "runs", "seed", "mode", "runner", "timeout_s", "worst_metric",
               "worst_count", "description"}
    for k in c:
        if k not in allowed:
            raise CampaignError(f"{src}: [campaign] {k!r}: unknown key (allowed: {', '.join(sorted(allowed))})")
    name = c.get("name")
    if not isinstance(name, str) or not name or "/" in name or name.startswith("."):
        raise CampaignError(f"{src}: [campaign] name must be a plain non-empty string, got {name!r}")
    sweep = data.get("sweep", {})
    if not isinstance(sweep, dict):
        raise CampaignError(f"{src}: [sweep] must be a table of key = values")
    for key in sweep:  # every key checked before anything else happens
        try:
            validate_key(key)
        except CampaignError as e:
            raise CampaignError(f"{src}: [sweep] {e}") from None
    dims = tuple(_dimension(src, k, _beside(src, v) if k == "scenario" else v) for k, v in sweep.items())
    scenario = c.get("scenario")
    if scenario is None and "scenario" not in sweep:
        raise CampaignError(f"{src}: [campaign] scenario is missing (a built-in name or a file)")
    if scenario is not None and not isinstance(scenario, str):
        raise CampaignError(f"{src}: [campaign] scenario must be a string")
    if scenario and not Path(scenario).is_absolute() and src != "<inline>":
        cand = Path(src).parent / scenario
        if cand.suffix == ".toml" and cand.exists():
            scenario = str(cand)
    runs = c.get("runs")
    if runs is not None and (isinstance(runs, bool) or not isinstance(runs, int) or runs < 1):
        raise CampaignError(f"{src}: [campaign] runs must be a positive integer, got {runs!r}")
    seed = c.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise CampaignError(f"{src}: [campaign] seed must be a non-negative integer, got {seed!r}")
    has_range = any(d.kind == "uniform" for d in dims)
    mode = c.get("mode", "random" if has_range else "grid")
    if mode not in ("random", "grid"):
        raise CampaignError(f"{src}: [campaign] mode must be 'random' or 'grid', got {mode!r}")
    if mode == "grid" and has_range:
        raise CampaignError(f"{src}: grid mode cannot use {{min, max}} ranges without a step")
    if mode == "random" and runs is None:
        raise CampaignError(f"{src}: [campaign] runs is required for random sampling")
    runner = c.get("runner", DEFAULT_RUNNER)
    if not isinstance(runner, str) or ":" not in runner:
        raise CampaignError(f"{src}: [campaign] runner must be 'module:function' or 'file.py:function'")
    timeout = c.get("timeout_s")
    if timeout is not None and (isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or timeout <= 0):
        raise CampaignError(f"{src}: [campaign] timeout_s must be a positive number")
    worst_count = c.get("worst_count", 10)
    if isinstance(worst_count, bool) or not isinstance(worst_count, int) or worst_count < 0:
        raise CampaignError(f"{src}: [campaign] worst_count must be a non-negative integer")
    return Campaign(name=name, scenario=scenario or "", dims=dims, runs=runs, seed=seed, mode=mode,
                    runner=runner, timeout_s=float(timeout) if timeout else None,
                    worst_metric=c.get("worst_metric"), worst_count=worst_count, source=src, text=text)


def load(path: str) -> Campaign:
    p = Path(path)
    try:
        text = p.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise CampaignError(f"{path}: cannot read: {e}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise CampaignError(f"{path}: not valid TOML: {e}") from None
    return parse(data, str(p), text)


def validate_axes(camp: Campaign, cache: dict | None = None) -> None:
    """Every axis against every scenario it sweeps: each listed value and both ends of a
    range must be something the runner can apply (a turn axis needs a turn scenario, a
    fraction stays in [0, 1], a rotor exists), whatever the draws happen to be."""
    cache = {} if cache is None else cache
    scen_dim = next((d for d in camp.dims if d.key == "scenario"), None)
    scenarios = scen_dim.values if scen_dim is not None else (camp.scenario,)
    for d in camp.dims:
        if d.key in SPECIAL_KEYS:
            continue
        values = (d.lo, d.hi) if d.kind == "uniform" else d.values
        for scenario in scenarios:
            for v in values:
                try:
                    validate_run(scenario, {d.key: v}, cache)
                except CampaignError as e:
                    raise CampaignError(f"{camp.source}: [sweep] {d.key!r} = {v!r} on {scenario}: {e}") from None


def validate_plan(camp: Campaign, plan: list[RunSpec]) -> None:
    """Every axis, then every run's values against its scenario, before the first run starts."""
    seen: set[str] = set()
    cache: dict = {}
    validate_axes(camp, cache)
    for spec in plan:
        sig = json.dumps(spec.overrides, sort_keys=True)
        if sig in seen:
            continue
        seen.add(sig)
        try:
            validate_run(spec.scenario, spec.overrides, cache)
        except CampaignError as e:
            raise CampaignError(f"{camp.source}: run {spec.run_id}: {e}") from None
