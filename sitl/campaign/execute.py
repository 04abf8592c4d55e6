"""Running one campaign case, wherever it runs (a local worker process or a Ray task).

The runner is named by a string so a fresh worker process can import it:
"package.module:function" or "/path/to/file.py:function". It is called as
`run_one(overrides: dict, seed: int) -> dict` and must return at least {"passed": bool};
`overrides["scenario"]` names the scenario, the other keys are scenario parameters.
"""
from __future__ import annotations

import importlib
import importlib.util
import math
import os
import sys
import time
import traceback
from typing import Any, Callable

_RESOLVED: dict[str, Callable] = {}


class RunnerError(ValueError):
    """The runner string does not name an importable callable."""


def resolve(path: str) -> Callable[[dict, int], dict]:
    if path in _RESOLVED:
        return _RESOLVED[path]
    mod_name, sep, fn_name = path.rpartition(":")
    if not sep or not mod_name or not fn_name:
        raise RunnerError(f"runner {path!r}: expected 'module:function' or 'file.py:function'")
    try:
        if mod_name.endswith(".py"):
            file = os.path.abspath(mod_name)
            unique = "m4_campaign_runner_" + str(abs(hash(file)))
            spec = importlib.util.spec_from_file_location(unique, file)
            if spec is None or not os.path.exists(file):
                raise RunnerError(f"runner {path!r}: no such file {file}")
            module = importlib.util.module_from_spec(spec)
            sys.modules[unique] = module
            spec.loader.exec_module(module)
        else:
            module = importlib.import_module(mod_name)
    except RunnerError:
        raise
    except Exception as e:
        raise RunnerError(f"runner {path!r} cannot be imported: {type(e).__name__}: {e}") from None
    fn = getattr(module, fn_name, None)
    if not callable(fn):
        raise RunnerError(f"runner {path!r}: {mod_name} has no function {fn_name!r}")
    _RESOLVED[path] = fn
    return fn


def _jsonable(v: Any):
    if isinstance(v, (bool, int, str)) or v is None:
        return v
    if isinstance(v, float):
        return v if math.isfinite(v) else repr(v)
    try:
        import numpy as np
        if isinstance(v, np.generic):
            return _jsonable(v.item())
        if isinstance(v, np.ndarray):
            return [_jsonable(x) for x in v.tolist()]
    except ImportError:
        pass
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    return str(v)


def execute(runner: str, run_id: str, overrides: dict, seed: int) -> dict:
    """Run one case; never raises. The row: run_id, status (passed|failed|error), passed,
    seed, duration_s, error, metrics (the runner's dict minus 'passed')."""
    t0 = time.perf_counter()
    row: dict[str, Any] = {"run_id": run_id, "seed": seed, "overrides": overrides}
    try:
        fn = resolve(runner)
        result = fn(dict(overrides), int(seed))
        if not isinstance(result, dict) or not isinstance(result.get("passed"), (bool, int)):
            raise TypeError(f"runner returned {type(result).__name__}, not a dict with a bool 'passed'")
        passed = bool(result["passed"])
        row.update(status="passed" if passed else "failed", passed=passed, error="",
                   metrics={k: _jsonable(v) for k, v in result.items() if k != "passed"})
    except BaseException as e:  # a crashing case must not take the campaign with it
        if isinstance(e, KeyboardInterrupt):
            raise
        tb = traceback.extract_tb(e.__traceback__)
        where = f" (at {os.path.basename(tb[-1].filename)}:{tb[-1].lineno})" if tb else ""
        row.update(status="error", passed=False, error=f"{type(e).__name__}: {e}{where}", metrics={})
    row["duration_s"] = round(time.perf_counter() - t0, 3)
    return row


def error_row(run_id: str, overrides: dict, seed: int, error: str, duration_s: float = 0.0) -> dict:
    return {"run_id": run_id, "seed": seed, "overrides": overrides, "status": "error",
            "passed": False, "error": error, "metrics": {}, "duration_s": round(duration_s, 3)}
