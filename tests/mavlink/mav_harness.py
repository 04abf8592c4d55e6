"""Shared by tests/mavlink: an in-process harness: a real Bus + ParamStore.default() + MavlinkEndpoint on free UDP ports,
polled in simulated time, with the test acting as the rest of the stack (a scripted
commander that acks every command, and a source of telemetry topics)."""
from __future__ import annotations

import math
import socket
import threading
import time

import numpy as np

from flightstack.bus import Bus
from flightstack.params import ParamStore
from flightstack.topics import (ArmingState, HomePosition, MissionItem, NavState, SensorBaro, SensorGps, SensorImu,
                                SensorMag, VehicleCommand, VehicleCommandAck, VehicleState, VehicleStatus)
from mavlink.endpoint import MavlinkEndpoint
from mavlink.gcs import GcsClient
from mavlink.link import LinkConfig

ACCEPTED, DENIED, UNSUPPORTED = 0, 2, 3
# (main, sub) -> nav_state, for the scripted commander's DO_SET_MODE
MODE_TO_NAV = {(3, 0): NavState.POSCTL, (4, 2): NavState.AUTO_TAKEOFF, (4, 3): NavState.AUTO_LOITER,
               (4, 4): NavState.AUTO_MISSION, (4, 5): NavState.AUTO_RTL, (4, 6): NavState.AUTO_LAND,
               (6, 0): NavState.OFFBOARD, (1, 0): NavState.MANUAL}


def free_udp_ports(n: int) -> list[int]:
    socks, ports = [], []
    for _ in range(n):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        socks.append(s)
        ports.append(s.getsockname()[1])
    for s in socks:
        s.close()
    return ports


class ScriptedStack:
    """Stands in for commander + sensors: answers every VehicleCommand with one ack."""

    def __init__(self, bus: Bus, params: ParamStore, refuse_arm: str | None = None):
        self.bus, self.params = bus, params
        self.sub = bus.subscribe(VehicleCommand, maxlen=10000)
        self.commands: list[VehicleCommand] = []
        self.status = VehicleStatus(timestamp_us=0, nav_state=NavState.AUTO_LOITER, prearm_ok=True)
        self.refuse_arm = refuse_arm
        self.telemetry = True
        self.q = np.array([1.0, 0.0, 0.0, 0.0])

    def step(self, now_us: int) -> None:
        for c in self.sub.drain():
            self.commands.append(c)
            self.bus.publish(VehicleCommandAck(timestamp_us=now_us, command=c.command, result=self._result(c, now_us),
                                               target_system=c.source_system, target_component=c.source_component))
        self.status = VehicleStatus(**{**self.status.__dict__, "timestamp_us": now_us})
        self.bus.publish(self.status)
        if self.telemetry:
            self.bus.publish(VehicleState(now_us, now_us, np.array([1.0, 2.0, -3.0]), np.array([0.5, 0.0, -0.2]),
                                          self.q, np.zeros(3), phi=np.full(4, 0.1), psi=np.full(4, 0.2)))
            self.bus.publish(SensorImu(now_us, now_us, np.array([0, 0, -9.81]), np.zeros(3)))
            self.bus.publish(SensorMag(now_us, now_us, np.array([0.2, 0.0, 0.4])))
            self.bus.publish(SensorBaro(now_us, now_us, 491.0))
            if now_us % 100_000 == 0:
                self.bus.publish(SensorGps(now_us, now_us, 47.397742, 8.545594, 491.0, np.zeros(3)))
            if self.bus.latest(HomePosition) is None:
                self.bus.publish(HomePosition(now_us, 47.397742, 8.545594, 488.0))

    def _set(self, **kw) -> None:
        self.status = VehicleStatus(**{**self.status.__dict__, **kw})

    def _result(self, c: VehicleCommand, now_us: int) -> int:
        from flightstack.topics import StatusText
        if c.command == 400:
            if c.param1 == 1 and self.refuse_arm:
                self.bus.publish(StatusText(now_us, f"Preflight Fail: {self.refuse_arm}", 4))
                return DENIED
            self._set(arming_state=ArmingState.ARMED if c.param1 == 1 else ArmingState.DISARMED)
            return ACCEPTED
        if c.command == 176:
            nav = MODE_TO_NAV.get((int(c.param2), int(c.param3 if math.isfinite(c.param3) else 0)))
            if nav is None:
                return UNSUPPORTED
            self._set(nav_state=nav)
            return ACCEPTED
        if c.command == 420:
            return ACCEPTED if self.params.get("SYS_FAILURE_EN") == 1 else DENIED
        if c.command in (22, 21, 20, 300, 224, 192, 178, 179):
            return ACCEPTED
        return UNSUPPORTED


