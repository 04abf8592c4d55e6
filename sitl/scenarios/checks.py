"""Typed reading of scenario values: every refusal names the file and the key."""
from __future__ import annotations

import math


class ScenarioError(ValueError):
    """A scenario file or override that cannot be flown; the message names key and file."""


def fail(src: str, key: str, why: str) -> ScenarioError:
    return ScenarioError(f"{src}: {key}: {why}")


def number(src, key, v, lo=-math.inf, hi=math.inf, integer=False):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise fail(src, key, f"expected a number, got {type(v).__name__} {v!r}")
    if integer and int(v) != v:
        raise fail(src, key, f"expected an integer, got {v!r}")
    if not math.isfinite(v) or not lo <= v <= hi:
        raise fail(src, key, f"{v!r} is outside [{lo}, {hi}]")
    return int(v) if integer else float(v)


def vec3(src, key, v, lo=-math.inf, hi=math.inf):
    if not isinstance(v, list) or len(v) != 3:
        raise fail(src, key, f"expected a list of 3 numbers, got {v!r}")
    return tuple(number(src, f"{key}[{i}]", x, lo, hi) for i, x in enumerate(v))
