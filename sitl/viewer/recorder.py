"""A bus tap that records the flight as a Rerun recording (`flight.rrd`) and, with
`live=True`, streams it to a Rerun viewer as it flies.

Like the ULog logger it only reads topics: ground truth for the pose, legs and delivered
thrust; the failure detector's estimate for the rotor colours; the NMPC plan for its
predicted horizon; the navigator's reference; the commander's mode. It samples at `rate_hz`
of simulated time (the NMPC's 100 Hz by default), buffers rows and sends them to Rerun as
columns every `flush_every_s` of simulated time: one call per entity per flush instead of
one per sample, which is what keeps the cost small (see `m4 bench view`).

Timeline: `sim_time`, simulated seconds since the simulation started.
"""
from __future__ import annotations

import math
import sys
import uuid

import numpy as np

from flightstack.lib.navigator.items import POSITIONAL, item_position_ned
from flightstack.lib.rotation import tilt_rad
from flightstack.model.m4 import M4Model
from flightstack.topics import (ActuatorMotors, FailureDetectorStatus, FailureInjection, GroundTruth,
                                HomePosition, Mission, NavState, NmpcPlan, ReferenceTrajectory,
                                StatusText, VehicleState, VehicleStatus)
from sitl.viewer import scene
from sitl.viewer.layout import TIMELINE, blueprint

APPLICATION_ID = "m4_flightstack"
TRAIL_SEGMENT_S = 2.0  # the flown path is drawn in pieces this long (each logged once)
_NAN3, _NAN4 = np.full(3, np.nan), np.full(4, np.nan)  # not yet published


def _columns(rr, t_s, archetype_columns, lengths=None):
    cols = archetype_columns if lengths is None else archetype_columns.partition(lengths)
    return dict(indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(t_s, dtype=float))], columns=cols)


