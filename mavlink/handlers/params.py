"""Parameters: PARAM_REQUEST_LIST / PARAM_REQUEST_READ / PARAM_SET in, PARAM_VALUE out, and
the re-send of every changed parameter on every link (as PX4's send_untransmitted)."""
from __future__ import annotations

from mavlink.dialect import ParamValueRaw, param_set_raw_value, text_of
from mavlink.protocols.params import Refusal, encode


class ParamHandlers:
    """Mixed into MavlinkEndpoint."""

    def _on_param_list(self, ln, m, addr, now_us):
        if self._targets_us(m):
            self.params_proto.request_list(ln.name, addr)

    def _on_param_read(self, ln, m, addr, now_us):
        if not self._targets_us(m):
            return
        r = self.params_proto.read(text_of(m.param_id), int(m.param_index))
        if isinstance(r, Refusal):
            self._status(r.text, r.severity)
        else:
            self._send(ln, self._param_msg(r), addr)

    def _on_param_set(self, ln, m, addr, now_us):
        if not self._targets_us(m):
            return
        value, refusal, changed = self.params_proto.set(text_of(m.param_id), param_set_raw_value(m),
                                                        int(m.param_type))
        if refusal is not None:
            self._status(refusal.text, refusal.severity)
        if value is None:
            return
        if changed:  # PX4: the echo now, to the sender; every link hears it a poll later
            self._send(ln, self._param_msg(value), addr)
        else:  # unchanged or refused: echo what we hold
            for other in self.links.values():
                self._send(other, self._param_msg(value))

    def _on_param_changed(self, name, value) -> None:
        self._param_changes.append((name, self.ctx.wall_us * 1e-6))

    def _send_param_changes(self, changed: list[str]) -> None:
        for name in dict.fromkeys(changed):
            if name in self.params:
                pv = encode(self.params, name)
                for ln in self.links.values():
                    self._send(ln, self._param_msg(pv))

    @staticmethod
    def _param_msg(pv):
        return ParamValueRaw(pv.name.encode("ascii"), pv.raw, pv.type, pv.count, pv.index)
