"""Ours: leg joint angles and NMPC status as NAMED_VALUE_FLOAT (QGC's MAVLink inspector and
MAVProxy's graph show these). Names: phi1..phi4, psi1..psi4 [rad], nmpc_ms, nmpc_stat,
nmpc_cost, and what the vehicle can still do: thr_margin (thrust ratio - 1 with every torque
balanced; negative: no static hover), climb_max [m/s], speed_max [m/s]."""
from __future__ import annotations

from flightstack.topics import FlightEnvelope, NmpcPlan, VehicleState
from mavlink.dialect import MAV
from mavlink.streams.base import Stream, finite


class NamedValues(Stream):
    name, msg_id = "NAMED_VALUE_FLOAT", MAV.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT

    def make(self, ctx):
        t = ctx.time_boot_ms
        out = []
        s = ctx.latest(VehicleState)
        if s is not None:
            for prefix, arr in (("phi", s.phi), ("psi", s.psi)):
                for i, v in enumerate(list(arr)[:4]):
                    out.append(MAV.MAVLink_named_value_float_message(t, f"{prefix}{i + 1}".encode(), finite(v)))
        p = ctx.latest(NmpcPlan)
        if p is not None:
            out.append(MAV.MAVLink_named_value_float_message(t, b"nmpc_ms", p.solve_time_us * 1e-3))
            out.append(MAV.MAVLink_named_value_float_message(t, b"nmpc_stat", float(p.status)))
            out.append(MAV.MAVLink_named_value_float_message(t, b"nmpc_cost", finite(p.cost)))
        e = ctx.latest(FlightEnvelope)
        if e is not None:
            for key, v in ((b"thr_margin", e.margin), (b"climb_max", e.climb_max_m_s), (b"speed_max", e.speed_max_m_s)):
                out.append(MAV.MAVLink_named_value_float_message(t, key, finite(v)))
        return out or None
