"""Stream plumbing: the per-poll telemetry context, the stream base class, and the per-link
stream table (rates from simulated time, SET_MESSAGE_INTERVAL, on-change sends).

A stream builds one message type (or a few messages of one type) from the latest topics.
Like PX4's streams it sends only when its source topic has a new sample since the last
send (`source`); otherwise it retries on the next poll without losing its slot.
"""
from __future__ import annotations

import math

from flightstack.lib.geo import LocalProjection
from flightstack.topics import HomePosition

UNLIMITED = math.inf  # PX4's unlimited_rate: every new sample (bounded by the poll rate)


def clamp_int(v, lo: int, hi: int, default: int = 0) -> int:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return default
    if not math.isfinite(f):
        return default
    return int(max(lo, min(hi, round(f))))


def finite(v, default: float = math.nan) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return default
    return f if math.isfinite(f) else default


class TelemetryContext:
    """What streams read: the bus, params, the time of this poll, and derived helpers."""

    def __init__(self, bus, params, sysid: int, compid: int = 1):
        self.bus, self.params = bus, params
        self.sysid, self.compid = sysid, compid
        self.now_us = 0
        self.wall_us = None  # the edge's wall clock at this poll (HEARTBEAT keeps >= 1 Hz of it)
        self.missions: dict = {}  # endpoint's copy of the last accepted plan per type
        self.mission_result = None
        self.reached_events: list[int] = []  # seq reached since the last poll
        self._proj_key = None
        self._proj = LocalProjection()
        self._origin = (0.0, 0.0, 0.0)

    @property
    def time_boot_ms(self) -> int:
        return (self.now_us // 1000) & 0xFFFFFFFF

    def latest(self, topic):
        return self.bus.latest(topic)

    def home(self) -> HomePosition | None:
        h = self.bus.latest(HomePosition)
        return h if h is not None and h.valid else None

    def _projection(self):
        h = self.home()
        key = None if h is None else (h.lat_deg, h.lon_deg, h.alt_m, tuple(h.p_N))
        if key != self._proj_key:
            self._proj_key = key
            if h is None:
                self._proj, self._origin = LocalProjection(), (0.0, 0.0, 0.0)
            else:  # home's lat/lon sits at home's p_N: project relative to it
                self._proj = LocalProjection(h.lat_deg, h.lon_deg, h.alt_m)
                self._origin = tuple(float(v) for v in h.p_N)
        return self._proj, self._origin

    def geo(self, p_N) -> tuple[float, float, float]:
        """(lat_deg, lon_deg, alt_m AMSL) of a local NED position."""
        proj, o = self._projection()
        return proj.to_geo(float(p_N[0]) - o[0], float(p_N[1]) - o[1], float(p_N[2]) - o[2])

    def home_alt(self) -> float:
        h = self.home()
        if h is not None:
            return float(h.alt_m)
        return LocalProjection().ref_alt_m

    def mav_type(self) -> int:
        try:
            return int(self.params.get("MAV_TYPE"))
        except Exception:
            return 2


class Stream:
    """One outgoing message type. Subclasses set `name`, `msg_id`, optionally `source`
    (a topic type gating sends on new samples) and implement `make(ctx)`."""

    name = ""
    msg_id = -1
    source = None

    def __init__(self) -> None:
        self._last_stamp = None

    def build(self, ctx: TelemetryContext, force: bool = False):
        if self.source is not None:
            sample = ctx.latest(self.source)
            if sample is None:
                return None
            stamp = sample.timestamp_us
            if not force and stamp == self._last_stamp:
                return None
            out = self.make(ctx)
            if out is not None:
                self._last_stamp = stamp
            return out
        return self.make(ctx)

    def make(self, ctx: TelemetryContext):  # pragma: no cover - abstract
        raise NotImplementedError

    def urgent(self, ctx: TelemetryContext) -> bool:
        """True to send now, whatever the interval (on-change messages)."""
        return False


class _Entry:
    __slots__ = ("stream", "default_hz", "rate_hz", "next_us")

    def __init__(self, stream: Stream, hz: float):
        self.stream, self.default_hz, self.rate_hz, self.next_us = stream, hz, hz, 0


class StreamTable:
    """The streams of one link: rates in simulated time, settable per message id."""

    def __init__(self, streams: list[Stream], rates: dict[str, float], const: tuple[str, ...] = ("HEARTBEAT",)):
        self._entries: dict[int, _Entry] = {}
        self._const = {s.msg_id for s in streams if s.name in const}
        for s in streams:
            self._entries[s.msg_id] = _Entry(s, float(rates.get(s.name, 0.0)))

    def stream(self, msg_id: int) -> Stream | None:
        e = self._entries.get(msg_id)
        return e.stream if e else None

    def set_interval(self, msg_id: int, interval_us: float) -> str:
        """SET_MESSAGE_INTERVAL: -1 off, 0 default, > 0 interval. Returns 'ok', 'unknown'
        or 'fixed' (HEARTBEAT stays at a constant 1 Hz)."""
        e = self._entries.get(msg_id)
        if e is None:
            return "unknown"
        if msg_id in self._const:
            return "fixed"
        if interval_us < 0:
            e.rate_hz = 0.0
        elif interval_us == 0:
            e.rate_hz = e.default_hz
        else:
            e.rate_hz = 1e6 / interval_us
        e.next_us = 0
        return "ok"

    def interval_us(self, msg_id: int) -> int:
        """MESSAGE_INTERVAL semantics: -1 disabled, 0 not available, else the interval."""
        e = self._entries.get(msg_id)
        if e is None:
            return 0
        if e.rate_hz <= 0:
            return -1
        return 1 if math.isinf(e.rate_hz) else int(round(1e6 / e.rate_hz))

    def rates(self) -> dict[str, float]:
        return {e.stream.name: e.rate_hz for e in self._entries.values()}

    def due(self, ctx: TelemetryContext, on_error=None):
        """Messages to send at ctx.now_us."""
        now = ctx.now_us
        out = []
        for e in self._entries.values():
            try:
                urgent = e.stream.urgent(ctx)
                if not urgent and (e.rate_hz <= 0 or now < e.next_us):
                    continue
                msgs = e.stream.build(ctx, force=urgent)
            except Exception as exc:  # one bad value must never stop the other streams
                if on_error:
                    on_error(e.stream.name, exc)
                continue
            if msgs is None:
                continue
            if math.isinf(e.rate_hz) or e.rate_hz <= 0:
                e.next_us = now
            else:
                interval = int(round(1e6 / e.rate_hz))
                e.next_us = e.next_us + interval if not urgent else now + interval
                if e.next_us <= now:
                    e.next_us = now + interval
            if isinstance(msgs, list):
                out.extend(msgs)
            else:
                out.append(msgs)
        return out
