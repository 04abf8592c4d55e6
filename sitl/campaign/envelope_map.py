"""The envelope map: one PNG of an envelope campaign's results.csv.

    m4 envelope-map runs/campaign-envelope [--out docs/img/envelope-map.png]

Rows are the flight phases (the scenario each run flew), columns the lost fraction, sudden
or progressive; a cell pools the rotors and winds its runs drew. Each cell shows how many runs
met the phase's criteria and how many survived (no crash), its worst tilt after the fault and
its worst altitude error against the reference; the colour is the share that met the criteria.
A cell the statics call flyable (lib/envelope: the best static hover with the lost rotor keeps
more thrust than the phase needs against its drag at the phase's airspeed plus the wind) has a
frame: solid when it stays flyable with each rotor's maximum following the plant's battery
under that load, dashed when only the rated thrust makes it flyable; a cell the statics call
unflyable has none, and a cell no run reached is grey.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sitl.campaign.results import ResultsCsv

# phase name (scenario.name) -> (label, airspeed m/s, climb m/s, configuration)
PHASES = {
    "envelope-hover": ("hover", 0.0, 0.0, "fault_tolerant"),
    "envelope-climb": ("climb 2 m/s", 0.0, 2.0, "fault_tolerant"),
    "envelope-descent": ("descent 1.5 m/s", 0.0, -1.5, "fault_tolerant"),
    "envelope-cruise-3": ("cruise 3 m/s", 3.0, 0.0, "fault_tolerant"),
    "envelope-cruise-5": ("cruise 5 m/s", 5.0, 0.0, "fault_tolerant"),
    "envelope-cruise-8": ("cruise 8 m/s", 8.0, 0.0, "fault_tolerant"),
    "envelope-cruise-10": ("cruise 10 m/s", 10.0, 0.0, "fault_tolerant"),
    "envelope-agile-turn": ("agile turn 14.5 m/s (50 N)", 14.5, 0.0, "agile"),
}


@dataclass
class Cell:
    runs: int = 0
    passed: int = 0
    survived: int = 0
    worst_tilt_deg: float = math.nan
    worst_alt_err_m: float = math.nan
    flyable: bool | None = None  # the statics' verdict (rated thrust) for every run in the cell
    flyable_battery: bool | None = None  # ... with the rotors' maximum following the battery
    rotors: set = field(default_factory=set)


def _phase_of(scenario: str, _names: dict = {}) -> str:  # noqa: B006  (one load per file)
    from sitl.scenarios.schema import load
    if scenario not in _names:
        _names[scenario] = load(scenario).name
    return _names[scenario]


def thrust_needed(airspeed: float, climb: float, rotors_left: int = 3) -> float:
    """Thrust per unit weight a steady flight needs against the plant's drag (m4.AERO)."""
    from flightstack.model.m4 import AERO, NOMINAL
    W = NOMINAL.mass_kg * NOMINAL.g
    q = 0.5 * AERO.air_density_kg_m3
    d_h = q * AERO.body_cda_m2[0] * airspeed ** 2 + rotors_left * AERO.rotor_drag_N_per_m_s_at_hover * airspeed
    d_z = q * AERO.body_cda_m2[2] * climb * abs(climb)
    return math.hypot(1.0 + d_z / W, d_h / W)


def statics_flyable(config: str, rotor: int, fraction: float, airspeed: float, climb: float,
                    battery: bool = False, _cache: dict = {}) -> bool:  # noqa: B006  (memo of the hover search)
    """Whether the best static hover (lib/envelope) with `fraction` of `rotor` lost keeps more
    thrust than the phase needs. battery=True: each rotor's maximum follows the plant's battery
    as sitl.aero applies it (m4.battery_thrust_scale), at the pack voltage under that hover's own
    load on a full pack (the statics alone assume the rated thrust)."""
    from flightstack.lib.envelope.envelope import Envelope
    from flightstack.lib.envelope.statics import best_hover
    from flightstack.model.m4 import AGILE, FAULT_TOLERANT, N_ROTORS, NOMINAL, battery_thrust_scale
    from sitl.battery import Battery
    key = (config, rotor, round(fraction, 3))
    if key not in _cache:
        model = NOMINAL.with_limits(AGILE if config == "agile" else FAULT_TOLERANT)
        eta = np.ones(N_ROTORS)
        eta[rotor - 1] = 1.0 - fraction
        env = Envelope(model)
        h = best_hover(model, np.array(env.key(eta, 1 << (rotor - 1))), env.config.tilt_search_rad)
        bat = Battery()
        v_rated = bat.terminal_v(bat.current_a(np.full(N_ROTORS, model.weight_N / N_ROTORS)), remaining=1.0)
        v = bat.terminal_v(bat.current_a(h.T_N), remaining=1.0)
        _cache[key] = (h.thrust_ratio, h.thrust_ratio * battery_thrust_scale(v, v_rated))
    lam = _cache[key][1 if battery else 0]
    return lam > thrust_needed(airspeed, climb, 3 if fraction >= 0.99 else 4)


