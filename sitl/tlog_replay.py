"""Replay a ground station's .tlog (e.g. MAVProxy's): the GCS's messages in it are fed,
at the same times relative to the first one, into a fresh SITL's MAVLink endpoint once the
vehicle is ready to arm, so its mission upload, mode changes and commands fly again.

What the vehicle did in the original (MISSION_ITEM_REACHED, mission COMPLETE) is read from
the same tlog and compared with the replay.
"""
from __future__ import annotations

import os

from flightstack.topics import ArmingState, MissionResult, VehicleStatus


def _gcs_messages(path: str, vehicle_sysid: int = 1):
    from mavlink.tlog import read_tlog
    gcs, vehicle_reached, vehicle_complete = [], set(), False
    for t_us, m in read_tlog(path):
        typ = m.get_type()
        if m.get_srcSystem() == vehicle_sysid:
            if typ == "MISSION_ITEM_REACHED":
                vehicle_reached.add(int(m.seq))
            elif typ == "MISSION_CURRENT" and getattr(m, "mission_state", 0) == 5:
                vehicle_complete = True
            continue
        if typ in ("BAD_DATA",) or typ.startswith("UNKNOWN"):
            continue
        gcs.append((t_us, m))
    return gcs, vehicle_reached, vehicle_complete


def replay_tlog(path: str, out_root: str = "runs", seed: int = 0, timeout_s: float = 300.0) -> dict:
    from mavlink.endpoint import MavlinkEndpoint
    from sitl.scenarios.recorder import FlightRecorder
    from sitl.scenarios.run_folder import new_run_dir, write_trace
    from sitl.sim import SimOptions, Simulation

    if not os.path.exists(path):
        raise ValueError(f"{path}: no such tlog")
    gcs, orig_reached, orig_complete = _gcs_messages(path)
    if not gcs:
        raise ValueError(f"{path}: holds no ground-station messages to replay")
    out_dir = new_run_dir(out_root, os.path.splitext(os.path.basename(path))[0] + "-replay")
    opts = SimOptions(seed=seed, journal_path=os.path.join(out_dir, "inputs.jsonl"))
    sim = Simulation(opts)
    rec = FlightRecorder()
    sim.bus.taps.append(rec)
    endpoint = MavlinkEndpoint(sim.bus, sim.params)  # not started: no sockets, replies dropped
    state = {"k": 0, "t0": None}
    tau0 = gcs[0][0]

    def edge(now_us: int) -> None:
        if state["t0"] is None:
            s = sim.bus.latest(VehicleStatus)
            if s is None or not s.prearm_ok:
                endpoint.poll(now_us)
                return
            state["t0"] = now_us
        while state["k"] < len(gcs) and gcs[state["k"]][0] - tau0 <= now_us - state["t0"]:
            endpoint.inject(gcs[state["k"]][1], now_us)
            state["k"] += 1
        endpoint.poll(now_us)

    sim.runner.edge = edge
    reached: set[int] = set()

    def done() -> bool:
        mr = sim.bus.latest(MissionResult)
        if mr is not None and mr.seq_reached >= 0:
            reached.add(mr.seq_reached)
        s = sim.bus.latest(VehicleStatus)
        complete = rec.mission_complete_t is not None
        all_sent = state["k"] >= len(gcs)
        return all_sent and complete and s is not None and s.arming_state == ArmingState.DISARMED
    span_s = (gcs[-1][0] - tau0) * 1e-6
    sim.run_until(done, timeout_s=span_s + timeout_s, check_every_s=0.05)
    sim.close()
    write_trace(out_dir, sim, rec)
    ok = (rec.mission_complete_t is not None) and (orig_reached <= reached or not orig_reached)
    return {"original": path, "replay": out_dir, "gcs_messages": len(gcs),
            "inputs_replayed": state["k"], "mission_complete": rec.mission_complete_t is not None,
            "original_mission_complete": orig_complete, "reached": sorted(reached),
            "original_reached": sorted(orig_reached), "ok": bool(ok)}
