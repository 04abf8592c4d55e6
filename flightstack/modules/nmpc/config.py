"""Parameter store -> lib config for the NMPC module."""
from __future__ import annotations

import math

from dataclasses import replace

from flightstack.lib.nmpc.config import NmpcConfig, make
from flightstack.params import ParamStore

# M4_NMPC_FAULT -> fault_info. "effectiveness + observer" (config.disturbance_observer) is
# not offered: it fixes a stale estimate in isolation but destabilised the full stack at
# touchdown in stage2-waypoints.
_FAULT_INFO = ("none", "effectiveness", "disturbance")


def nmpc_config(params: ParamStore, articulation: str | None = None) -> NmpcConfig:
    g = params.get
    if articulation is None:
        articulation = "full" if int(g("M4_ARTICULATION")) == 1 else "sagittal"
    profile = "agile" if int(g("M4_CONFIG")) == 1 else "fault_tolerant"
    cfg = make(profile, articulation, N=int(g("M4_NMPC_N")), dt_s=float(g("M4_NMPC_DT")),
                fault_info=_FAULT_INFO[int(g("M4_NMPC_FAULT"))],
                weights_scale=float(g("M4_NMPC_W_SCALE")),
                max_qp_iter=int(g("M4_NMPC_QP_ITER")), deadline_us=int(g("M4_NMPC_DL_US")),
                rom_drag=bool(g("M4_NMPC_DRAG")))
    if profile == "fault_tolerant":  # the agile turns bank further on purpose
        tilt = math.radians(float(g("M4_NMPC_TILT_MAX")))
        cfg = cfg.with_(limits=replace(cfg.limits, tilt_max_rad=min(tilt, cfg.limits.tilt_max_rad)),
                        rate_max_rad_s=math.radians(float(g("M4_NMPC_RATE_MAX"))))
    w = cfg.weights
    kp, ka, ky = float(g("M4_NMPC_W_POS")), float(g("M4_NMPC_W_ATT")), float(g("M4_NMPC_W_YAW"))
    w = replace(w, pos_xy=w.pos_xy * kp, pos_z=w.pos_z * kp, vel_xy=w.vel_xy * kp, vel_z=w.vel_z * kp,
                roll_pitch=w.roll_pitch * ka, rate_roll_pitch=w.rate_roll_pitch * ka,
                yaw=w.yaw * ky, rate_yaw=w.rate_yaw * ky)
    return cfg.with_(weights=w)
