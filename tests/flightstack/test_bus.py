import numpy as np

from flightstack.bus import Bus
from flightstack.topics import SensorBaro, SensorImu


def imu(t):
    return SensorImu(t, t, np.zeros(3), np.zeros(3))


def test_latest_and_queued_subscriptions():
    bus = Bus()
    assert bus.latest(SensorImu) is None
    early = bus.subscribe(SensorImu)
    for t in range(5):
        bus.publish(imu(t))
    late = bus.subscribe(SensorImu)
    bus.publish(imu(5))
    assert bus.latest(SensorImu).timestamp_us == 5
    assert [m.timestamp_us for m in early.drain()] == [0, 1, 2, 3, 4, 5]
    assert [m.timestamp_us for m in late.drain()] == [5]
    assert len(early) == 0 and list(early.drain()) == []


def test_topics_are_separate_and_queues_bounded():
    bus = Bus()
    small = bus.subscribe(SensorImu, maxlen=3)
    baro = bus.subscribe(SensorBaro)
    for t in range(10):
        bus.publish(imu(t))
    assert [m.timestamp_us for m in small.drain()] == [7, 8, 9]  # oldest dropped
    assert len(baro) == 0 and bus.latest(SensorBaro) is None


def test_tap_sees_every_publication_in_order():
    bus = Bus()
    seen = []
    bus.taps.append(lambda m: seen.append((type(m).__name__, m.timestamp_us)))
    bus.publish(imu(1))
    bus.publish(SensorBaro(2, 2, 488.0))
    assert seen == [("SensorImu", 1), ("SensorBaro", 2)]
