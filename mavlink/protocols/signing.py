"""MAVLink 2 message signing policy (pure: bytes and timestamps in, verdicts out).

When a key is set, an inbound frame is accepted only if it carries a valid signature whose
timestamp is newer than the last one seen on its stream (link_id, sysid, compid), or if it
is on PX4's unsigned allow-list (RADIO_STATUS, ADSB_VEHICLE, COLLISION). A new stream whose
timestamp is more than a minute behind ours is refused (replay protection, as the spec).
The signature is checked before any timestamp is recorded, so a forged frame cannot move a
stream's clock. Timestamps are in the spec's units: 10 us since 2015-01-01 00:00 UTC.
"""
from __future__ import annotations

import hashlib
import hmac
import os
import struct
from dataclasses import dataclass, field

from mavlink.dialect import UNSIGNED_ALLOWED

SIGNED_FLAG = 0x01
SIGNATURE_LEN = 13
EPOCH_2015_S = 1420070400
NEW_STREAM_SLACK = 60 * 100_000  # one minute in 10 us units


def timestamp_from_unix(t_s: float) -> int:
    return max(0, int((t_s - EPOCH_2015_S) * 100_000))


def key_record(key: bytes | None, timestamp: int) -> bytes:
    """PX4's 40-byte key file: key, then the timestamp (uint64 little-endian); all zero = off."""
    return (key or bytes(32)) + int(timestamp if key else 0).to_bytes(8, "little")


def key_file_path(signing_key) -> str | None:
    """The file a `--signing-key` names (where SETUP_SIGNING also stores a new key), or None
    when it is a key itself (bytes, or 64 hex characters that are not a file's name)."""
    if not isinstance(signing_key, str):
        return None
    try:
        if len(bytes.fromhex(signing_key)) == 32 and not os.path.exists(signing_key):
            return None
    except ValueError:
        pass
    return signing_key


def store_key_file(path: str, key: bytes | None, timestamp: int) -> bool:
    """Key and timestamp to the key file, atomically (temp file, fsync, rename); False if
    the file system refused."""
    tmp = path + ".tmp"
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "wb") as f:
            f.write(key_record(key, timestamp))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
        return True
    except OSError:
        return False


def load_key_file(path: str) -> tuple[bytes | None, int]:
    """(key, timestamp) from a key file; (None, 0) if it does not exist yet or holds the
    all-zero 'signing off' record. Any other content as load_key (ValueError if unusable)."""
    if not os.path.exists(path):
        return None, 0
    with open(path, "rb") as f:
        raw = f.read()
    if len(raw) == 40:
        key, ts = raw[:32], int.from_bytes(raw[32:], "little")
        return (None, 0) if not any(key) and ts == 0 else (key, ts)
    return load_key(path), 0


def load_key(source) -> bytes:
    """A 32-byte key from bytes, a hex string, or a file (32 raw bytes, PX4's 40-byte
    .secret = key + timestamp, 64 hex characters, or a passphrase hashed with SHA-256 as
    MAVProxy's `signing setup` does)."""
    if isinstance(source, (bytes, bytearray)):
        raw = bytes(source)
        if len(raw) in (32, 40):
            return raw[:32]
        raise ValueError(f"signing key must be 32 bytes, got {len(raw)}")
    text = str(source)
    if os.path.exists(text):
        with open(text, "rb") as f:
            raw = f.read()
        if len(raw) in (32, 40):
            return raw[:32]
        stripped = raw.strip()
        try:
            key = bytes.fromhex(stripped.decode("ascii"))
            if len(key) == 32:
                return key
        except (UnicodeDecodeError, ValueError):
            pass
        if not stripped:
            raise ValueError(f"signing key file {text} is empty")
        return hashlib.sha256(stripped).digest()
    try:
        key = bytes.fromhex(text)
        if len(key) == 32:
            return key
    except ValueError:
        pass
    raise ValueError(f"signing key {text!r} is neither a file nor 64 hex characters")


@dataclass
class SigningState:
    key: bytes | None = None
    timestamp: int = 0  # our clock: max(wall clock, newest accepted timestamp)
    streams: dict = field(default_factory=dict)
    counters: dict = field(default_factory=lambda: {"accepted_signed": 0, "accepted_unsigned_allowed": 0,
                                                    "rejected_unsigned": 0, "rejected_bad_signature": 0,
                                                    "rejected_old_timestamp": 0})

    @property
    def enabled(self) -> bool:
        return self.key is not None

    def set_key(self, key: bytes | None, timestamp: int = 0) -> None:
        """SETUP_SIGNING: an all-zero key with timestamp 0 switches signing off."""
        if key is not None and (not any(key) and timestamp == 0):
            key = None
        self.key = bytes(key) if key is not None else None
        self.streams.clear()
        self.timestamp = max(self.timestamp, int(timestamp))

    def advance_clock(self, now_ts: int) -> None:
        self.timestamp = max(self.timestamp, int(now_ts))

    def check(self, frame: bytes, msg_id: int, src_system: int, src_component: int) -> str | None:
        """None to accept the frame, else the counter name of the reason to drop it."""
        if self.key is None:
            return None
        signed = len(frame) > SIGNATURE_LEN and frame[0] == 0xFD and (frame[2] & SIGNED_FLAG)
        if not signed:
            if msg_id in UNSIGNED_ALLOWED:
                self.counters["accepted_unsigned_allowed"] += 1
                return None
            self.counters["rejected_unsigned"] += 1
            return "rejected_unsigned"
        link_id = frame[-13]
        tlow, thigh = struct.unpack("<IH", frame[-12:-6])
        ts = tlow | (thigh << 32)
        expected = hashlib.sha256(self.key + frame[:-6]).digest()[:6]
        if not hmac.compare_digest(expected, frame[-6:]):
            self.counters["rejected_bad_signature"] += 1
            return "rejected_bad_signature"
        stream = (link_id, src_system, src_component)
        last = self.streams.get(stream)
        if (last is not None and ts <= last) or (last is None and ts + NEW_STREAM_SLACK < self.timestamp):
            self.counters["rejected_old_timestamp"] += 1
            return "rejected_old_timestamp"
        self.streams[stream] = ts
        self.timestamp = max(self.timestamp, ts)
        self.counters["accepted_signed"] += 1
        return None
