"""An in-process publish/subscribe bus, like uORB: latest value per topic type plus queues.

    bus = Bus()
    sub = bus.subscribe(SensorImu)          # queued subscription (deque, bounded)
    bus.publish(SensorImu(...))
    for msg in sub.drain(): ...             # every message since the last drain
    bus.latest(VehicleState)                # newest value or None

The bus also keeps an optional tap (a callable) that sees every publication: the logger.
"""
from __future__ import annotations

from collections import deque
from typing import Callable, Generic, TypeVar

T = TypeVar("T")


class Subscription(Generic[T]):
    def __init__(self, topic: type[T], maxlen: int):
        self.topic = topic
        self._queue: deque[T] = deque(maxlen=maxlen)

    def drain(self) -> list[T]:
        """Every message since the last drain, oldest first (a list: most drains at 250 Hz
        take one message or none, where a generator cost more than the copy)."""
        q = self._queue
        if not q:
            return []
        items = list(q)
        q.clear()
        return items

    def __len__(self) -> int:
        return len(self._queue)


class Bus:
    def __init__(self) -> None:
        self._latest: dict[type, object] = {}
        self._subs: dict[type, list[Subscription]] = {}
        self.taps: list[Callable[[object], None]] = []

    def publish(self, msg: object) -> None:
        t = type(msg)
        self._latest[t] = msg
        for sub in self._subs.get(t, ()):
            sub._queue.append(msg)
        for tap in self.taps:
            tap(msg)

    def latest(self, topic: type[T]) -> T | None:
        return self._latest.get(topic)  # type: ignore[return-value]

    def subscribe(self, topic: type[T], maxlen: int = 64) -> Subscription[T]:
        sub: Subscription[T] = Subscription(topic, maxlen)
        self._subs.setdefault(topic, []).append(sub)
        return sub
