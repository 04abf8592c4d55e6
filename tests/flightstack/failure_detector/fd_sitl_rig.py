"""Closed-loop rig for the mixer / FDI tests: real pybullet plant, real sensors, the real
lockstep runner, our mixer and failure detector, and - until the NMPC flies - a small
PX4-style hover controller that publishes NmpcPlan (position PD -> tilt + collective,
attitude P -> a constant predicted body-rate trajectory; equal planned thrusts, so every
torque comes from the mixer's rate loop and allocator)."""
from __future__ import annotations

import math

import numpy as np

from flightstack import mav_enums as mav
from flightstack.bus import Bus
from flightstack.lib.commander.commander import Commander, CommanderInputs
from flightstack.modules.commander.config import commander_config
from flightstack.lib.geo import LocalProjection
from flightstack.lib.rotation import quat_to_dcm, quat_to_euler
from flightstack.model.m4 import NOMINAL, M4Model
from flightstack.modules.failure_detector.module import FailureDetectorModule
from flightstack.modules.mixer.module import MixerModule
from flightstack.params import ParamStore
from flightstack.scheduler import Scheduler
from flightstack.topics import (ArmingState, FailureDetectorStatus, GroundTruth, NavState, NmpcPlan,
                                StatusText, VehicleCommand, VehicleState, VehicleStatus)


class HoverController:
    """Holds p_ref / yaw_ref; or, with attitude_fn(t) -> (roll, pitch, yaw) references, flies
    that attitude while holding altitude (aggressive-manoeuvre tests). joint_fn(t) ->
    (phi_acc, psi_acc) scripts the legs."""

    name = "hover_ctrl"
    rate_hz = 50.0

    def __init__(self, bus: Bus, model: M4Model, p_ref=(0.0, 0.0, -5.0), yaw_ref=0.0,
                 attitude_fn=None, joint_fn=None):
        self.bus, self.model = bus, model
        self.p_ref = np.asarray(p_ref, dtype=float)
        self.yaw_ref = yaw_ref
        self.attitude_fn = attitude_fn
        self.joint_fn = joint_fn
        self.kp_pos, self.kd_pos = 1.5, 2.5
        self.k_att = np.array([6.0, 6.0, 3.0])

    def update(self, now_us: int) -> None:
        st = self.bus.latest(VehicleState)
        if st is None:
            return
        md = self.model
        t = now_us * 1e-6
        roll, pitch, yaw = quat_to_euler(st.q_NB)
        a_des = self.kp_pos * (self.p_ref - st.p_N) - self.kd_pos * st.v_N
        a_des[0:2] = np.clip(a_des[0:2], -3, 3)
        f_des = md.mass_kg * (a_des - np.array([0, 0, md.g]))  # force needed, NED
        if self.attitude_fn is None:
            # Tilt toward the needed force (yaw-aligned), collective along body -z.
            cy, sy = math.cos(yaw), math.sin(yaw)
            fx, fy = cy * f_des[0] + sy * f_des[1], -sy * f_des[0] + cy * f_des[1]
            fz = -f_des[2]
            pitch_ref = math.atan2(-fx, fz)
            roll_ref = math.atan2(fy * math.cos(pitch_ref), fz)
            roll_ref, pitch_ref = np.clip([roll_ref, pitch_ref], -0.5, 0.5)
            yaw_ref = self.yaw_ref
            collective = float(-f_des @ quat_to_dcm(st.q_NB)[:, 2])
        else:
            roll_ref, pitch_ref, yaw_ref = self.attitude_fn(t)
            collective = float(-f_des[2]) / max(0.3, math.cos(roll) * math.cos(pitch))
        yaw_err = math.atan2(math.sin(yaw_ref - yaw), math.cos(yaw_ref - yaw))
        # Euler-rate P mapped to body rates.
        de = self.k_att * np.array([roll_ref - roll, pitch_ref - pitch, yaw_err])
        w_ref = np.array([de[0] - math.sin(pitch) * de[2],
                          math.cos(roll) * de[1] + math.sin(roll) * math.cos(pitch) * de[2],
                          -math.sin(roll) * de[1] + math.cos(roll) * math.cos(pitch) * de[2]])
        T = np.full(4, min(max(collective, 0.0), 4 * md.limits.thrust_max_N) / 4)
        pa, sa = (np.zeros(4), np.zeros(4)) if self.joint_fn is None else self.joint_fn(t)
        t_us = np.array([now_us, now_us + 1_000_000])
        self.bus.publish(NmpcPlan(now_us, now_us, T, np.asarray(pa, float), np.asarray(sa, float), 1.0,
                                  t_us, np.vstack([w_ref, w_ref])))


