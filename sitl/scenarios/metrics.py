"""Scenario metrics from recorded ground truth, and pass/fail against the criteria.

All errors are measured on ground truth (what the robot really did), whatever state the
controllers flew on. Times in the output are scenario times (t = 0 at take-off complete).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flightstack.lib.rotation import wrap_pi
from sitl.scenarios.recorder import FlightRecorder
from sitl.scenarios.schema import Scenario

# GroundTruth row layout in FlightRecorder.truth
P, V, EUL, W = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)
PHI, PSI, THR, EFF, CONTACT = slice(12, 16), slice(16, 20), slice(20, 24), slice(24, 28), 28

G = 9.81


@dataclass(frozen=True)
class ResolvedFault:
    t_s: float  # scenario time
    rotor: int
    lost_fraction: float


def point_to_polyline(p: np.ndarray, poly: np.ndarray) -> float:
    """Distance from p to a polyline (rows = vertices)."""
    if len(poly) == 1:
        return float(np.linalg.norm(p - poly[0]))
    best = math.inf
    for a, b in zip(poly[:-1], poly[1:]):
        ab = b - a
        L2 = float(ab @ ab)
        s = 0.0 if L2 < 1e-12 else min(1.0, max(0.0, float((p - a) @ ab) / L2))
        best = min(best, float(np.linalg.norm(p - (a + s * ab))))
    return best


def thrust_to_weight(model) -> float:
    from flightstack.model.m4 import N_ROTORS
    return N_ROTORS * model.limits.thrust_max_N / model.weight_N


def turn_floor_m(v_min: float, angle_deg: float, thrust_to_weight: float) -> float:
    """Smallest peak cross-track error a vehicle can have rounding a corner at speed v_min."""
    a_lat = G * math.sqrt(max(thrust_to_weight ** 2 - 1, 1e-9))
    return v_min ** 2 / a_lat * (1 / math.cos(math.radians(angle_deg) / 2) - 1)


def _stats(x) -> dict:
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return {"median": None, "p99": None}
    return {"median": float(np.median(x)), "p99": float(np.percentile(x, 99))}


def compute(rec: FlightRecorder, scn: Scenario, t0_s: float, faults: list[ResolvedFault],
            path_N: np.ndarray, goal_N: np.ndarray | None, waypoints_N: np.ndarray,
            thrust_to_weight: float, corner_N: np.ndarray | None = None) -> dict:
    t_abs, X = rec.truth.arrays()
    m: dict = {"scenario": scn.name, "seed": scn.seed, "articulation": scn.articulation,
               "config": scn.config}
    if X.size == 0:
        m["crashed"] = True
        m["error"] = "no ground truth recorded"
        return m
    t = t_abs - t0_s
    flying = t >= 0
    tilt = np.degrees(np.maximum(np.abs(X[:, EUL][:, 0]), np.abs(X[:, EUL][:, 1])))
    yaw_rate = np.degrees(np.abs(X[:, W][:, 2]))
    pos = X[:, P]
    speed = np.linalg.norm(X[:, V], axis=1)

    # Crash: upside down, or hitting the ground fast, at any time after take-off.
    hard_contact = (X[:, CONTACT] > 0.5) & (speed > 2.5)
    m["crashed"] = bool(np.any(tilt[flying] > 89.0) or np.any(hard_contact[flying]))
    m["max_tilt_deg"] = float(tilt[flying].max()) if flying.any() else 0.0
    m["peak_yaw_rate_dps"] = float(yaw_rate[flying].max()) if flying.any() else 0.0

    # Reference-path tracking (hover: the hold point).
    ct = np.array([point_to_polyline(p, path_N) for p in pos[flying]]) if flying.any() else np.zeros(0)
    m["cross_track_rms_m"] = float(np.sqrt(np.mean(ct ** 2))) if ct.size else None
    m["cross_track_peak_m"] = float(ct.max()) if ct.size else None

    # Faults: per step, max tilt until the next step, and recovery time.
    fm = []
    for i, f in enumerate(faults):
        t_end = faults[i + 1].t_s if i + 1 < len(faults) else t[-1]
        win = (t >= f.t_s) & (t <= t_end)
        e = {"t_s": f.t_s, "rotor": f.rotor, "lost_fraction": f.lost_fraction}
        if win.any():
            e["max_roll_deg"] = float(np.degrees(np.abs(X[win, 6])).max())
            e["max_pitch_deg"] = float(np.degrees(np.abs(X[win, 7])).max())
            ok = (tilt[win] < 5.0) & (ct[win[flying]] < 0.5 if ct.size else True)
            # recovered = first time after which it stays ok until the window ends
            bad = np.where(~ok)[0]
            if bad.size == 0:
                e["recovery_time_s"] = 0.0
            elif bad[-1] + 1 < ok.size:
                e["recovery_time_s"] = float(t[win][bad[-1] + 1] - f.t_s)
            else:
                e["recovery_time_s"] = None
        e.update(_detection(rec, t0_s, f))
        fm.append(e)
    m["faults"] = fm
    m["false_alarms"] = _false_alarms(rec, t0_s)
    after = t >= (faults[0].t_s if faults else 0.0)
    # Flight attitude after the fault (the criterion), and separately what touching down
    # does: a robot landing while spinning rolls on its wheels at contact.
    in_air = X[:, CONTACT] < 0.5
    m["max_tilt_after_fault_deg"] = float(tilt[after & in_air].max()) if (after & in_air).any() else None
    rate = np.degrees(np.linalg.norm(X[:, W], axis=1))
    m["max_body_rate_dps"] = float(rate[flying & in_air].max()) if (flying & in_air).any() else None
    m["max_body_rate_after_fault_dps"] = float(rate[after & in_air].max()) if (after & in_air).any() else None
    m["max_tilt_at_touchdown_deg"] = float(tilt[after & ~in_air].max()) if (after & ~in_air).any() else None
    complete = next((f for f in reversed(faults) if f.lost_fraction >= 0.999), None)  # the last one
    if complete is not None:
        m["yaw_rate_5s_after_complete_dps"] = _at(t, yaw_rate, complete.t_s + 5.0)
        # first time after which |yaw rate| stays under the criterion threshold
        thr = scn.criteria.yaw_rate_recover_dps or 10.0
        sel = (t >= complete.t_s) & (X[:, CONTACT] < 0.5)  # in the air: wheels turn it on the ground
        bad = np.where(yaw_rate[sel] >= thr)[0]
        tt = t[sel]
        if bad.size == 0:
            m["yaw_rate_recovery_s"] = 0.0
        elif bad[-1] + 1 < tt.size:
            m["yaw_rate_recovery_s"] = float(tt[bad[-1] + 1] - complete.t_s)
        else:
            m["yaw_rate_recovery_s"] = None
        post = t >= complete.t_s
        m["alt_loss_after_complete_m"] = float(max(0.0, (pos[post, 2] - pos[np.argmin(np.abs(t - complete.t_s)), 2]).max()))
    airborne_after = after & (X[:, CONTACT] < 0.5)
    if faults and airborne_after.any():
        # Against the navigator's reference altitude at the same time (it descends to land;
        # once down, the landing reference presses below ground, so only airborne counts).
        tr, R = rec.ref.arrays()
        if R.size:
            z_ref = np.interp(t_abs[airborne_after], tr, R[:, 2])
        else:
            z_ref = np.full(int(airborne_after.sum()), path_N[0][2])
        m["max_alt_err_after_fault_m"] = float(np.abs(pos[airborne_after, 2] - z_ref).max())

    # Waypoints: closest approach to each.
    if len(waypoints_N):
        m["waypoint_errors_m"] = [float(np.linalg.norm(pos[flying] - w, axis=1).min()) for w in waypoints_N]
    if goal_N is not None:
        final = pos[-1]
        m["final_pos_err_m"] = float(np.linalg.norm(final[:2] - goal_N[:2]))
        m["landed"] = bool(X[-1, CONTACT] > 0.5 and speed[-1] < 0.3)
    if scn.kind == "hover":
        hold = path_N[0]
        after_pos = pos[after] if faults else pos[flying]
        m["max_pos_err_m"] = float(np.linalg.norm(after_pos - hold, axis=1).max()) if after_pos.size else None
        m["max_hpos_err_m"] = float(np.linalg.norm(after_pos[:, :2] - hold[:2], axis=1).max()) \
            if after_pos.size else None
        # Where it ended (a failure action may land it), against the hold point.
        m["final_pos_err_m"] = float(np.linalg.norm(pos[-1, :2] - hold[:2]))
        m["landed"] = bool(X[-1, CONTACT] > 0.5 and speed[-1] < 0.3)
    # Touchdown: the fastest speed in the 0.1 s before the first ground contact after take-off.
    contact = flying & (X[:, CONTACT] > 0.5)
    if contact.any():
        k = int(np.argmax(contact))
        win = flying & (t >= t[k] - 0.1) & (t <= t[k])
        m["touchdown_speed_m_s"] = float(speed[win].max())

    # Turns: speed through the corner, cross-track peak vs the kinematic floor.
    if scn.kind == "turn" and corner_N is not None:
        d_corner = np.linalg.norm(pos[:, :2] - corner_N[:2], axis=1)
        near = flying & (d_corner < 25.0)
        if near.any():
            m["turn_min_speed_m_s"] = float(speed[near].min())
            m["turn_mean_speed_m_s"] = float(speed[near].mean())
            m["turn_peak_cross_track_m"] = float(ct[near[flying]].max())
            m["turn_floor_m"] = turn_floor_m(m["turn_min_speed_m_s"], scn.turn.angle_deg, thrust_to_weight)
            # Heading held: against the navigator's yaw reference (the thesis keeps the
            # robot pointing one way through the turn); where it leaves yaw free, the
            # heading at take-off complete.
            tr, R = rec.ref.arrays()
            yaw_hold = float(X[np.argmax(flying), 8])
            if R.size:
                k = np.searchsorted(tr, t_abs[near]).clip(0, len(tr) - 1)
                yaw_ref = np.where(np.isfinite(R[k, 6]), R[k, 6], yaw_hold)
            else:
                yaw_ref = np.full(int(near.sum()), yaw_hold)
            m["turn_max_yaw_err_deg"] = float(np.degrees(np.abs(
                [wrap_pi(a - b) for a, b in zip(X[near, 8], yaw_ref)])).max())
            # Entry speed: where the vehicle comes within 25 m of the corner.
            m["turn_entry_speed_m_s"] = float(speed[np.argmax(near)])
            # The floor is a distance from the corner vertex: report that beside it.
            m["turn_corner_miss_m"] = float(d_corner[near].min())

    # Estimator errors (estimate vs truth at the estimate's samples).
    te, E = rec.est.arrays()
    if E.size and len(t_abs) > 1:
        idx = np.searchsorted(t_abs, te).clip(0, len(t_abs) - 1)
        perr = np.linalg.norm(E[:, 0:3] - pos[idx], axis=1)
        verr = np.linalg.norm(E[:, 3:6] - X[idx, V], axis=1)
        aerr = np.degrees(np.abs(np.vstack([[wrap_pi(a) for a in (E[:, 6 + k] - X[idx, 6 + k])] for k in range(3)]))).T
        m["estimator"] = {"pos_rms_m": float(np.sqrt(np.mean(perr ** 2))),
                          "vel_rms_m_s": float(np.sqrt(np.mean(verr ** 2))),
                          "att_rms_deg": float(np.sqrt(np.mean(aerr[:, :2] ** 2))),
                          "att_max_deg": float(aerr[:, :2].max()),
                          "yaw_max_deg": float(aerr[:, 2].max())}
    s = _stats(np.asarray(rec.solve_us) / 1000.0)
    m["nmpc_solve_ms"] = {**s, "n": len(rec.solve_us),
                          "failed": int(sum(1 for x in rec.nmpc_status if x >= 2))}
    m["mission_complete"] = rec.mission_complete_t is not None
    m["passed"], m["failures"] = judge(m, scn)
    return m


def _detection(rec: FlightRecorder, t0_s: float, f: ResolvedFault) -> dict:
    """How the stack learnt this fault: `detection_s` from the moment the plant lost the
    thrust (the command's own delay through the commander is not the detector's) until the
    rotor is flagged with an estimate within 0.15 of the new effectiveness (None: never), and
    the estimate's error 1 s after that moment."""
    t_abs, F = rec.fdi.arrays()
    out = {"detection_s": None, "estimate_err_1s": None}
    i = f.rotor - 1
    truth = 1.0 - f.lost_fraction
    onset = next((tc - t0_s for tc, eff in rec.eff_changes
                  if tc - t0_s >= f.t_s - 1e-9 and abs(eff[i] - truth) < 1e-6), None)
    if F.size == 0 or onset is None:
        return out
    out["onset_s"] = onset
    t = t_abs - t0_s
    known = (t >= onset) & ((F[:, 4].astype(int) >> i) & 1 == 1) & (F[:, i] <= truth + 0.15)
    if known.any():
        out["detection_s"] = float(t[np.argmax(known)] - onset)
    k = np.searchsorted(t, onset + 1.0, side="right") - 1
    if k >= 0:  # the estimate in force 1 s after the fault
        out["estimate_err_1s"] = float(abs(F[k, i] - truth))
    return out


