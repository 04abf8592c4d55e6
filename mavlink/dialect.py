"""The MAVLink 2 message set we speak (pymavlink's generated `common` dialect), plus the few
newer extension fields pymavlink 2.4 does not know yet.

Only message classes and constants live here: no sockets (that is link.py). Extension fields
are appended after the base payload, which is how MAVLink 2 extends a message without
changing its CRC_EXTRA, so older parsers read the base fields and ignore the rest.
"""
from __future__ import annotations

import os
import struct

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import common as mav  # noqa: E402

MAV = mav
WIRE = mav.MAVLink  # encoder/decoder class
COMPID = 1  # the vehicle's component: MAV_COMP_ID_AUTOPILOT1

# PX4's unsigned allow-list (mavlink_main.cpp, accept_unsigned).
UNSIGNED_ALLOWED = frozenset({mav.MAVLINK_MSG_ID_RADIO_STATUS, mav.MAVLINK_MSG_ID_ADSB_VEHICLE,
                              mav.MAVLINK_MSG_ID_COLLISION})

GLOBAL_FRAMES = frozenset({
    mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_FRAME_GLOBAL_INT,
    mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_FRAME_GLOBAL_TERRAIN_ALT,
    mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT})
MISSION_FRAME = mav.MAV_FRAME_MISSION


class MissionCurrentExt(mav.MAVLink_mission_current_message):
    """MISSION_CURRENT with mission_id / fence_id / rally_points_id (uint32 extensions)."""

    def __init__(self, seq, total=0, mission_state=0, mission_mode=0, mission_id=0, fence_id=0,
                 rally_points_id=0):
        super().__init__(seq, total, mission_state, mission_mode)
        self.mission_id, self.fence_id, self.rally_points_id = mission_id, fence_id, rally_points_id

    def pack(self, mav_, force_mavlink1=False):
        payload = self.unpacker.pack(self.seq, self.total, self.mission_state, self.mission_mode)
        payload += struct.pack("<III", self.mission_id & 0xFFFFFFFF, self.fence_id & 0xFFFFFFFF,
                               self.rally_points_id & 0xFFFFFFFF)
        return self._pack(mav_, self.crc_extra, payload, force_mavlink1=force_mavlink1)


class MissionCountExt(mav.MAVLink_mission_count_message):
    """MISSION_COUNT with opaque_id (uint32 extension, the plan's CRC32 in PX4)."""

    def __init__(self, target_system, target_component, count, mission_type=0, opaque_id=0):
        super().__init__(target_system, target_component, count, mission_type)
        self.opaque_id = opaque_id

    def pack(self, mav_, force_mavlink1=False):
        payload = self.unpacker.pack(self.count, self.target_system, self.target_component,
                                     self.mission_type) + struct.pack("<I", self.opaque_id & 0xFFFFFFFF)
        return self._pack(mav_, self.crc_extra, payload, force_mavlink1=force_mavlink1)


class MissionAckExt(mav.MAVLink_mission_ack_message):
    """MISSION_ACK with opaque_id (uint32 extension)."""

    def __init__(self, target_system, target_component, type, mission_type=0, opaque_id=0):
        super().__init__(target_system, target_component, type, mission_type)
        self.opaque_id = opaque_id

    def pack(self, mav_, force_mavlink1=False):
        payload = self.unpacker.pack(self.target_system, self.target_component, self.type,
                                     self.mission_type) + struct.pack("<I", self.opaque_id & 0xFFFFFFFF)
        return self._pack(mav_, self.crc_extra, payload, force_mavlink1=force_mavlink1)


class TimesyncExt(mav.MAVLink_timesync_message):
    """TIMESYNC with target_system / target_component (uint8 extensions)."""

    def __init__(self, tc1, ts1, target_system=0, target_component=0):
        super().__init__(tc1, ts1)
        self.target_system, self.target_component = target_system, target_component

    def pack(self, mav_, force_mavlink1=False):
        payload = self.unpacker.pack(self.tc1, self.ts1) + struct.pack(
            "<BB", self.target_system & 0xFF, self.target_component & 0xFF)
        return self._pack(mav_, self.crc_extra, payload, force_mavlink1=force_mavlink1)


class ParamValueRaw(mav.MAVLink_param_value_message):
    """PARAM_VALUE whose 4 value bytes are given exactly (PX4 byte-wise INT32), so no int32
    bit pattern is altered by a round trip through a Python float."""

    def __init__(self, param_id: bytes, raw_value: bytes, param_type, param_count, param_index):
        super().__init__(param_id, struct.unpack("<f", raw_value)[0], param_type, param_count,
                         param_index)
        self.raw_value = raw_value

    def pack(self, mav_, force_mavlink1=False):
        payload = self.raw_value + struct.pack("<HH16sB", self.param_count, self.param_index,
                                               self._param_id_raw, self.param_type)
        return self._pack(mav_, self.crc_extra, payload, force_mavlink1=force_mavlink1)


