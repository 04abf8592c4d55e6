"""Mission protocol against real UDP + pymavlink: round trips for MISSION, FENCE and RALLY,
upload through a lossy ground link, clean failure when the link dies, validation refusals,
and MISSION_CURRENT / MISSION_ITEM_REACHED."""
import struct

import numpy as np

from flightstack.topics import Mission, MissionItem, MissionResult
from mavlink.dialect import payload_bytes
from mavlink.protocols.mission import mission_crc

from mav_harness import FENCE, LAT, LON, RALLY, square


def fields(it):
    return (it.seq, it.frame, it.command, it.param1, it.param2, it.param3, str(it.param4), it.x, it.y, it.z,
            it.autocontinue, it.mission_type)


def stored(h, mission_type):
    return h.ep._missions.get(mission_type)


def test_round_trip_all_types(running):
    c = running.client(sysid=245, compid=190)
    c.connect(5)
    plans = {0: square(6), 1: FENCE, 2: RALLY}
    for mt, items in plans.items():
        assert c.upload(items, mt) == 0
    latest = {}
    for m in running.stack.bus.subscribe(Mission).drain():
        latest[m.mission_type] = m
    for mt, items in plans.items():
        m = stored(running, mt)
        assert m is not None and [fields(i) for i in m.items] == [fields(i) for i in items]
        assert m.mission_id == mission_crc(m.items) != 0
        back = c.download(mt)
        assert [fields(i) for i in back] == [fields(i) for i in items], f"type {mt}"
    assert [i.current for i in c.download(0)] == [1, 0, 0, 0, 0, 0, 0]  # current item is seq 0


def test_upload_survives_20_percent_loss(running):
    c = running.client(loss=0.2, rng=np.random.default_rng(7), timeout_s=0.5, retries=8)
    c.connect(5)
    items = square(30)
    assert c.upload(items, 0) == 0
    assert c.lossy.dropped >= 3  # the link really lost packets
    assert [fields(i) for i in stored(running, 0).items] == [fields(i) for i in items]


def test_link_death_mid_transfer_fails_cleanly(harness):
    h = harness
    old = Mission(0, 0, tuple(square(2)), 99)
    h.bus.publish(old)
    c = h.client(sysid=255, compid=190)
    h.step(105)
    c.connect(2)
    sub = h.bus.subscribe(Mission)
    c.conn.mav.mission_count_send(1, 1, 10, 0)
    items = square(9)
    answered = 0
    for _ in range(100):
        h.step()
        m = c.recv(lambda m: m.get_type() == "MISSION_REQUEST_INT", 0.02)
        if m is not None and answered < 3:
            it = items[m.seq]
            c.conn.mav.mission_item_int_send(1, 1, m.seq, it.frame, it.command, 0, 1, 0, 0, 0, 0, it.x, it.y,
                                             it.z, 0)
            answered += 1
        if answered == 3:
            break
    # the ground station goes silent; the vehicle re-requests item 3 every 250 ms, then gives up at 5 s
    requests, ack, texts = [], None, []
    for _ in range(560):
        h.step()
        while (m := c.conn.recv_match(blocking=False)) is not None:
            if m.get_type() == "MISSION_REQUEST_INT":
                requests.append(m.seq)
            elif m.get_type() == "MISSION_ACK":
                ack = m
            elif m.get_type() == "STATUSTEXT":
                texts.append(m.text)
    assert set(requests) == {3} and 15 <= len(requests) <= 21
    assert ack is not None and ack.type == 15 and (ack.target_system, ack.target_component) == (255, 190)
    assert any("nothing stored" in t for t in texts)
    assert len(sub) == 0 and stored(h, 0) is old  # the active mission is untouched


def test_refused_upload_stores_nothing(running):
    c = running.client()
    c.connect(5)
    assert c.upload(square(2), 0) == 0
    before = stored(running, 0)
    bad = square(3)
    bad[2] = MissionItem(seq=2, frame=6, command=16, x=95 * 10**7, y=LON, z=10)  # latitude 95 deg
    import pytest
    from mavlink.gcs import GcsRefused
    with pytest.raises(GcsRefused) as e:
        c.upload(bad, 0)
    assert e.value.result != 0 and "Mission rejected" in str(e.value) and "2" in str(e.value)
    assert stored(running, 0) is before


