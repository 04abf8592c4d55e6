"""Running a campaign end to end: validate, resume, execute, summarise, plot.

    summary = run_campaign("missions/campaigns/rotor-loss-200.toml", workers=2)

The output folder (default runs/campaign-<name>/) holds campaign.toml (the file as run),
results.csv, summary.json and the plots. Running the same campaign into the same folder
resumes: finished run ids are skipped (add retry_errors=True to re-run crashed ones).
"""
from __future__ import annotations

import dataclasses
import json
import os
import sys
import time
from pathlib import Path

from sitl.campaign.execute import RunnerError, resolve
from sitl.campaign.progress import Progress
from sitl.campaign.results import ResultsCsv, _cell, summarise
from sitl.campaign.sweep import Campaign, CampaignError, RunSpec, load, validate_plan


def default_out_dir(camp: Campaign) -> Path:
    return Path("runs") / f"campaign-{camp.name}"


def _check_resume(camp: Campaign, plan: list[RunSpec], results: ResultsCsv) -> None:
    """A finished row must be the same run the plan would make now (same seed, same values);
    otherwise the file changed under the results and mixing them would lie."""
    by_id = {s.run_id: s for s in plan}
    for rid, row in results.rows.items():
        spec = by_id.get(rid)
        if spec is None:
            continue  # runs beyond a now-smaller `runs`: kept, not summarised
        same = _cell(row["seed"]) == _cell(spec.seed) and all(
            _cell(row["overrides"].get(k)) == _cell(v) for k, v in spec.overrides.items())
        if not same:
            raise CampaignError(
                f"{results.path} holds run {rid} with other values than {camp.source} makes now "
                f"(the campaign file changed?); use another --out folder or delete the old results")


def run_campaign(path: str | Campaign, out_dir: str | Path | None = None, workers: int | None = None,
                 ray_address: str | None = None, retry_errors: bool = False, progress: bool = True,
                 runner: str | None = None, plots: bool = True, limit: int | None = None) -> dict:
    camp = load(path) if isinstance(path, (str, os.PathLike)) else path
    if runner:
        camp = dataclasses.replace(camp, runner=runner)
    plan = camp.expand()
    validate_plan(camp, plan)  # the whole plan, also when only a sample flies
    full = len(plan)
    plan = plan[:limit] if limit else plan
    try:
        resolve(camp.runner)  # a runner that cannot import fails here, not 200 times
    except RunnerError as e:
        raise CampaignError(f"{camp.source}: {e}") from None
    out = Path(out_dir) if out_dir else default_out_dir(camp)
    out.mkdir(parents=True, exist_ok=True)
    results = ResultsCsv(out / "results.csv", camp.override_keys)
    _check_resume(camp, plan, results)
    if camp.text:
        (out / "campaign.toml").write_text(camp.text)

    def finished(spec: RunSpec) -> bool:
        row = results.rows.get(spec.run_id)
        return row is not None and not (retry_errors and row["status"] == "error")

    todo = [s for s in plan if not finished(s)]
    done_before = len(plan) - len(todo)
    if done_before and progress:
        print(f"campaign {camp.name}: resuming, {done_before} of {len(plan)} runs already in {out}",
              file=sys.stderr)
    bar = Progress(len(plan), done_before, label=camp.name, enabled=progress)
    executed = 0

    def on_result(row: dict) -> None:
        nonlocal executed
        executed += 1
        results.write(row)
        bar.update(row)

    t0 = time.monotonic()
    try:
        if ray_address:
            from sitl.campaign.ray_runner import run_ray
            def on_resubmit(spec: RunSpec, why: str) -> None:
                if progress:
                    print(f"\ncampaign {camp.name}: run {spec.run_id} lost its node ({why[:120]}); "
                          f"running it again", file=sys.stderr, flush=True)
            run_ray(ray_address, camp.runner, todo, on_result, camp.timeout_s, on_resubmit=on_resubmit)
        else:
            from sitl.campaign.pool import run_local
            run_local(camp.runner, todo, on_result, workers, camp.timeout_s)
    finally:
        bar.draw(final=True)
        summary = summarise(camp, plan, results, time.monotonic() - t0, executed)
        summary["out_dir"] = str(out)
        if len(plan) < full:
            summary["sample_of"] = full
        summary["backend"] = f"ray:{ray_address}" if ray_address else f"local:{workers or os.cpu_count()}"
        if plots:
            try:
                from sitl.campaign.plots import plot_campaign
                rows = [results.rows[s.run_id] for s in plan if s.run_id in results.rows]
                summary["plots"] = plot_campaign(summary, rows, ["scenario"] + camp.override_keys, out)
                from sitl.campaign.envelope_map import is_envelope, write_map
                if is_envelope(rows):
                    summary["plots"].append(str(write_map(out)))
            except Exception as e:  # a plot problem must not lose the summary
                summary["plots_error"] = f"{type(e).__name__}: {e}"
        (out / "summary.json").write_text(json.dumps(summary, indent=1))
    return summary
