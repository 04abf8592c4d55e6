"""Campaign results: results.csv (one row per run, appended and flushed as each finishes,
the resume record), summary.json (success rate, breakdowns, worst cases with the command
that replays each).

CSV columns: run_id, status (passed|failed|error), passed, seed, duration_s, error, then
the swept scenario parameters as `set:<key>`, then every metric any run returned (sorted).
A row that brings a metric not seen before rewrites the file once with the wider header
(atomically: temp file + rename). Re-reading takes the last row of each run id.
"""
from __future__ import annotations

import csv
import json
import math
import os
import shlex
from pathlib import Path
from typing import Any

BASE = ["run_id", "status", "passed", "seed", "duration_s", "error"]


def _cell(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, dict)):
        return json.dumps(v)
    return "" if v is None else str(v)  # str(float) round-trips exactly


def parse_cell(s: str) -> Any:
    if s == "":
        return None
    if s in ("true", "false"):
        return s == "true"
    try:
        return int(s)
    except ValueError:
        pass
    try:
        return float(s)
    except ValueError:
        pass
    if s[:1] in "[{":
        try:
            return json.loads(s)
        except json.JSONDecodeError:
            pass
    return s


class ResultsCsv:
    def __init__(self, path: Path, override_keys: list[str]):
        self.path = Path(path)
        self.override_keys = list(override_keys)
        self.header: list[str] | None = None
        self.rows: dict[str, dict] = {}  # run_id -> parsed row (last wins)
        if self.path.exists() and self.path.stat().st_size > 0:
            self._load()

    def _load(self) -> None:
        with open(self.path, newline="") as f:
            reader = csv.reader(f)
            self.header = next(reader, None)
            for cells in reader:
                if len(cells) != len(self.header):
                    continue  # a row cut by a crash mid-write
                raw = dict(zip(self.header, cells))
                self.rows[raw["run_id"]] = self._parse(raw)
        if self.header and self.header[:len(BASE)] != BASE:
            raise ValueError(f"{self.path} is not a campaign results file (header {self.header[:6]})")

    def _parse(self, raw: dict[str, str]) -> dict:
        row = {k: parse_cell(raw.get(k, "")) for k in BASE}
        row["run_id"] = raw["run_id"]
        row["error"] = raw.get("error", "")
        row["overrides"] = {k[4:]: parse_cell(v) for k, v in raw.items() if k.startswith("set:")}
        row["metrics"] = {k: parse_cell(v) for k, v in raw.items()
                          if k not in BASE and not k.startswith("set:") and v != ""}
        return row

    def _line(self, row: dict) -> list[str]:
        values = {k: row.get(k) for k in BASE}
        values.update({f"set:{k}": v for k, v in row.get("overrides", {}).items()})
        values.update(row.get("metrics", {}))
        return [_cell(values.get(k)) for k in self.header]

    def write(self, row: dict) -> None:
        """Append one finished run and flush it to disk before returning."""
        stored = {**{k: row.get(k) for k in BASE}, "overrides": row.get("overrides", {}),
                  "metrics": row.get("metrics", {})}
        new_keys = sorted(set(stored["metrics"]) - set(self.header or ()))
        if self.header is None or new_keys:
            old = self.header or BASE + [f"set:{k}" for k in ["scenario"] + self.override_keys]
            self.header = old + new_keys
            self.rows[row["run_id"]] = stored
            self._rewrite()
            return
        self.rows[row["run_id"]] = stored
        with open(self.path, "a", newline="") as f:
            csv.writer(f).writerow(self._line(stored))
            f.flush()
            os.fsync(f.fileno())

    def _rewrite(self) -> None:
        tmp = self.path.with_name(self.path.name + ".tmp")
        with open(tmp, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(self.header)
            for r in self.rows.values():
                w.writerow(self._line(r))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.path)


def _fmt_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_fmt_value(x) for x in v) + "]"
    return str(v)


def replay_command(scenario: str, overrides: dict, seed: int) -> str:
    parts = ["m4", "scenario", shlex.quote(scenario)]
    for k, v in overrides.items():
        if k == "scenario":
            continue
        parts += ["--set", shlex.quote(f"{k}={_fmt_value(v)}")]
    return " ".join(parts + ["--seed", str(seed)])


def _sort_key(v):
    return (0, v, "") if isinstance(v, (int, float)) and not isinstance(v, bool) else (1, 0, str(v))


def _group(rows: list[dict], key: str) -> dict:
    out: dict[str, dict] = {}
    for r in sorted(rows, key=lambda r: _sort_key(r["overrides"].get(key))):
        g = out.setdefault(_fmt_value(r["overrides"].get(key)), {"runs": 0, "passed": 0})
        g["runs"] += 1
        g["passed"] += bool(r["passed"])
    for g in out.values():
        g["success_rate"] = round(g["passed"] / g["runs"], 4)
    return out


def _score(r: dict, metric: str | None) -> float:
    v = r["metrics"].get(metric) if metric else None
    return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else -math.inf


def summarise(camp, plan, results: ResultsCsv, wall_s: float, executed: int) -> dict:
    planned = {s.run_id for s in plan}
    rows = [r for rid, r in sorted(results.rows.items()) if rid in planned]
    n = len(rows)
    passed = sum(bool(r["passed"]) for r in rows)
    errors = [r for r in rows if r["status"] == "error"]
    failed = [r for r in rows if r["status"] == "failed"]
    by = {}
    categorical = ["scenario"] + sorted(d.key for d in camp.dims if d.kind == "choice" and d.key != "seed")
    for key in categorical:
        distinct = {_fmt_value(r["overrides"].get(key)) for r in rows}
        if 1 < len(distinct) <= 12:
            by[key] = _group(rows, key)
    worst = sorted(errors + failed, key=lambda r: (r["status"] != "error", -_score(r, camp.worst_metric)))
    if camp.worst_metric and len(worst) < camp.worst_count:  # then the closest passes
        ok = sorted((r for r in rows if r["passed"]), key=lambda r: -_score(r, camp.worst_metric))
        worst += [r for r in ok if _score(r, camp.worst_metric) > -math.inf]
    worst_cases = []
    for r in worst[:camp.worst_count]:
        case = {"run_id": r["run_id"], "status": r["status"], "seed": r["seed"],
                "overrides": r["overrides"],
                "replay": replay_command(r["overrides"].get("scenario", camp.scenario), r["overrides"], r["seed"])}
        if r.get("error"):
            case["error"] = r["error"]
        if camp.worst_metric:
            case[camp.worst_metric] = r["metrics"].get(camp.worst_metric)
        worst_cases.append(case)
    durations = [r["duration_s"] for r in rows if isinstance(r.get("duration_s"), (int, float))]
    return {
        "campaign": camp.name, "scenario": camp.scenario, "source": camp.source, "seed": camp.seed,
        "mode": camp.mode, "runner": camp.runner,
        "runs_planned": len(plan), "runs_completed": n, "passed": passed, "failed": len(failed),
        "errors": len(errors),
        "success_rate": round(passed / n, 4) if n else None,
        "success_rate_excluding_errors": round(passed / (n - len(errors)), 4) if n - len(errors) else None,
        "complete": n == len(plan),
        "by": by,
        "worst_metric": camp.worst_metric,
        "worst_cases": worst_cases,
        "this_session": {"runs": executed, "wall_s": round(wall_s, 2),
                         "runs_per_min": round(executed / wall_s * 60, 2) if wall_s > 0 and executed else None},
        "mean_run_s": round(sum(durations) / len(durations), 3) if durations else None,
    }