class Harness:
    STEP_US = 10_000

    def __init__(self, signing_key=None, setup_signing_link=None, refuse_arm=None, clock=time.time,
                 log_storage=None):
        self.bus = Bus()
        self.params = ParamStore.default()
        g_bind, g_remote, a_bind, a_remote = free_udp_ports(4)
        self.gcs_cfg = LinkConfig("gcs", g_bind, g_remote, link_id=0, mode="normal")
        self.api_cfg = LinkConfig("api", a_bind, a_remote, link_id=1, mode="onboard")
        self.stack = ScriptedStack(self.bus, self.params, refuse_arm=refuse_arm)
        self.ep = MavlinkEndpoint(self.bus, self.params, links=(self.gcs_cfg, self.api_cfg),
                                  signing_key=signing_key, setup_signing_link=setup_signing_link, clock=clock,
                                  log_storage=log_storage)
        self.ep.start()
        self.now_us = 0
        self._thread = None
        self._stop = threading.Event()
        self._clients: list[GcsClient] = []
        self.lock = threading.Lock()

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            with self.lock:
                self.now_us += self.STEP_US
                self.stack.step(self.now_us)
                self.ep.poll(self.now_us)

    def run_background(self, speed: float = 1.0) -> None:
        """Poll in a thread at `speed` x real time (the way m4 sitl calls poll)."""
        def loop():
            while not self._stop.is_set():
                self.step()
                time.sleep(self.STEP_US * 1e-6 / speed)
        self._thread = threading.Thread(target=loop, daemon=True)
        self._thread.start()

    def run_until(self, pred, timeout_s: float = 5.0) -> bool:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if pred():
                return True
            time.sleep(0.01)
        return pred()

    def client(self, link: str = "gcs", out: bool = False, **kw) -> GcsClient:
        """A GCS on the link's remote port (udpin, as QGC/MAVProxy) or, with out=True,
        one that writes to the vehicle's port first from an ephemeral port."""
        cfg = self.gcs_cfg if link == "gcs" else self.api_cfg
        url = f"udpout:127.0.0.1:{cfg.bind_port}" if out else f"udpin:127.0.0.1:{cfg.remote_port}"
        c = GcsClient(url, **kw)
        self._clients.append(c)
        return c

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2)
        for c in self._clients:
            c.close()
        self.ep.close()


LAT, LON = 473977420, 85455940


def square(n=4, alt=10.0):
    """Takeoff + n waypoints near PX4 SITL's home (MISSION_ITEM_INT wire values)."""
    items = [MissionItem(seq=0, frame=6, command=22, param4=float("nan"), x=LAT, y=LON, z=alt, current=1)]
    for i in range(1, n + 1):
        items.append(MissionItem(seq=i, frame=6, command=16, param1=1.0, param2=0.5, x=LAT + 900 * i,
                                 y=LON + 700 * (i % 2), z=alt))
    return items


FENCE = [MissionItem(seq=i, frame=5, command=5001, param1=4.0, x=LAT + dx, y=LON + dy, mission_type=1)
         for i, (dx, dy) in enumerate([(-5000, -5000), (-5000, 5000), (5000, 5000), (5000, -5000)])] + \
        [MissionItem(seq=4, frame=5, command=5003, param1=150.0, x=LAT, y=LON, mission_type=1)]
RALLY = [MissionItem(seq=0, frame=6, command=5100, x=LAT + 300, y=LON - 200, z=15.0, mission_type=2)]
