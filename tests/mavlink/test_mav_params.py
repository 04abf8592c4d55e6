"""Parameter protocol: the list (sorted, consistent count/index), reads by name and index,
sets echoed on every link, PX4 byte-wise INT32, refusals that change nothing."""
import struct
import time

import pytest

from mavlink.dialect import ParamSetRaw, payload_bytes, text_of
from mavlink.gcs import GcsRefused


def test_full_list_is_consistent(running):
    c = running.client()
    c.connect(5)
    got = c.param_list(timeout_s=10)
    names = running.params.names()
    assert list(got) == names  # sorted as ParamStore.names(), index = position
    assert [v[1] for v in got.values()] == list(range(len(names)))
    for name, (value, _, ptype) in got.items():
        assert value == pytest.approx(running.params.get(name), rel=1e-6)
        assert ptype == running.params.declaration(name).type.value


def test_int32_travels_bytewise(running):
    c = running.client()
    c.connect(5)
    m = c.param_get_raw("CBRK_FLIGHTTERM")
    assert m.param_type == 6
    assert payload_bytes(m, 4) == struct.pack("<i", 121212)  # the int's bytes, not float(121212)
    assert m.param_value != 121212.0
    by_index = running.params.index("CBRK_FLIGHTTERM")
    c.conn.mav.param_request_read_send(1, 1, b"", by_index)
    m2 = c.recv(lambda m: m.get_type() == "PARAM_VALUE" and m.param_index == by_index, 2)
    assert text_of(m2.param_id) == "CBRK_FLIGHTTERM" and m2.param_count == len(running.params)


def test_set_echoes_on_every_link(running):
    gcs, api = running.client(), running.client("api", sysid=245, compid=190)
    gcs.connect(5)
    api.connect(5)
    assert gcs.param_set("SYS_FAILURE_EN", 1) == 1
    assert running.params.get("SYS_FAILURE_EN") == 1
    echo = api.recv(lambda m: m.get_type() == "PARAM_VALUE" and text_of(m.param_id) == "SYS_FAILURE_EN", 2)
    assert echo is not None and api.param_value(echo) == 1  # MAVSDK learns changes this way
    assert gcs.param_set("MIS_TAKEOFF_ALT", 7.5) == 7.5
    assert running.params.get("MIS_TAKEOFF_ALT") == 7.5
    running.params.set("MIS_TAKEOFF_ALT", 9.0)  # a change made inside the stack is broadcast too
    m = gcs.recv(lambda m: m.get_type() == "PARAM_VALUE" and text_of(m.param_id) == "MIS_TAKEOFF_ALT"
                 and m.param_value == 9.0, 2)
    assert m is not None


def test_changed_value_echoed_to_sender_then_sent_on_every_link_a_poll_later(harness):
    """PX4: the echo in the same pass as the PARAM_SET, to the sender only; the change on
    every link on a later pass (send_untransmitted). MAVSDK's Failure plugin needs the second."""
    gcs, api = harness.client(), harness.client("api", sysid=245, compid=190)

    def values(c, wait_s):
        got = []
        while (m := c.recv(lambda m: m.get_type() == "PARAM_VALUE" and text_of(m.param_id) == "SYS_FAILURE_EN",
                           wait_s)) is not None:
            got.append(c.param_value(m))
            wait_s = 0.2
        return got
    for c in (gcs, api):  # a udpin client can write once it has heard the vehicle
        while c.recv(lambda m: m.get_type() == "HEARTBEAT", 0.05) is None:
            harness.step()
    api.conn.mav.send(ParamSetRaw(1, 1, b"SYS_FAILURE_EN", struct.pack("<i", 1), 6))
    for _ in range(300):  # poll until the poll that handles the set, and not one poll more
        harness.step()
        if harness.params.get("SYS_FAILURE_EN") == 1:
            break
        time.sleep(0.01)
    assert harness.params.get("SYS_FAILURE_EN") == 1
    assert values(api, 1.0) == [1]  # the echo, in the poll that handled the set
    assert values(gcs, 0.3) == []  # nothing on the other link yet
    harness.step()
    assert values(api, 1.0) == [1] and values(gcs, 1.0) == [1]  # the next poll: every link


def test_out_of_range_is_refused_and_echoed_unchanged(running):
    c = running.client()
    c.connect(5)
    with pytest.raises(GcsRefused, match=r"SYS_FAILURE_EN = 7 refused.*outside \[0, 1\]"):
        c.param_set("SYS_FAILURE_EN", 7)
    assert running.params.get("SYS_FAILURE_EN") == 0
    with pytest.raises(GcsRefused, match="MIS_TAKEOFF_ALT"):
        c.param_set("MIS_TAKEOFF_ALT", 1000.0)
    assert running.params.get("MIS_TAKEOFF_ALT") == running.params.declaration("MIS_TAKEOFF_ALT").default


def test_unknown_name_gets_statustext_and_no_echo(running):
    c = running.client()
    c.connect(5)
    c.conn.mav.send(ParamSetRaw(1, 1, b"NO_SUCH_PARAM", struct.pack("<f", 1.0), 9))
    st = c.recv(lambda m: m.get_type() in ("STATUSTEXT", "PARAM_VALUE") and
                (m.get_type() == "PARAM_VALUE" or "unknown param" in m.text), 2)
    assert st.get_type() == "STATUSTEXT" and "NO_SUCH_PARAM" in st.text
    assert c.recv(lambda m: m.get_type() == "PARAM_VALUE" and text_of(m.param_id) == "NO_SUCH_PARAM", 0.5) is None


def test_c_cast_int_from_plain_pymavlink(running):
    """`param_set_send(name, 1.0)` without byte-wise encoding is understood (courtesy)."""
    c = running.client()
    c.connect(5)
    c.conn.mav.param_set_send(1, 1, b"SYS_FAILURE_EN", 1.0, 9)
    assert running.run_until(lambda: running.params.get("SYS_FAILURE_EN") == 1, 30)


def test_back_to_back_sets_are_not_mistaken_for_refusals(running):
    """Each change is heard once more on every link a little after its echo; a client setting the
    same parameter again at once may read that late copy first. It is not a refusal."""
    c = running.client()
    c.connect(5)
    for value in (3.5, 2.5, 4.0, 2.0, 3.0, 2.5):
        assert c.param_set("MIS_TAKEOFF_ALT", value) == value
        assert c.param_get("MIS_TAKEOFF_ALT") == value
        with pytest.raises(GcsRefused):
            c.param_set("MIS_TAKEOFF_ALT", -5.0)
    assert running.params.get("MIS_TAKEOFF_ALT") == 2.5
