"""The filter as PX4's estimator_states: nominal states and error variances in its 24 slots."""
from __future__ import annotations

import numpy as np

from flightstack.lib.ekf.filter import IBA, IBG, IBH, IP, ITH, IV, InertialEkf
from flightstack.topics import EstimatorStates

# slot in estimator_states -> index of our error state (the same slot holds its variance)
_VAR_SLOTS = [(0, ITH), (1, ITH + 1), (2, ITH + 2)] + [(4 + k, IV + k) for k in range(3)] + \
    [(7 + k, IP + k) for k in range(3)] + [(10 + k, IBG + k) for k in range(3)] + \
    [(13 + k, IBA + k) for k in range(3)]
_SLOT = np.array([s for s, _ in _VAR_SLOTS])
_IDX = np.array([i for _, i in _VAR_SLOTS])


def estimator_states(ekf: InertialEkf, now_us: int, in_air: bool = True, at_rest: bool = False,
                     zvu_count: int = 0) -> EstimatorStates:
    x = np.full(24, np.nan)
    x[0:4] = ekf.q
    x[4:7] = ekf.v
    x[7:10] = ekf.p
    x[10:13] = ekf.bg
    x[13:16] = ekf.ba
    d = ekf.P.diagonal()
    c = np.full(24, np.nan)
    c[_SLOT] = d[_IDX]
    return EstimatorStates(timestamp_us=now_us, timestamp_sample_us=ekf.t_us, states=x, covariances=c,
                           baro_offset_m=ekf.bh, baro_offset_var_m2=float(d[IBH]), in_air=in_air, at_rest=at_rest,
                           zvu_count=zvu_count)
