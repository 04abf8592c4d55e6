"""Pilot and companion input: the ground station's HEARTBEAT, MANUAL_CONTROL sticks and
offboard setpoints (SET_POSITION_TARGET_LOCAL_NED; SET_ATTITUDE_TARGET is refused)."""
from __future__ import annotations

from flightstack import mav_enums as mav
from flightstack.topics import GcsHeartbeat, ManualControl, VehicleState
from mavlink.protocols.offboard import OffboardRefusal, setpoint_from_message

OFFBOARD_TEXT_GAP_US = 2_000_000


class InputHandlers:
    """Mixed into MavlinkEndpoint."""

    def _on_heartbeat(self, ln, m, addr, now_us):
        if m.type == mav.TYPE_GCS:
            self.bus.publish(GcsHeartbeat(timestamp_us=now_us, system_id=m.get_srcSystem(),
                                          component_id=m.get_srcComponent()))

    def _on_manual_control(self, ln, m, addr, now_us):
        if m.target != self.sysid:
            self.counters["rx_not_for_us"] += 1
            return

        def unit(v, lo):
            return max(lo, min(1.0, float(v) / 1000.0))
        self.bus.publish(ManualControl(timestamp_us=now_us, x=unit(m.x, -1.0), y=unit(m.y, -1.0),
                                       z=unit(m.z, 0.0), r=unit(m.r, -1.0)))

    def _on_position_target(self, ln, m, addr, now_us):
        if not self._targets_us(m):
            return
        sp = setpoint_from_message(now_us, m, self.bus.latest(VehicleState))
        if isinstance(sp, OffboardRefusal):
            self._offboard_refused(sp, now_us)
        else:
            self.bus.publish(sp)

    def _on_attitude_target(self, ln, m, addr, now_us):
        if self._targets_us(m):  # the NMPC plans thrusts and posture itself: no attitude/rate input
            self._offboard_refused(OffboardRefusal("attitude/rate unsupported"), now_us)

    def _offboard_refused(self, r, now_us: int) -> None:
        """A STATUSTEXT per reason at most every 2 s: a 20 Hz stream of bad setpoints is one warning."""
        self.counters["offboard_refused"] += 1
        if now_us - self._refusal_texts.get(r.reason, -OFFBOARD_TEXT_GAP_US) >= OFFBOARD_TEXT_GAP_US:
            self._refusal_texts[r.reason] = now_us
            self._status(r.text, 4)