class ParamSetRaw(mav.MAVLink_param_set_message):
    """PARAM_SET with the 4 value bytes given exactly (GCS side of byte-wise INT32)."""

    def __init__(self, target_system, target_component, param_id: bytes, raw_value: bytes, param_type):
        super().__init__(target_system, target_component, param_id, struct.unpack("<f", raw_value)[0], param_type)
        self.raw_value = raw_value

    def pack(self, mav_, force_mavlink1=False):
        payload = self.raw_value + struct.pack("<BB16sB", self.target_system, self.target_component,
                                               self._param_id_raw, self.param_type)
        return self._pack(mav_, self.crc_extra, payload, force_mavlink1=force_mavlink1)


MSG_ID_PROTOCOL_VERSION = 300


class ProtocolVersion(mav.MAVLink_message):
    """PROTOCOL_VERSION (300), dropped from pymavlink 2.4's XML but still requested by QGC
    (no answer makes it fall back to MAVLink 1). CRC_EXTRA 217 as mavgen computes it."""

    id = MSG_ID_PROTOCOL_VERSION
    msgname = "PROTOCOL_VERSION"
    crc_extra = 217
    fieldnames = ["version", "min_version", "max_version", "spec_version_hash", "library_version_hash"]
    unpacker = struct.Struct("<HHH8B8B")

    def __init__(self, version=200, min_version=100, max_version=200, spec_version_hash=(0,) * 8,
                 library_version_hash=(0,) * 8):
        super().__init__(self.id, self.msgname)
        self._fieldnames = self.fieldnames
        self.version, self.min_version, self.max_version = version, min_version, max_version
        self.spec_version_hash, self.library_version_hash = list(spec_version_hash), list(library_version_hash)

    def pack(self, mav_, force_mavlink1=False):
        payload = self.unpacker.pack(self.version, self.min_version, self.max_version,
                                     *self.spec_version_hash, *self.library_version_hash)
        return self._pack(mav_, self.crc_extra, payload, force_mavlink1=force_mavlink1)

    @classmethod
    def decode_payload(cls, payload: bytes) -> dict:
        v = cls.unpacker.unpack((bytes(payload) + bytes(22))[:22])
        return {"version": v[0], "min_version": v[1], "max_version": v[2]}


def payload_bytes(msg, length: int) -> bytes:
    """The first `length` payload bytes of a received message (MAVLink 2 strips trailing
    zeros, so pad them back)."""
    # (pymavlink's get_payload() is offset wrongly for received v2 frames: use the frame.)
    buf = bytes(msg.get_msgbuf())
    p = b""
    if buf and buf[0] == mav.PROTOCOL_MARKER_V2:
        p = buf[10:10 + buf[1]]
    elif buf:
        p = buf[6:6 + buf[1]]
    return (p + bytes(length))[:length]


def extension_u32(msg, offset: int) -> int:
    """A uint32 extension field at `offset` in the payload (0 when the sender omitted it)."""
    return struct.unpack("<I", payload_bytes(msg, offset + 4)[offset:offset + 4])[0]


def param_set_raw_value(msg) -> bytes:
    """The 4 value bytes of a PARAM_SET exactly as sent (param_value is the first field)."""
    return payload_bytes(msg, 4)


def text_of(b) -> str:
    if isinstance(b, bytes):
        b = b.split(b"\x00", 1)[0].decode("ascii", errors="replace")
    return str(b).split("\x00", 1)[0]


class LogDataRaw(mav.MAVLink_log_data_message):
    """LOG_DATA from bytes: packs the 90-byte block in one go (pymavlink's generated pack
    spreads it over 90 arguments, ~5x slower, which matters at 10k messages a second)."""

    _HEAD = struct.Struct("<IHB")

    def __init__(self, id, ofs, data: bytes):
        mav.MAVLink_message.__init__(self, mav.MAVLink_log_data_message.id, mav.MAVLink_log_data_message.msgname)
        self._fieldnames = mav.MAVLink_log_data_message.fieldnames
        self.id, self.ofs, self.count = id, ofs, len(data)
        self.data = data

    def pack(self, mav_, force_mavlink1=False):
        payload = self._HEAD.pack(self.ofs, self.id, self.count) + bytes(self.data).ljust(90, b"\0")
        return self._pack(mav_, self.crc_extra, payload, force_mavlink1=force_mavlink1)
