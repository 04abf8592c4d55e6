"""A small ground-station client over pymavlink (what `m4 mission|arm|mode|fault|param` use).

    with GcsClient("udpin:0.0.0.0:14550") as gcs:   # the GCS link's remote port
        gcs.connect()
        gcs.upload(items)                            # MissionItem list, PX4 numbering
        print(gcs.arm())                             # MAV_RESULT

Every wait is bounded; a missing answer raises GcsTimeout and a refusal GcsRefused, each
with a sentence saying what happened (and the vehicle's STATUSTEXT when it sent one).
Behaves like MAVSDK on the wire: sysid 255 / compid 190 by default, HEARTBEAT at 1 Hz,
COMMAND_LONG retried with increasing `confirmation`, mission transfers with retries.
"""
from __future__ import annotations

import math
import struct
import time
from collections import deque

from flightstack import mav_enums
from flightstack.lib.commander.modes import custom_mode_name, parse_mode_name
from flightstack.topics import MissionItem
from mavlink.dialect import MAV, ParamSetRaw, payload_bytes, text_of
from mavlink.link import open_client

DEFAULT_URL = "udpin:0.0.0.0:14550"
RESULT_NAMES = {0: "ACCEPTED", 1: "TEMPORARILY_REJECTED", 2: "DENIED", 3: "UNSUPPORTED", 4: "FAILED",
                5: "IN_PROGRESS", 6: "CANCELLED"}
MISSION_RESULT_NAMES = {v: k[len("MAV_MISSION_"):] for k, v in vars(MAV).items()
                        if k.startswith("MAV_MISSION_") and isinstance(v, int) and not k.startswith("MAV_MISSION_TYPE")}
TYPE_NAMES = {0: "mission", 1: "fence", 2: "rally"}


class GcsError(ValueError):
    """A ground-station operation that did not succeed; the message is a sentence."""


class GcsTimeout(GcsError):
    pass


class GcsRefused(GcsError):
    def __init__(self, text: str, result: int):
        super().__init__(text)
        self.result = result


class _LossyWriter:
    """Drops a fraction of what we send (tests: a bad radio on the ground side)."""

    def __init__(self, conn, loss: float, rng):
        self.conn, self.loss, self.rng = conn, loss, rng
        self.dropped = 0

    def write(self, buf):
        if self.rng.random() < self.loss:
            self.dropped += 1
            return
        self.conn.write(buf)


