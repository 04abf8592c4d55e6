"""One finiteness check for the per-tick cores (a sum is finite iff every term is, overflow
aside: one cheap reduction per array instead of an isfinite array per call)."""
from __future__ import annotations

import math

import numpy as np


def all_finite(*arrays) -> bool:
    """Every entry of every array (or number) finite; False for what is not numeric."""
    try:
        return all(math.isfinite(float(a.sum() if isinstance(a, np.ndarray) else np.sum(a))) for a in arrays)
    except (TypeError, ValueError):
        return False
