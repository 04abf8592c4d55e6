"""Drive the pure Commander through scripted timelines (PX4 failsafe_test style)."""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from flightstack import mav_enums as mav
from flightstack.lib.commander.commander import Commander, CommanderInputs
from flightstack.model.m4 import NOMINAL
from flightstack.modules.commander.config import commander_config
from flightstack.params import ParamStore
from flightstack.topics import (ActuatorMotors, BatteryStatus, EstimatorStatus, FailureDetectorStatus,
                                GcsHeartbeat, MissionResult, NavigatorStatus, NavState,
                                VehicleCommand, VehicleState)

WEIGHT = NOMINAL.weight_N  # the model the commander module is built with
TICK_US = 20_000  # 50 Hz


class Timeline:
    def __init__(self, params: dict | None = None, mission_valid=True):
        store = ParamStore.default()
        for k, v in (params or {}).items():
            store.set(k, v)
        self.store = store
        self.c = Commander(commander_config(store), weight_N=WEIGHT)
        self.now_us = 0
        self.p = np.zeros(3)
        self.v = np.zeros(3)
        self.w = np.zeros(3)
        self.thrust = 0.0
        self.estimator = EstimatorStatus(0, converged=True, attitude_valid=True, velocity_valid=True,
                                         position_valid=True, height_valid=True, gps_fix=3)
        self.battery: float | None = 1.0
        self.fd = FailureDetectorStatus(0)
        self.nav = NavigatorStatus(0, mission_valid=mission_valid)
        self.mission_total = 5
        self.gcs = False
        self.hb_period_us = 1_000_000  # GCS heartbeat spacing in simulated time
        self._last_hb = None
        self.offboard_rate_hz = 0.0
        self._of_next_us = 0
        self.manual = None
        self.pending: list[VehicleCommand] = []
        self.outs = []
        self.texts: list[str] = []
        self.acks = []
        self.nav_commands = []
        self.failures = []
        self.out = None

    # ---- inputs -------------------------------------------------------------------------
    def flying(self, height=10.0):
        self.p = np.array([0.0, 0.0, -height])
        self.v = np.zeros(3)
        self.thrust = WEIGHT

    def on_ground(self):
        self.p = np.zeros(3)
        self.v = np.zeros(3)
        self.thrust = 0.05 * WEIGHT

    def send(self, command, confirmation=0, src=(255, 190), **params):
        self.pending.append(VehicleCommand(self.now_us, command, source_system=src[0], source_component=src[1],
                                           confirmation=confirmation, **params))

    def command(self, command, **params) -> int:
        n = len(self.acks)
        self.send(command, **params)
        self.step()
        acks = [a for a in self.acks[n:] if a.command == command]
        assert len(acks) == 1, acks
        return acks[0].result

    def arm(self, force=False) -> int:
        return self.command(mav.COMPONENT_ARM_DISARM, param1=1.0, param2=21196.0 if force else 0.0)

    def set_mode(self, main, sub=0) -> int:
        return self.command(mav.DO_SET_MODE, param1=1.0, param2=float(main), param3=float(sub))

    # ---- time ---------------------------------------------------------------------------
    def step(self):
        self.now_us += TICK_US
        t = self.now_us
        if self.gcs and (self._last_hb is None or t - self._last_hb >= self.hb_period_us):
            self._last_hb = t
        of = []
        if self.offboard_rate_hz > 0 and t >= self._of_next_us:
            from flightstack.topics import OffboardSetpoint
            of.append(OffboardSetpoint(t, p_N=np.array([0.0, 0.0, -10.0])))
            self._of_next_us = t + int(1e6 / self.offboard_rate_hz)
        inp = CommanderInputs(
            commands=tuple(self.pending),
            state=VehicleState(t, t, self.p.copy(), self.v.copy(), np.array([1.0, 0, 0, 0]), self.w.copy()),
            estimator=replace(self.estimator, timestamp_us=t),
            battery=BatteryStatus(t, 24.0, 5.0, self.battery) if self.battery is not None else None,
            failure_detector=replace(self.fd, timestamp_us=t),
            motors=ActuatorMotors(t, np.full(4, self.thrust / 4), np.full(4, 0.5)),
            navigator=replace(self.nav, timestamp_us=t, nav_state=int(self.c.nav_state)),
            mission_result=MissionResult(t, seq_total=self.mission_total),
            gcs_heartbeat=GcsHeartbeat(self._last_hb) if self._last_hb is not None else None,
            offboard_setpoints=tuple(of), manual_control=self.manual)
        self.pending = []
        out = self.c.step(t, inp)
        self.out = out
        self.texts += [x.text for x in out.texts]
        self.acks += out.acks
        self.nav_commands += out.nav_commands
        self.failures += out.failures
        return out

    def run(self, seconds: float):
        for _ in range(int(round(seconds * 1e6 / TICK_US))):
            self.step()
        return self.out

    @property
    def nav_state(self) -> NavState:
        return self.out.status.nav_state

    @property
    def action(self):
        return self.out.status.failsafe_action

    @property
    def armed(self) -> bool:
        return self.c.armed

    def takeoff_and_hover(self, height=10.0):
        """Armed in AUTO.LOITER, in the air (land detector says so) for a while."""
        self.on_ground()
        self.step()
        assert self.arm() == mav.RESULT_ACCEPTED, self.texts
        self.flying(height)
        self.v = np.array([0.0, 0.0, -1.0])
        self.run(0.2)
        self.v = np.zeros(3)
        self.run(5.0)  # past the COM_LKDOWN_TKO window
        assert not self.out.land.landed