def test_float_items_and_float_requests(running):
    """MAVProxy with wp_use_mission_int off sends float MISSION_ITEM; old clients request
    with float MISSION_REQUEST: both work, answers are ITEM_INT."""
    c = running.client()
    c.connect(5)
    mav = c.conn.mav
    mav.mission_count_send(1, 1, 2, 0)
    kinds = []
    for _ in range(2):
        m = c.recv(lambda m: m.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST"), 2)
        kinds.append(m.get_type())
        mav.mission_item_send(1, 1, m.seq, 6, 16, int(m.seq == 0), 1, 0, 0, 0, float("nan"),
                              47.3977420 + 0.0001 * m.seq, 8.5455940, 12.5, 0)
    ack = c.recv(lambda m: m.get_type() == "MISSION_ACK", 2)
    assert ack.type == 0
    assert kinds == ["MISSION_REQUEST_INT", "MISSION_REQUEST"]  # PX4 switches to float on a float item
    xs = [i.x for i in stored(running, 0).items]  # float32 degrees: ~1e-6 deg resolution
    assert abs(xs[0] - LAT) <= 20 and abs(xs[1] - (LAT + 1000)) <= 20
    mav.mission_request_list_send(1, 1, 0)
    assert c.recv(lambda m: m.get_type() == "MISSION_COUNT", 2).count == 2
    mav.mission_request_send(1, 1, 1, 0)
    it = c.recv(lambda m: m.get_type() == "MISSION_ITEM_INT", 2)
    assert (it.seq, it.x, it.z) == (1, xs[1], 12.5)
    mav.mission_ack_send(1, 1, 0, 0)


def test_clear_all_and_busy(running):
    a = running.client()
    b = running.client(out=True, sysid=245, compid=190)  # a second GCS on the same link
    a.connect(5)
    b.connect(5)
    for mt, items in ((0, square(2)), (1, FENCE), (2, RALLY)):
        assert a.upload(items, mt) == 0
    # an upload in progress from a refuses a different GCS's upload
    a.conn.mav.mission_count_send(1, 1, 3, 0)
    assert a.recv(lambda m: m.get_type() == "MISSION_REQUEST_INT", 2) is not None
    b.conn.mav.mission_count_send(1, 1, 2, 0)
    busy = b.recv(lambda m: m.get_type() == "MISSION_ACK", 2)
    assert busy.type == 1  # MAV_MISSION_ERROR
    assert b.recv(lambda m: m.get_type() == "STATUSTEXT" and "busy" in m.text, 2) is not None
    a.conn.mav.mission_ack_send(1, 1, 15, 0)  # a cancels (MAVSDK's cancel)
    assert a.clear(255) == 0
    assert all(len(stored(running, mt).items) == 0 for mt in (0, 1, 2))
    assert c_download_all_empty(a)


def c_download_all_empty(c):
    return all(c.download(mt) == [] for mt in (0, 1, 2))


def _mission_current(c, pred, timeout=2.0):
    m = c.recv(lambda m: m.get_type() == "MISSION_CURRENT" and pred(m), timeout)
    if m is None:
        return None
    mission_id, fence_id, rally_id = struct.unpack("<III", payload_bytes(m, 18)[6:18])
    return m, mission_id, fence_id, rally_id


def test_mission_current_and_item_reached(running):
    c = running.client()
    c.connect(5)
    r = _mission_current(c, lambda m: True)
    assert (r[0].seq, r[0].total, r[0].mission_state) == (0, 0, 1)  # NO_MISSION
    items = square(3)
    assert c.upload(items, 0) == 0
    crc = stored(running, 0).mission_id
    r = _mission_current(c, lambda m: m.total == 4)
    assert r[0].mission_state == 2 and r[1] == crc  # NOT_STARTED, mission_id = the plan's CRC32
    t = running.now_us
    running.bus.publish(MissionResult(t, seq_current=1, seq_total=4, seq_reached=0, mission_state=3, mission_id=crc))
    running.bus.publish(MissionResult(t, seq_current=2, seq_total=4, seq_reached=1, mission_state=3, mission_id=crc))
    reached = []
    end_cur = None
    for _ in range(200):
        m = c.recv(lambda m: m.get_type() in ("MISSION_ITEM_REACHED", "MISSION_CURRENT"), 0.05)
        if m is None:
            continue
        if m.get_type() == "MISSION_ITEM_REACHED":
            reached.append(m.seq)
        elif m.seq == 2:
            end_cur = m
        if len(reached) >= 3 and end_cur is not None:
            break
    assert reached[:2] == [0, 1] and reached[2] == 1  # each reached item, then the last one repeated
    assert end_cur.mission_state == 3 and end_cur.total == 4