def cells(rows: list[dict]) -> tuple[list[str], list[tuple[float, bool]], dict]:
    names: dict[str, str] = {}
    out: dict[tuple[str, float, bool], Cell] = {}
    for r in rows:
        o, m = r["overrides"], r["metrics"]
        scen = str(o.get("scenario"))
        phase = names.setdefault(scen, _phase_of(scen))
        frac, prog = float(o.get("fault.lost_fraction", 1.0)), bool(o.get("fault.progressive", False))
        c = out.setdefault((phase, frac, prog), Cell())
        c.runs += 1
        c.passed += bool(r["passed"])
        c.survived += r["status"] != "error" and not m.get("crashed", True)
        for attr, key in (("worst_tilt_deg", "max_tilt_after_fault_deg"), ("worst_alt_err_m", "max_alt_err_after_fault_m")):
            v = m.get(key)
            if isinstance(v, (int, float)) and math.isfinite(v):
                setattr(c, attr, float(np.nanmax([getattr(c, attr), v])))
        _, air, climb, config = PHASES.get(phase, (phase, 0.0, 0.0, "fault_tolerant"))
        wind = math.hypot(float(o.get("wind.north_m_s", 0.0) or 0.0), float(o.get("wind.east_m_s", 0.0) or 0.0))
        args = (config, int(o.get("fault.rotor", 4)), frac, air + wind, climb)
        ok, ok_b = statics_flyable(*args), statics_flyable(*args, battery=True)
        c.flyable = ok if c.flyable is None else (c.flyable and ok)
        c.flyable_battery = ok_b if c.flyable_battery is None else (c.flyable_battery and ok_b)
        c.rotors.add(int(o.get("fault.rotor", 4)))
    known = any(k[0] in PHASES for k in out)  # an envelope campaign: every phase gets its row
    phases = [p for p in PHASES if known or any(k[0] == p for k in out)] + sorted({k[0] for k in out} - set(PHASES))
    cols = sorted({(k[1], prog) for k in out for prog in (False, True)})
    return phases, cols, out


def is_envelope(rows: list[dict]) -> bool:
    """Every run flew one of the envelope phases (the campaign then writes the map too)."""
    try:
        return bool(rows) and all(_phase_of(str(r["overrides"].get("scenario"))) in PHASES for r in rows)
    except ValueError:
        return False


def write_map(results_dir: str | Path, out: str | Path | None = None, title: str | None = None) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    results_dir = Path(results_dir)
    rows = list(ResultsCsv(results_dir / "results.csv", []).rows.values())
    if not rows:
        raise ValueError(f"{results_dir / 'results.csv'}: no runs to map")
    phases, cols, grid = cells(rows)
    fig, ax = plt.subplots(figsize=(1.9 * len(cols) + 2.6, 0.85 * len(phases) + 1.6))
    cmap = plt.get_cmap("RdYlGn")
    for i, ph in enumerate(phases):
        for j, col in enumerate(cols):
            c = grid.get((ph, *col))
            y = len(phases) - 1 - i
            if c is None:
                ax.add_patch(Rectangle((j, y), 1, 1, color="0.85"))
                ax.text(j + 0.5, y + 0.5, "not flown", ha="center", va="center", fontsize=7, color="0.4")
                continue
            ax.add_patch(Rectangle((j, y), 1, 1, color=cmap(c.passed / c.runs)))
            if c.flyable:  # solid: flyable on the battery too; dashed: only at the rated thrust
                ax.add_patch(Rectangle((j + 0.04, y + 0.04), 0.92, 0.92, fill=False, lw=1.6, color="k",
                                       ls="-" if c.flyable_battery else (0, (3, 2))))
            ax.text(j + 0.5, y + 0.5, f"met {c.passed}/{c.runs}, alive {c.survived}\n"
                    f"tilt {c.worst_tilt_deg:.0f}°, dz {c.worst_alt_err_m:.2f} m", ha="center", va="center", fontsize=7)
    ax.set_xlim(0, len(cols))
    ax.set_ylim(0, len(phases))
    ax.set_xticks(np.arange(len(cols)) + 0.5,
                  [f"{100 * f:.0f} % {'progressive' if p else 'sudden'}" for f, p in cols], fontsize=8)
    ax.set_yticks(np.arange(len(phases)) + 0.5, [PHASES.get(p, (p,))[0] for p in reversed(phases)], fontsize=8)
    n, ok = len(rows), sum(bool(r["passed"]) for r in rows)
    planned = None
    if (results_dir / "summary.json").exists():
        import json
        planned = json.loads((results_dir / "summary.json").read_text()).get("sample_of")
    sample = f", the first {n} (a seeded sample) of {planned} planned" if planned else ""
    ax.set_title(title or f"{results_dir.name}: {ok} of {n} runs met their phase's criteria, "
                 f"{sum(c.survived for c in grid.values())} survived{sample}", fontsize=10)
    fig.text(0.01, 0.01, "colour: share of the cell's runs that met the criteria; tilt: worst after the fault; "
             "dz: worst altitude error against the reference. Frame: the statics call the cell flyable "
             "(solid: also on the battery; dashed: at the rated thrust only; none: not at all)", fontsize=7)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    path = Path(out) if out else results_dir / "envelope_map.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def register(subparsers) -> None:
    p = subparsers.add_parser("envelope-map", help="the envelope map (one PNG) of an envelope campaign's results")
    p.add_argument("results", help="the campaign's output folder (holding results.csv)")
    p.add_argument("--out", default=None, help="PNG path (default RESULTS/envelope_map.png)")
    p.set_defaults(func=lambda a: print(write_map(a.results, a.out)) or 0)