def _false_alarms(rec: FlightRecorder, t0_s: float) -> list[dict]:
    """Every time (scenario time) a rotor was flagged failed while the plant still had all of it."""
    t_abs, F = rec.fdi.arrays()
    out = []
    prev = 0
    for t, row in zip(t_abs, F):
        mask = int(row[4])
        for i in range(4):
            if (mask >> i) & 1 and not (prev >> i) & 1:
                eff = next((e for tc, e in reversed(rec.eff_changes) if tc <= t), None)
                if eff is None or eff[i] >= 1.0:
                    out.append({"t_s": float(t - t0_s), "rotor": i + 1})
        prev = mask
    return out


def _at(t, y, when):
    if when > t[-1]:
        return None
    return float(y[int(np.argmin(np.abs(t - when)))])


def judge(m: dict, scn: Scenario) -> tuple[bool | None, list[str]]:
    """(passed, failures). Each criterion applies only where it means something (the yaw
    recovery after a complete loss needs a complete loss); `m["checked"]` names those that
    applied, `m["not_applicable"]` those that did not. Nothing applied: passed is None."""
    c = scn.criteria
    fails: list[str] = []
    checked: list[str] = []
    skipped: list[str] = []

    def check(ok, text, name):
        checked.append(name)
        if not ok:
            fails.append(text)

    def le(key, limit, label, name):
        v = m.get(key)
        check(v is not None and v <= limit, f"{label} {v if v is None else round(v, 3)} > {limit}", name)

    complete_loss = any(f.get("lost_fraction", 0.0) >= 0.999 for f in m.get("faults", []))
    if c.no_crash:
        check(not m.get("crashed", True), "crashed", "no_crash")
    if c.no_false_alarm and "false_alarms" in m:
        fa = m["false_alarms"]
        check(not fa, f"false alarm: rotor {fa[0]['rotor']} flagged at {fa[0]['t_s']:.2f} s with the rotor intact"
              if fa else "", "no_false_alarm")
    if c.max_tilt_after_fault_deg is not None:
        le("max_tilt_after_fault_deg" if scn.faults else "max_tilt_deg", c.max_tilt_after_fault_deg, "roll/pitch deg",
           "max_tilt_after_fault_deg")
    if c.max_body_rate_dps is not None:
        le("max_body_rate_after_fault_dps" if scn.faults else "max_body_rate_dps", c.max_body_rate_dps,
           "body rate deg/s", "max_body_rate_dps")
    if c.max_pos_err_m is not None:
        le("max_pos_err_m", c.max_pos_err_m, "position error m", "max_pos_err_m")
    if c.max_hpos_err_m is not None:
        le("max_hpos_err_m", c.max_hpos_err_m, "horizontal position error m", "max_hpos_err_m")
    if c.max_touchdown_speed_m_s is not None:
        le("touchdown_speed_m_s", c.max_touchdown_speed_m_s, "touchdown speed m/s", "max_touchdown_speed_m_s")
    if c.max_alt_err_m is not None:
        le("max_alt_err_after_fault_m", c.max_alt_err_m, "altitude error m", "max_alt_err_m")
    if c.yaw_rate_recover_within_s is not None:
        if complete_loss:
            v = m.get("yaw_rate_recovery_s")
            check(v is not None and v <= c.yaw_rate_recover_within_s,
                  f"yaw rate not under {c.yaw_rate_recover_dps} deg/s within {c.yaw_rate_recover_within_s} s "
                  f"of the complete loss (took {v})", "yaw_rate_recover_within_s")
        else:
            skipped.append("yaw_rate_recover_within_s")  # no complete loss to recover from
    if c.waypoint_tol_m is not None:
        errs = m.get("waypoint_errors_m") or [math.inf]
        check(max(errs) <= c.waypoint_tol_m, f"waypoint miss {max(errs):.3f} m > {c.waypoint_tol_m}", "waypoint_tol_m")
    if c.land_tol_m is not None:
        le("final_pos_err_m", c.land_tol_m, "landing error m", "land_tol_m")
        check(bool(m.get("landed")), "did not land", "land_tol_m")
    if c.max_cross_track_m is not None:
        le("turn_peak_cross_track_m", c.max_cross_track_m, "turn peak cross-track m", "max_cross_track_m")
    if c.min_speed_in_turn_m_s is not None:
        v = m.get("turn_min_speed_m_s")
        check(v is not None and v >= c.min_speed_in_turn_m_s, f"turn min speed {v} < {c.min_speed_in_turn_m_s}",
              "min_speed_in_turn_m_s")
    if c.max_yaw_err_deg is not None:
        le("turn_max_yaw_err_deg", c.max_yaw_err_deg, "yaw error deg", "max_yaw_err_deg")
    m["checked"] = sorted(set(checked))
    m["not_applicable"] = skipped
    if not checked:
        return None, []
    return not fails, fails