class GcsClient:
    def __init__(self, url: str = DEFAULT_URL, sysid: int = 255, compid: int = 190, timeout_s: float = 1.0,
                 retries: int = 5, loss: float = 0.0, rng=None, signing_key: bytes | None = None):
        self.url = url
        self.conn = open_client(url, sysid, compid)
        self.sysid, self.compid = sysid, compid
        self.timeout_s, self.retries = timeout_s, retries
        self.target_system, self.target_component = 1, 1
        self.vehicle_heartbeat = None
        self.statustexts: deque = deque(maxlen=50)
        self._last_hb = 0.0
        self.lossy = None
        if loss > 0:
            import numpy as np
            self.lossy = _LossyWriter(self.conn, loss, rng or np.random.default_rng(0))
            self.conn.mav.file = self.lossy
        if signing_key is not None:
            self.conn.setup_signing(bytes(signing_key), sign_outgoing=True)

    # ---- plumbing -----------------------------------------------------------------------
    def close(self) -> None:
        try:
            self.conn.close()
        except Exception:
            pass

    def __enter__(self) -> "GcsClient":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _heartbeat(self, force: bool = False) -> None:
        now = time.monotonic()
        if force or now - self._last_hb >= 1.0:
            self._last_hb = now
            try:
                self.conn.mav.heartbeat_send(MAV.MAV_TYPE_GCS, MAV.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            except OSError:
                pass

    def recv(self, pred, timeout_s: float):
        """The first message with pred(msg) true within timeout_s (None otherwise); keeps
        our heartbeat going and remembers STATUSTEXTs and the vehicle's HEARTBEAT."""
        end = time.monotonic() + timeout_s
        while True:
            self._heartbeat()
            left = end - time.monotonic()
            if left <= 0:
                return None
            m = self.conn.recv_match(blocking=True, timeout=min(left, 0.05))
            if m is None:
                continue
            t = m.get_type()
            if t == "STATUSTEXT":
                self.statustexts.append(text_of(m.text))
            elif t == "HEARTBEAT" and m.get_srcComponent() == self.target_component \
                    and m.get_srcSystem() == self.target_system:
                self.vehicle_heartbeat = m
            if pred(m):
                return m

    def _for_me(self, m) -> bool:
        return getattr(m, "target_system", self.sysid) in (self.sysid, 0) and \
            getattr(m, "target_component", self.compid) in (self.compid, 0)

    def _from_vehicle(self, m) -> bool:
        if m.get_type().startswith("UNKNOWN"):  # pymavlink leaves the header of these empty
            buf = bytes(m.get_msgbuf())
            at = 5 if buf[:1] == b"\xfd" else 3
            return tuple(buf[at:at + 2]) == (self.target_system, self.target_component)
        return m.get_srcSystem() == self.target_system and m.get_srcComponent() == self.target_component

    def _reason(self, since: int) -> str:
        """The vehicle's STATUSTEXT explaining a refusal (it may trail the ACK a little)."""
        if len(self.statustexts) <= since:
            self.recv(lambda m: m.get_type() == "STATUSTEXT", 0.5)
        texts = list(self.statustexts)[since:]
        return f" (vehicle says: {texts[-1]})" if texts else ""

    # ---- connection ---------------------------------------------------------------------
    def connect(self, timeout_s: float = 10.0):
        """Wait for an autopilot's HEARTBEAT; adopt its sysid/compid as the target."""
        self._heartbeat(force=True)
        m = self.recv(lambda m: m.get_type() == "HEARTBEAT" and m.autopilot != MAV.MAV_AUTOPILOT_INVALID
                      and m.type != MAV.MAV_TYPE_GCS, timeout_s)
        if m is None:
            raise GcsTimeout(f"no vehicle heartbeat on {self.url} within {timeout_s:g} s "
                             f"(is m4 sitl running, and is this the right --connect URL?)")
        self.target_system, self.target_component = m.get_srcSystem(), m.get_srcComponent()
        self.vehicle_heartbeat = m
        self._heartbeat(force=True)
        return m

    def wait_armable(self, timeout_s: float = 30.0) -> bool:
        """Wait for SYS_STATUS's PREARM_CHECK health bit (what MAVSDK's is_armable reads)."""
        bit = MAV.MAV_SYS_STATUS_PREARM_CHECK
        return self.recv(lambda m: m.get_type() == "SYS_STATUS" and self._from_vehicle(m)
                         and m.onboard_control_sensors_health & bit, timeout_s) is not None

    def mode(self) -> str:
        hb = self.vehicle_heartbeat
        return custom_mode_name(hb.custom_mode) if hb is not None else "UNKNOWN"

    def armed(self) -> bool:
        hb = self.vehicle_heartbeat
        return bool(hb is not None and hb.base_mode & mav_enums.MODE_FLAG_SAFETY_ARMED)

    # ---- commands -----------------------------------------------------------------------
    def command(self, command: int, *params: float, timeout_s: float | None = None,
                retries: int | None = None) -> int:
        """COMMAND_LONG until its COMMAND_ACK (retried with increasing confirmation);
        returns the MAV_RESULT. Unused params go as NaN, as PX4 expects."""
        p = [float(v) for v in params] + [math.nan] * (7 - len(params))
        timeout_s = self.timeout_s if timeout_s is None else timeout_s
        retries = self.retries if retries is None else retries
        for confirmation in range(retries):
            self.conn.mav.command_long_send(self.target_system, self.target_component, command, confirmation, *p)
            ack = self.recv(lambda m: m.get_type() == "COMMAND_ACK" and m.command == command and self._for_me(m)
                            and m.result != 5, timeout_s)
            if ack is not None:
                return int(ack.result)
        raise GcsTimeout(f"no COMMAND_ACK for command {command} after {retries} tries "
                         f"of {timeout_s:g} s")

    def _checked(self, what: str, command: int, *params: float) -> int:
        since = len(self.statustexts)
        r = self.command(command, *params)
        if r != 0:
            raise GcsRefused(f"{what} refused: {RESULT_NAMES.get(r, r)}{self._reason(since)}", r)
        return r

    def arm(self, force: bool = False) -> int:
        return self._checked("arming", MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1, mav_enums.ARM_FORCE_MAGIC if force else 0)

    def disarm(self, force: bool = False) -> int:
        return self._checked("disarming", MAV.MAV_CMD_COMPONENT_ARM_DISARM, 0, mav_enums.ARM_FORCE_MAGIC if force else 0)

    def set_mode(self, name: str) -> int:
        main, sub = parse_mode_name(name)
        base = mav_enums.MODE_FLAG_CUSTOM_MODE_ENABLED | (mav_enums.MODE_FLAG_SAFETY_ARMED if self.armed() else 0)  # as MAVSDK
        return self._checked(f"mode {name.upper()}", MAV.MAV_CMD_DO_SET_MODE, base, main, sub)

    def inject_failure(self, unit: int, failure_type: int, instance: int, fraction: float = math.nan) -> int:
        return self._checked("failure injection", MAV.MAV_CMD_INJECT_FAILURE, unit, failure_type, instance,
                             math.nan, fraction)

    @staticmethod
    def _is_msg(m, msg_id: int) -> bool:
        """(pymavlink names messages its XML lacks UNKNOWN_<id>, e.g. PROTOCOL_VERSION.)"""
        return m.get_msgId() == msg_id or m.get_type() == f"UNKNOWN_{msg_id}"

    def request_message(self, msg_id: int, *params: float, timeout_s: float | None = None):
        """REQUEST_MESSAGE and the message it asks for (PX4 sends it before the ACK)."""
        timeout_s = timeout_s or self.timeout_s
        p = [float(v) for v in params] + [math.nan] * (6 - len(params))
        for confirmation in range(self.retries):
            self.conn.mav.command_long_send(self.target_system, self.target_component,
                                            MAV.MAV_CMD_REQUEST_MESSAGE, confirmation, msg_id, *p)
            got, result = None, None
            end = time.monotonic() + timeout_s
            while (got is None or result is None) and time.monotonic() < end:
                m = self.recv(lambda m: (self._is_msg(m, msg_id) and self._from_vehicle(m)) or
                              (m.get_type() == "COMMAND_ACK" and m.command == MAV.MAV_CMD_REQUEST_MESSAGE
                               and self._for_me(m)), end - time.monotonic())
                if m is None:
                    break
                if m.get_type() == "COMMAND_ACK" and msg_id != MAV.MAVLINK_MSG_ID_COMMAND_ACK:
                    result = int(m.result)
                    if result != 0:
                        raise GcsRefused(f"REQUEST_MESSAGE {msg_id} refused: {RESULT_NAMES.get(result, result)}",
                                         result)
                else:
                    got = m
            if got is not None and result is not None:
                return got
        raise GcsTimeout(f"message {msg_id} did not arrive after REQUEST_MESSAGE ({self.retries} tries)")

    # ---- missions -----------------------------------------------------------------------
    def upload(self, items, mission_type: int = 0) -> int:
        """Upload a plan (MissionItem list, seq 0 = first item); returns MAV_MISSION_ACCEPTED
        or raises. An empty list clears that plan."""
        items = list(items)
        kind = TYPE_NAMES.get(mission_type, str(mission_type))
        since = len(self.statustexts)
        mav = self.conn.mav
        tries = 0
        mav.mission_count_send(self.target_system, self.target_component, len(items), mission_type)
        requested = False
        while True:
            m = self.recv(lambda m: m.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK")
                          and self._for_me(m) and self._from_vehicle(m)
                          and getattr(m, "mission_type", 0) == mission_type, self.timeout_s)
            if m is None:
                tries += 1
                if tries >= self.retries:
                    raise GcsTimeout(f"{kind} upload: no answer from the vehicle after {tries} tries")
                if not requested:
                    mav.mission_count_send(self.target_system, self.target_component, len(items), mission_type)
                continue
            tries = 0
            if m.get_type() == "MISSION_ACK":
                if m.type == 0:
                    return 0
                name = MISSION_RESULT_NAMES.get(m.type, m.type)
                raise GcsRefused(f"{kind} upload refused: {name}{self._reason(since)}", int(m.type))
            requested = True
            if not 0 <= m.seq < len(items):
                continue
            it = items[m.seq]
            mav.mission_item_int_send(self.target_system, self.target_component, m.seq, it.frame, it.command,
                                      1 if (m.seq == 0 and mission_type == 0) else 0, it.autocontinue,
                                      it.param1, it.param2, it.param3, it.param4, int(it.x), int(it.y),
                                      float(it.z), mission_type)

    def download(self, mission_type: int = 0) -> list[MissionItem]:
        kind = TYPE_NAMES.get(mission_type, str(mission_type))
        mav = self.conn.mav

        def is_count(m):
            return m.get_type() == "MISSION_COUNT" and self._from_vehicle(m) and self._for_me(m) \
                and getattr(m, "mission_type", 0) == mission_type
        count = None
        for _ in range(self.retries):
            mav.mission_request_list_send(self.target_system, self.target_component, mission_type)
            count = self.recv(is_count, self.timeout_s)
            if count is not None:
                break
        if count is None:
            raise GcsTimeout(f"{kind} download: no MISSION_COUNT after {self.retries} tries")
        items: list[MissionItem] = []
        for seq in range(count.count):
            got = None
            for _ in range(self.retries):
                mav.mission_request_int_send(self.target_system, self.target_component, seq, mission_type)
                got = self.recv(lambda m, seq=seq: m.get_type() in ("MISSION_ITEM_INT", "MISSION_ACK")
                                and self._from_vehicle(m) and self._for_me(m)
                                and (m.get_type() == "MISSION_ACK" or m.seq == seq), self.timeout_s)
                if got is not None:
                    break
            if got is None:
                raise GcsTimeout(f"{kind} download: item {seq} did not arrive after {self.retries} tries")
            if got.get_type() == "MISSION_ACK":
                raise GcsRefused(f"{kind} download stopped by the vehicle: "
                                 f"{MISSION_RESULT_NAMES.get(got.type, got.type)}", int(got.type))
            items.append(MissionItem(seq=got.seq, frame=got.frame, command=got.command, param1=got.param1,
                                     param2=got.param2, param3=got.param3, param4=got.param4, x=got.x, y=got.y,
                                     z=got.z, current=got.current, autocontinue=got.autocontinue,
                                     mission_type=mission_type))
        mav.mission_ack_send(self.target_system, self.target_component, 0, mission_type)
        return items

    def clear(self, mission_type: int = 255) -> int:
        for _ in range(self.retries):
            self.conn.mav.mission_clear_all_send(self.target_system, self.target_component, mission_type)
            m = self.recv(lambda m: m.get_type() == "MISSION_ACK" and self._from_vehicle(m) and self._for_me(m),
                          self.timeout_s)
            if m is not None:
                if m.type != 0:
                    raise GcsRefused(f"clear refused: {MISSION_RESULT_NAMES.get(m.type, m.type)}", int(m.type))
                return 0
        raise GcsTimeout(f"clear: no MISSION_ACK after {self.retries} tries")

    # ---- parameters ---------------------------------------------------------------------
    @staticmethod
    def param_value(m) -> float | int:
        """PX4 byte-wise decoding of a PARAM_VALUE."""
        raw = payload_bytes(m, 4)
        if m.param_type == MAV.MAV_PARAM_TYPE_INT32:
            return struct.unpack("<i", raw)[0]
        return struct.unpack("<f", raw)[0]

    def _param_msg(self, name: str, timeout_s: float):
        return self.recv(lambda m: m.get_type() == "PARAM_VALUE" and text_of(m.param_id) == name
                         and self._from_vehicle(m), timeout_s)

    def param_get_raw(self, name: str):
        for _ in range(self.retries):
            self.conn.mav.param_request_read_send(self.target_system, self.target_component, name.encode(), -1)
            m = self._param_msg(name, self.timeout_s)
            if m is not None:
                return m
        raise GcsTimeout(f"parameter {name}: no PARAM_VALUE after {self.retries} tries (unknown name?)")

    def param_get(self, name: str) -> float | int:
        return self.param_value(self.param_get_raw(name))

    def param_set(self, name: str, value: float) -> float | int:
        """Set and confirm from the echo; raises GcsRefused when the vehicle keeps its value."""
        current = self.param_get_raw(name)
        ptype = current.param_type
        if ptype == MAV.MAV_PARAM_TYPE_INT32:
            if float(value) != int(value):
                raise GcsRefused(f"{name} is an integer parameter; {value} is not an integer", 2)
            raw = struct.pack("<i", int(value))
        else:
            raw = struct.pack("<f", float(value))
        since = len(self.statustexts)
        want = struct.unpack("<i" if ptype == MAV.MAV_PARAM_TYPE_INT32 else "<f", raw)[0]
        got = None
        for _ in range(self.retries):
            # Every link hears each change once more a little later (as from PX4): a PARAM_VALUE
            # with another value may be that, not the answer, so a mismatch is asked again and
            # the set counts as refused only when every answer keeps the old value.
            self.conn.mav.send(ParamSetRaw(self.target_system, self.target_component, name.encode(), raw, ptype))
            m = self._param_msg(name, self.timeout_s)
            if m is None:
                continue
            got = self.param_value(m)
            if got == want:
                return got
        if got is not None:
            raise GcsRefused(f"{name} = {value} refused, still {got}{self._reason(since)}", 2)
        raise GcsTimeout(f"parameter {name}: no PARAM_VALUE echo after {self.retries} tries")

    def param_list(self, timeout_s: float = 10.0) -> dict[str, tuple[float | int, int, int]]:
        """All parameters: name -> (value, index, MAV_PARAM_TYPE); re-reads missing indices."""
        got: dict[int, tuple[str, float | int, int]] = {}
        total = None
        end = time.monotonic() + timeout_s
        self.conn.mav.param_request_list_send(self.target_system, self.target_component)
        while time.monotonic() < end:
            m = self.recv(lambda m: m.get_type() == "PARAM_VALUE" and self._from_vehicle(m), 0.5)
            if m is not None:
                total = m.param_count
                if m.param_index < m.param_count:
                    got[m.param_index] = (text_of(m.param_id), self.param_value(m), m.param_type)
            if total is not None and len(got) >= total:
                break
            if m is None and total is not None:  # a lull: ask for what is missing by index
                for i in [i for i in range(total) if i not in got][:20]:
                    self.conn.mav.param_request_read_send(self.target_system, self.target_component, b"", i)
        if total is None or len(got) < total:
            n = 0 if total is None else total
            raise GcsTimeout(f"parameter list incomplete: {len(got)} of {n} after {timeout_s:g} s")
        return {name: (value, i, t) for i, (name, value, t) in sorted(got.items())}
