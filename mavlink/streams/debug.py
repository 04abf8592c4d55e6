"""Ours: leg joint angles and NMPC status as NAMED_VALUE_FLOAT (QGC's MAVLink inspector and
MAVProxy's graph show these). Names: phi1..phi4, psi1..psi4 [rad], nmpc_ms, nmpc_stat,
nmpc_cost."""
from __future__ import annotations

from flightstack.topics import NmpcPlan, VehicleState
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
        return out or None