class ViewRecorder:
    def __init__(self, model: M4Model, projection, rrd_path: str | None = None, live: bool = False,
                 rate_hz: float = 100.0, flush_every_s: float | None = None, name: str = "m4"):
        import rerun as rr

        if rrd_path is None and not live:
            raise ValueError("a view recorder needs a file (rrd_path) or a live viewer (live=True)")
        self.rr, self.model, self.projection = rr, model, projection
        self.rrd_path, self.live = rrd_path, live
        self.period_us = int(round(1e6 / rate_hz))
        self.flush_every_us = int(1e6 * (flush_every_s if flush_every_s is not None else (0.1 if live else 1.0)))
        self.rec = rr.RecordingStream(APPLICATION_ID, recording_id=uuid.uuid4(), send_properties=False)
        sinks = []
        if rrd_path is not None:
            sinks.append(rr.FileSink(rrd_path))
        if live:
            from sitl.viewer import ensure_viewer
            sinks.append(rr.GrpcSink(ensure_viewer()))
        self.rec.set_sinks(*sinks, default_blueprint=blueprint())
        self.rec.send_recording_name(name)
        self._log_static()
        self._next_us = 0
        self._last_t = 0.0
        self._last_flush_us = 0
        self._rows: list[tuple] = []
        self._horizons: list[tuple[float, np.ndarray]] = []
        self._refs: list[tuple[float, np.ndarray]] = []
        self._trail: list[np.ndarray] = []
        self._trail_t0: float | None = None
        self._trail_count = 0
        self._est = self._fdi = self._motors = self._plan = self._ref = self._home = None
        self._plan_sent = self._ref_sent = None
        self._mode = None
        self.samples = 0
        self.closed = False
        self.failed: str | None = None
        self._handlers = {
            GroundTruth: self._on_truth, VehicleState: self._keep("_est"),
            FailureDetectorStatus: self._keep("_fdi"), ActuatorMotors: self._keep("_motors"),
            NmpcPlan: self._keep("_plan"), ReferenceTrajectory: self._keep("_ref"),
            HomePosition: self._keep("_home"), VehicleStatus: self._on_status, Mission: self._on_mission,
            FailureInjection: self._on_failure, StatusText: self._on_statustext,
        }

    # ---- bus tap ------------------------------------------------------------------------
    def __call__(self, msg) -> None:
        h = self._handlers.get(type(msg))
        if h is not None and not self.failed:
            try:
                h(msg)
            except Exception as e:  # a recording must never bring the flight down
                self.failed = f"{type(e).__name__}: {e}"
                print(f"m4: 3-D view recording stopped: {self.failed}", file=sys.stderr)

    def _keep(self, attr: str):
        def keep(msg) -> None:
            setattr(self, attr, msg)
        return keep

    def _on_truth(self, gt: GroundTruth) -> None:
        if gt.timestamp_us < self._next_us:
            return
        self._next_us = gt.timestamp_us + self.period_us
        t = self._last_t = gt.timestamp_us * 1e-6
        est, fdi, mot = self._est, self._fdi, self._motors
        ref_p = _NAN3
        if self._ref is not None and len(self._ref.t_us):
            k = min(int(np.searchsorted(self._ref.t_us, gt.timestamp_us)), len(self._ref.t_us) - 1)
            ref_p = np.asarray(self._ref.p_N[k], dtype=float)
        self._rows.append((
            t, np.asarray(gt.p_N, dtype=float), np.asarray(gt.q_NB, dtype=float),
            np.asarray(gt.phi, dtype=float), np.asarray(gt.psi, dtype=float),
            np.asarray(gt.T, dtype=float), np.asarray(gt.effectiveness, dtype=float),
            np.asarray(fdi.effectiveness, dtype=float) if fdi is not None else np.ones(4),
            np.asarray(mot.T, dtype=float) if mot is not None else _NAN4,
            np.asarray(est.p_N, dtype=float) if est is not None else _NAN3,
            np.asarray(est.q_NB, dtype=float) if est is not None else None,
            ref_p, float(int(self._mode[0])) if self._mode else math.nan,
            self._plan.solve_time_us * 1e-3 if self._plan is not None else math.nan,
        ))
        if self._plan is not None and self._plan is not self._plan_sent and len(self._plan.p_N):
            self._plan_sent = self._plan
            self._horizons.append((t, np.asarray(self._plan.p_N, dtype=float)))
        if self._ref is not None and self._ref is not self._ref_sent and len(self._ref.t_us):
            self._ref_sent = self._ref
            self._refs.append((t, np.asarray(self._ref.p_N, dtype=float).reshape(-1, 3)))
        self.samples += 1
        if gt.timestamp_us - self._last_flush_us >= self.flush_every_us:
            self._last_flush_us = gt.timestamp_us
            self.flush()

    def _on_status(self, s: VehicleStatus) -> None:
        mode = (int(s.nav_state), int(s.arming_state))
        if mode != self._mode:
            self._mode = mode
            nav = NavState(mode[0]).name if mode[0] in NavState._value2member_map_ else str(mode[0])
            armed = "armed" if mode[1] == 2 else "disarmed"
            self._event(s.timestamp_us, f"mode {nav}, {armed}", "INFO")

    def _on_mission(self, m: Mission) -> None:
        if m.mission_type != 0:
            return
        pts = [item_position_ned(it, self.projection, self._home) for it in m.items if it.command in POSITIONAL]
        pts = np.array([p for p in pts if np.all(np.isfinite(p))]).reshape(-1, 3)
        self.rec.set_time(TIMELINE, duration=m.timestamp_us * 1e-6)
        rr = self.rr
        self.rec.log("world/mission", rr.LineStrips3D([pts], colors=[[120, 120, 255]], radii=0.008),
                     rr.Points3D(pts, colors=[[120, 120, 255]], radii=0.06))

    def _on_failure(self, f: FailureInjection) -> None:
        lost = 1.0 if f.failure_type == 1 else f.fraction
        what = "restored" if f.failure_type == 0 else f"loses {100 * lost:.0f} %"
        self._event(f.timestamp_us, f"injected: motor {f.instance or 'all'} {what}", "WARN")

    def _on_statustext(self, s: StatusText) -> None:
        self._event(s.timestamp_us, s.text, "ERROR" if s.severity <= 3 else "WARN" if s.severity == 4 else "INFO")

    def _event(self, t_us: int, text: str, level: str) -> None:
        self.rec.set_time(TIMELINE, duration=t_us * 1e-6)
        self.rec.log("events", self.rr.TextLog(text, level=level))

    # ---- output -------------------------------------------------------------------------
    def _log_static(self) -> None:
        rr, m = self.rr, self.model
        self.rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_DOWN, static=True)  # NED
        self.rec.log("world/m4/body", rr.Boxes3D(half_sizes=[np.asarray(m.body_size_m) / 2],
                                                  colors=[[90, 90, 100]], fill_mode="solid"), static=True)
        self.rec.log("world/m4/rotors", rr.Cylinders3D(lengths=[m.rotor_thickness_m] * 4,
                                                       radii=[m.rotor_radius_m] * 4), static=True)
        for ent, names in (("thrust_N/commanded", "commanded"), ("thrust_N/delivered", "delivered"),
                           ("effectiveness/true", "true"), ("effectiveness/estimated", "estimated")):
            self.rec.log(f"signals/{ent}", rr.SeriesLines(names=[f"{names} {i + 1}" for i in range(4)]),
                         static=True)

    def flush(self) -> None:
        """Send everything buffered since the last flush as columns."""
        rr, rec = self.rr, self.rec
        rows, self._rows = self._rows, []
        if rows:
            (t, p, q, phi, psi, T, eff, eff_est, T_cmd, p_est, q_est, ref_p, mode, solve_ms) = zip(*rows)
            n = len(t)
            p, q, T, eff_est = np.array(p), np.array(q), np.array(T), np.array(eff_est)
            r_B, n_B = scene.rotors_B(self.model, np.array(phi), np.array(psi))
            x4 = [4] * n
            rec.send_columns("world/m4", **_columns(rr, t, rr.Transform3D.columns(
                translation=p, quaternion=q[:, [1, 2, 3, 0]])))  # Rerun wants x, y, z, w
            rec.send_columns("world/m4/legs", **_columns(rr, t, rr.LineStrips3D.columns(
                strips=scene.leg_strips(self.model, r_B).reshape(-1, 2, 3)), x4))
            colors = scene.effectiveness_colors(eff_est).reshape(-1, 3)
            rec.send_columns("world/m4/rotors", **_columns(rr, t, rr.Cylinders3D.columns(
                centers=r_B.reshape(-1, 3), quaternions=scene.disc_quaternions_xyzw(n_B).reshape(-1, 4),
                colors=colors), x4))
            rec.send_columns("world/m4/thrust", **_columns(rr, t, rr.Arrows3D.columns(
                origins=r_B.reshape(-1, 3), vectors=scene.thrust_vectors(n_B, T).reshape(-1, 3),
                colors=colors), x4))
            tilt = np.degrees([tilt_rad(qi) for qi in q])
            tilt_est = np.degrees([tilt_rad(qi) if qi is not None else math.nan for qi in q_est])
            for ent, vals in (("altitude_m/true", -p[:, 2]), ("altitude_m/estimated", -np.array(p_est)[:, 2]),
                              ("altitude_m/reference", -np.array(ref_p)[:, 2]), ("tilt_deg/true", tilt),
                              ("tilt_deg/estimated", np.array(tilt_est)), ("thrust_N/commanded", np.array(T_cmd)),
                              ("thrust_N/delivered", T), ("effectiveness/true", np.array(eff)),
                              ("effectiveness/estimated", eff_est), ("mode/nav_state", np.array(mode)),
                              ("nmpc/solve_ms", np.array(solve_ms))):
                rec.send_columns(f"signals/{ent}", **_columns(rr, t, rr.Scalars.columns(scalars=vals)))
            self._trail.extend(p)
            self._trail_t0 = t[0] if self._trail_t0 is None else self._trail_t0
            if t[-1] - self._trail_t0 >= TRAIL_SEGMENT_S:
                self._log_trail(t[-1])
        for ent, items, color, width in (("world/nmpc_horizon", self._horizons, [255, 140, 0], 0.03),
                                         ("world/reference", self._refs, [0, 170, 255], 0.012)):
            if items:
                ts, strips = zip(*items)
                same = all(x.shape == strips[0].shape for x in strips)  # one array: Rerun's fast path
                rec.send_columns(ent, **_columns(rr, ts, rr.LineStrips3D.columns(
                    strips=np.stack(strips) if same else list(strips), colors=[color] * len(strips),
                    radii=[width] * len(strips))))
                items.clear()

    def _log_trail(self, t_s: float) -> None:
        pts = np.array(self._trail)
        self.rec.set_time(TIMELINE, duration=t_s)
        self.rec.log(f"world/trail/{self._trail_count:05d}", self.rr.LineStrips3D(
            [pts], colors=[[220, 220, 220]], radii=0.015))
        self._trail_count += 1
        self._trail, self._trail_t0 = [pts[-1]], t_s  # keep the joint so pieces connect

    def close(self) -> None:
        """Flush, finish the file (footer) and disconnect; safe to call twice."""
        if self.closed:
            return
        self.closed = True
        try:
            if not self.failed:
                self.flush()
                if len(self._trail) > 1:
                    self._log_trail(self._last_t)
            self.rec.flush()
            self.rec.disconnect()
        except Exception as e:  # as above: the run's other outputs still get written
            self.failed = f"{type(e).__name__}: {e}"
            print(f"m4: 3-D view recording not finished: {self.failed}", file=sys.stderr)
