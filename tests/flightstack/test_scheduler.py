import pytest

from flightstack.bus import Bus
from flightstack.scheduler import Scheduler


class Counter:
    def __init__(self, name, rate_hz, log):
        self.name, self.rate_hz, self.log, self.runs = name, rate_hz, log, 0

    def update(self, now_us):
        self.runs += 1
        self.log.append((self.name, now_us))


def test_rates_honoured_over_one_second():
    log = []
    s = Scheduler()
    mods = [s.add(Counter(n, r, log)) for n, r in (("imu", 250), ("nav", 20), ("cmd", 50), ("fast", 1000))]
    for now in range(0, 1_000_000, 1000):  # 1 kHz ticks over [0, 1 s)
        s.run_until(now)
    assert [m.runs for m in mods] == [250, 20, 50, 1000]
    times = [t for n, t in log if n == "imu"]
    assert all(b - a == 4000 for a, b in zip(times, times[1:]))


def test_data_order_is_registration_order_each_tick():
    log = []
    s = Scheduler()
    for name in ("estimator", "nmpc", "mixer"):
        s.add(Counter(name, 100, log))
    s.run_until(0)
    s.run_until(10_000)
    assert [n for n, _ in log] == ["estimator", "nmpc", "mixer"] * 2


def test_module_sees_data_published_earlier_in_the_same_tick():
    bus = Bus()

    class Producer:
        name, rate_hz = "producer", 100

        def update(self, now_us):
            bus.publish(("value", now_us))

    class Consumer:
        name, rate_hz = "consumer", 100
        seen = []

        def update(self, now_us):
            self.seen.append(bus.latest(tuple))

    s = Scheduler()
    s.add(Producer())
    c = s.add(Consumer())
    s.run_until(0)
    s.run_until(10_000)
    assert c.seen == [("value", 0), ("value", 10_000)]


def test_late_ticks_catch_up_without_bursts_and_profile():
    log = []
    s = Scheduler(profile=True)
    m = s.add(Counter("m", 100, log))
    s.run_until(0)
    s.run_until(55_000)  # 5 periods late: runs once, next one period later
    s.run_until(60_000)
    assert m.runs == 2
    s.run_until(65_000)
    assert m.runs == 3
    b = s.breakdown()["m"]
    assert b["runs"] == 3 and b["cpu_s"] >= 0 and b["rate_hz"] == 100
    assert s.modules == [m]


def test_non_positive_rate_refused():
    with pytest.raises(ValueError, match="rate_hz"):
        Scheduler().add(Counter("bad", -5.0, []))
