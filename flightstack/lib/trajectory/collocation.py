"""The thesis's agile-mode reference handling (§3.2, "reference handling via collocation"):
instead of handing the NMPC the nominal reference as it stands, intermediate references are
collocated from the vehicle's current state toward the nominal trajectory over the horizon.

The error at the start, e_p = p0 - p_ref(t0) and e_v = v0 - v_ref(t0), is carried by cubic
Hermite basis functions that reach zero value and slope at the horizon's end, so the k-th
reference is the nominal one plus a smoothly vanishing correction:
    p_k = p_ref_k + h00(tau) e_p + h10(tau) T e_v,   tau = t_k / T
with matching velocity and acceleration feed-forward. Recomputed every cycle, the sequence of
references starts where the vehicle is and joins the plan by the end of the horizon.
"""
from __future__ import annotations

import numpy as np


def collocate(t_rel: np.ndarray, p_ref: np.ndarray, v_ref: np.ndarray, a_ref: np.ndarray,
              p0: np.ndarray, v0: np.ndarray, blend_s: float | None = None):
    """Return (p, v, a) [K,3]: the nominal samples with the start error blended out over
    blend_s seconds (default: the whole horizon)."""
    t_rel = np.asarray(t_rel, dtype=float)
    T = float(blend_s if blend_s is not None else t_rel[-1] - t_rel[0])
    if T <= 1e-6:
        return p_ref.copy(), v_ref.copy(), a_ref.copy()
    tau = np.clip((t_rel - t_rel[0]) / T, 0.0, 1.0)[:, None]
    inside = (t_rel - t_rel[0] < T)[:, None]
    e_p = np.asarray(p0, dtype=float) - p_ref[0]
    e_v = np.asarray(v0, dtype=float) - v_ref[0]
    h00 = 2 * tau ** 3 - 3 * tau ** 2 + 1
    h10 = tau ** 3 - 2 * tau ** 2 + tau
    d00 = (6 * tau ** 2 - 6 * tau) / T
    d10 = 3 * tau ** 2 - 4 * tau + 1
    dd00 = (12 * tau - 6) / T ** 2 * inside
    dd10 = (6 * tau - 4) / T * inside
    p = p_ref + h00 * e_p + h10 * T * e_v
    v = v_ref + d00 * e_p + d10 * e_v
    a = a_ref + dd00 * e_p + dd10 * e_v
    return p, v, a
