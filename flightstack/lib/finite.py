"""One finiteness check for the per-tick cores (a sum is finite iff every term is, overflow
aside: one cheap reduction per array instead of an isfinite array per call)."""
from __future__ import annotations

import math

import numpy as np


def all_finite(*arrays) -> bool:
    """Every entry of every array (or number) finite; False for what is not numeric."""
    try:
        for a in arrays:
            if isinstance(a, np.ndarray):
                # The cores' vectors have 3-8 entries: a sum of Python floats is several
                # times cheaper than a numpy reduction there.
                s = sum(a.ravel().tolist()) if a.size <= 32 else a.sum()
            else:
                s = np.sum(a)
            if not math.isfinite(float(s)):
                return False
        return True
    except (TypeError, ValueError):
        return False