class Rig:
    def __init__(self, seed: int = 0, params: dict | None = None, model: M4Model = NOMINAL,
                 p0=(0.0, 0.0, -5.0), noise_scale: float = 1.0, fd_model: M4Model | None = None, **ctrl):
        """fd_model: the failure detector's own model, when it should differ from the plant's.
        Faults go in as MAV_CMD_INJECT_FAILURE through a real commander core, so they are
        gated by SYS_FAILURE_EN (on by default here) like on the vehicle."""
        from sitl.lockstep import LockstepRunner
        from sitl.plant import Plant
        from sitl.sensors import SensorConfig, SensorSuite

        self.bus = bus = Bus()
        self.params = ParamStore.default()
        # The plant here has no aerodynamics (a test may add them): no drag to predict.
        self.params.set_many({"SYS_FAILURE_EN": 1, "M4_FD_DRAG_EN": 0, **(params or {})})
        self.model = model
        rng = np.random.default_rng(seed)
        self.plant = Plant(model, "full", 0.001)
        self.plant.reset(p_N=p0, on_ground=False, T_N=[model.hover_thrust_N] * 4)
        self.sensors = SensorSuite(SensorConfig(scale=noise_scale), rng, LocalProjection())
        self.scheduler = Scheduler()
        self.ctrl = self.scheduler.add(HoverController(bus, model, p_ref=p0, **ctrl))
        self.fd = self.scheduler.add(FailureDetectorModule(bus, self.params, fd_model or model))
        self.mixer = self.scheduler.add(MixerModule(bus, self.params, model))
        bus.publish(VehicleStatus(0, NavState.AUTO_LOITER, ArmingState.ARMED))
        # The commander only decodes INJECT_FAILURE here: the rig flies without arming.
        self.commander = Commander(commander_config(self.params), weight_N=model.weight_N)
        self.runner = LockstepRunner(self.plant, self.sensors, None, bus, self.scheduler, truth_state=True)
        self._fd_sub = bus.subscribe(FailureDetectorStatus, maxlen=100_000)
        self._text_sub = bus.subscribe(StatusText, maxlen=1000)
        self._truth_sub = bus.subscribe(GroundTruth, maxlen=100_000)
        self.fd_log: list[FailureDetectorStatus] = []
        self.texts: list[StatusText] = []
        self.truth_log: list[GroundTruth] = []

    def inject_slow(self, rotor: int, lost_fraction: float) -> int:
        """INJECT_FAILURE motor SLOW (rotor 1-based loses `lost_fraction` of its thrust) through
        the commander; the accepted FailureInjection goes on the bus for the SITL to apply.
        Returns the MAV_RESULT."""
        now = self.plant.time_us
        cmd = VehicleCommand(now, mav.INJECT_FAILURE, param1=mav.FAILURE_UNIT_SYSTEM_MOTOR,
                             param2=mav.FAILURE_TYPE_SLOW, param3=rotor, param5=lost_fraction)
        out = self.commander.step(now, CommanderInputs(commands=(cmd,)))
        for f in out.failures:
            self.bus.publish(f)
        return out.acks[0].result

    def set_effectiveness(self, eff) -> None:
        """Each rotor's thrust effectiveness (1 healthy, 0 lost), one INJECT_FAILURE per change."""
        for i, e in enumerate(eff):
            if e != self.runner.effectiveness[i]:
                result = self.inject_slow(i + 1, 1.0 - float(e))
                assert result == mav.RESULT_ACCEPTED, f"INJECT_FAILURE refused ({result})"

    def run(self, duration_s: float) -> None:
        self.runner.run(duration_s)
        self.fd_log += list(self._fd_sub.drain())
        self.texts += list(self._text_sub.drain())
        self.truth_log += [g for g in self._truth_sub.drain() if g.timestamp_us % 4000 == 0]

    def close(self) -> None:
        self.plant.close()

    # ---- queries ------------------------------------------------------------------------
    def fd_at(self, t_s: float) -> FailureDetectorStatus:
        t_us = int(round(t_s * 1e6))
        best = None
        for s in self.fd_log:
            if s.timestamp_us <= t_us:
                best = s
            else:
                break
        return best

    def first_flag_time(self, rotor: int, after_s: float = 0.0) -> float | None:
        for s in self.fd_log:
            if s.timestamp_us >= after_s * 1e6 and (s.motor_failure_mask >> rotor) & 1:
                return s.timestamp_us * 1e-6
        return None

    def any_flag(self, after_s: float = 0.0, before_s: float = math.inf) -> bool:
        return any(s.motor_failure_mask for s in self.fd_log if after_s * 1e6 <= s.timestamp_us < before_s * 1e6)
