"""Field defaults shared by the topic dataclasses (a fresh array per instance)."""
from __future__ import annotations

from dataclasses import field

import numpy as np

_EMPTY = np.zeros(0)


def _z(n: int):
    return field(default_factory=lambda: np.zeros(n))


def _nan(n: int):
    return field(default_factory=lambda: np.full(n, np.nan))
