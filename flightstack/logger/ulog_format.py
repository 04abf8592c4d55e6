"""ULog message encoding (PX4 docs dev_log/ulog_file_format.md), nothing else.

Every message is `uint16 msg_size, uint8 msg_type, payload[msg_size]`, little-endian. These
functions return bytes; the logger decides when and where to write them.
"""
from __future__ import annotations

import re
import struct

MAGIC = b"ULog\x01\x12\x35"
VERSION = 1
SYNC_MAGIC = b"\x2f\x73\x13\x20\x25\x0c\xbb\x12"

# Basic types, their struct codes (no padding anywhere: ULog data is packed).
TYPE_CODES = {
    "int8_t": "b", "uint8_t": "B", "int16_t": "h", "uint16_t": "H", "int32_t": "i",
    "uint32_t": "I", "int64_t": "q", "uint64_t": "Q", "float": "f", "double": "d",
    "bool": "?", "char": "c",
}
MSG_TYPES = frozenset(b"BFIMPQADRLCSO")  # known message types; anything else is corruption

_FIELD_RE = re.compile(r"^([a-z0-9_]+)(?:\[(\d+)\])?$")
_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")

_HDR = struct.Struct("<HB")


def _msg(msg_type: bytes, payload: bytes) -> bytes:
    if len(payload) > 0xFFFF:
        raise ValueError(f"ULog message {msg_type!r} payload {len(payload)} B exceeds 65535 B")
    return _HDR.pack(len(payload), msg_type[0]) + payload


def file_header(start_timestamp_us: int) -> bytes:
    return MAGIC + bytes([VERSION]) + struct.pack("<Q", start_timestamp_us)


def flag_bits(compat: int = 0, incompat: int = 0) -> bytes:
    """'B' must be the first message: 8 compat + 8 incompat flag bytes, 3 appended offsets."""
    payload = bytes([compat]) + bytes(7) + bytes([incompat]) + bytes(7) + bytes(24)
    return _msg(b"B", payload)


def parse_fields(spec: str) -> list[tuple[str, int, str]]:
    """'float x;float[4] q' -> [('float', 0, 'x'), ('float', 4, 'q')], checked."""
    out = []
    for part in (p.strip() for p in spec.split(";")):
        if not part:
            continue
        try:
            type_str, name = part.split()
        except ValueError:
            raise ValueError(f"field {part!r}: expected 'type name'") from None
        m = _FIELD_RE.match(type_str)
        if not m or m.group(1) not in TYPE_CODES:
            raise ValueError(f"field {part!r}: unknown type {type_str!r}")
        if not _NAME_RE.match(name):
            raise ValueError(f"field {part!r}: bad name")
        out.append((m.group(1), int(m.group(2) or 0), name))
    return out


def struct_codes(fields: list[tuple[str, int, str]]) -> str:
    return "".join(TYPE_CODES[t] * (n or 1) for t, n, _ in fields)


def format_definition(name: str, fields: list[tuple[str, int, str]]) -> bytes:
    body = "".join(f"{t}[{n}] {f};" if n else f"{t} {f};" for t, n, f in fields)
    return _msg(b"F", f"{name}:{body}".encode())


def _key_value(type_str: str, key: str, value) -> bytes:
    if type_str.startswith("char["):
        raw = value.encode() if isinstance(value, str) else bytes(value)
        type_str = f"char[{len(raw)}]"
    else:
        raw = struct.pack("<" + TYPE_CODES[type_str], value)
    k = f"{type_str} {key}".encode()
    if len(k) > 255:
        raise ValueError(f"ULog key {key!r} too long")
    return bytes([len(k)]) + k + raw


def info_type(value) -> str:
    """The ULog type we use for a Python value in an info message."""
    if isinstance(value, str):
        return "char[]"
    if isinstance(value, bool):
        return "uint8_t"
    if isinstance(value, int):
        return "int32_t" if -2**31 <= value < 2**31 else "int64_t"
    if isinstance(value, float):
        return "double"
    raise TypeError(f"info value {value!r}: use str, int or float (or a (type, value) pair)")


def info(key: str, value, type_str: str | None = None) -> bytes:
    return _msg(b"I", _key_value(type_str or info_type(value), key, value))


def info_multiple(key: str, value: str, continued: bool = False) -> bytes:
    return _msg(b"M", bytes([int(continued)]) + _key_value("char[]", key, value))


def parameter(name: str, value, is_int: bool) -> bytes:
    return _msg(b"P", _key_value("int32_t" if is_int else "float", name, int(value) if is_int else float(value)))


def parameter_default(name: str, value, is_int: bool, default_types: int = 0b11) -> bytes:
    """'Q': bit 0 system default, bit 1 current-configuration default."""
    kv = _key_value("int32_t" if is_int else "float", name, int(value) if is_int else float(value))
    return _msg(b"Q", bytes([default_types]) + kv)


def add_logged(msg_id: int, name: str, multi_id: int = 0) -> bytes:
    return _msg(b"A", struct.pack("<BH", multi_id, msg_id) + name.encode())


def logged_string(level: int, timestamp_us: int, text: str) -> bytes:
    """'L': level is the syslog/MAV_SEVERITY number 0..7, stored as ASCII '0'..'7'."""
    lvl = ord("0") + min(7, max(0, int(level)))
    return _msg(b"L", struct.pack("<BQ", lvl, max(0, int(timestamp_us))) + text.encode("utf-8", "replace"))


def sync() -> bytes:
    return _msg(b"S", SYNC_MAGIC)


def dropout(duration_ms: int) -> bytes:
    return _msg(b"O", struct.pack("<H", min(0xFFFF, max(0, int(duration_ms)))))


def data_struct(msg_id: int, fields: list[tuple[str, int, str]]) -> tuple[struct.Struct, tuple]:
    """A Struct packing a complete 'D' message (header + msg_id + timestamp + fields) and the
    constant prefix (msg_size, 'D', msg_id) to pass before the values."""
    st = struct.Struct("<HBHQ" + struct_codes(fields))
    return st, (st.size - 3, ord("D"), msg_id)
