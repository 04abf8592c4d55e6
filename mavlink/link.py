"""UDP links: the only code here that touches sockets or pymavlink's connection layer.

Vehicle side (`UdpLink`): binds the local port, sends to the configured remote port and to
whoever writes to it (PX4 SITL: GCS 18570 -> 14550, API 14580 -> 14540). A daemon thread
receives datagrams and parses them into pymavlink messages, which it only queues; the
simulation thread drains the queue in `MavlinkEndpoint.poll()` and sends with non-blocking
`sendto`, so network I/O never blocks the simulation.

GCS side (`open_client`): a pymavlink `mavutil` connection in MAVLink 2, for mavlink/gcs.py.
"""
from __future__ import annotations

import errno
import os
import select
import socket
import threading
import time
from collections import deque
from dataclasses import dataclass

from mavlink.dialect import WIRE

HEADER_LEN_V1 = 6


@dataclass(frozen=True)
class LinkConfig:
    name: str
    bind_port: int
    remote_port: int
    bind_host: str = "127.0.0.1"
    remote_host: str = "127.0.0.1"
    link_id: int = 0  # MAVLink 2 signing link id
    mode: str = "normal"  # PX4 mavlink mode: normal (GCS) or onboard (API): picks the stream rates


PORT_OFFSET_ENV = "M4_MAVLINK_PORT_OFFSET"


_CLAIMED: dict[int, object] = {}  # offset -> its lock file, held open for this process's life
# A forked child (campaign workers) claims its own: its parent's claims stay the parent's.
if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_CLAIMED.clear)


def _claim_offset(off: int) -> bool:
    """Whether this process may use offset `off`: an exclusive flock no other process holds.
    A SITL binds its ports only after its start-up, so a bind check alone lets two processes
    (test workers, campaigns) pick the same block; the lock closes that gap, and the kernel
    drops it when the process exits, however it exits."""
    if off in _CLAIMED:
        return True
    try:
        import fcntl
        import tempfile
        d = os.path.join(tempfile.gettempdir(), "m4-port-offsets")
        os.makedirs(d, exist_ok=True)
        f = open(os.path.join(d, f"{off}.lock"), "a")
    except (ImportError, OSError):
        return True  # no flock here (or no writable temp dir): the bind check alone decides
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.close()
        return False
    _CLAIMED[off] = f
    return True


def free_port_offset(first: int = 1000, step: int = 100, tries: int = 90, salt: int = 0) -> int:
    """A $M4_MAVLINK_PORT_OFFSET whose SITL ports (and a GCS's listeners) are all free now and
    claimed by no other process, for running several SITLs side by side (tests, campaigns).
    Within one process the bind check alone decides, so an offset is used again once free.
    90 blocks from 4000 still end below 32768, where the kernel's ephemeral ports begin."""
    import socket as _socket
    for k in range(tries):
        off = first + step * ((salt + k) % tries)
        socks = []
        try:
            for port in (18570, 14580, 14550, 14540, 14560):
                s = _socket.socket(_socket.AF_INET, _socket.SOCK_DGRAM)
                socks.append(s)
                s.bind(("127.0.0.1", port + off))
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
        if _claim_offset(off):
            return off
    raise RuntimeError("no free block of UDP ports for a SITL")


def default_link_config(name: str, instance: int = 0, port_offset: int | None = None) -> LinkConfig:
    """PX4 SITL's ports for vehicle instance i (px4-rc.mavlink): GCS 18570+i -> 14550,
    API 14580+i -> 14540+i. $M4_MAVLINK_PORT_OFFSET (default 0) shifts all four ports,
    remote ones included, so several SITLs on one machine (tests, users) never cross-talk."""
    off = int(os.environ.get(PORT_OFFSET_ENV, "0") or 0) if port_offset is None else port_offset
    if name == "gcs":
        return LinkConfig("gcs", 18570 + instance + off, 14550 + off, link_id=0, mode="normal")
    if name == "api":
        return LinkConfig("api", 14580 + instance + off, min(14540 + instance, 14549) + off, link_id=1,
                          mode="onboard")
    raise ValueError(f"unknown link {name!r}: use 'gcs', 'api' or a LinkConfig")


class UdpLink:
    """One vehicle-side UDP link. Thread-safe between its receive thread and one poller."""

    PARTNER_TIMEOUT_S = 30.0  # wall clock: stop streaming to a client silent this long
    MAX_PARTNERS = 8
    QUEUE_MAX = 50000

    def __init__(self, config: LinkConfig):
        self.config = config
        self.name = config.name
        self.remote = (config.remote_host, config.remote_port)
        self._partners: dict[tuple[str, int], float] = {}
        self._queue: deque = deque()
        self._sock: socket.socket | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self.counters = {"rx_datagrams": 0, "rx_bytes": 0, "rx_frames": 0, "rx_bad": 0,
                         "rx_truncated": 0, "rx_queue_overflow": 0, "rx_parse_errors": 0,
                         "tx_messages": 0, "tx_bytes": 0, "tx_dropped": 0, "tx_errors": 0}

    # ---- lifecycle ----------------------------------------------------------------------
    def start(self) -> None:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
            s.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
            s.bind((self.config.bind_host, self.config.bind_port))
        except OSError as e:
            s.close()
            hint = " (is another m4 sitl or PX4 SITL running?)" if e.errno == errno.EADDRINUSE else ""
            raise OSError(e.errno, f"MAVLink {self.name} link: cannot bind UDP "
                                   f"{self.config.bind_host}:{self.config.bind_port}: {e.strerror}{hint}") from None
        s.setblocking(False)
        self._sock = s
        self._stop.clear()
        self._thread = threading.Thread(target=self._receive_loop, name=f"mavlink-rx-{self.name}",
                                        daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    @property
    def local_port(self) -> int:
        return self._sock.getsockname()[1] if self._sock else self.config.bind_port

    # ---- receiving (thread) -------------------------------------------------------------
    def _receive_loop(self) -> None:
        parser = WIRE(None, 0, 0)
        parser.robust_parsing = True
        sock = self._sock
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([sock], [], [], 0.1)
            except (OSError, ValueError):
                return
            if not ready:
                continue
            for _ in range(256):  # drain what is there, then re-check the stop flag
                try:
                    data, addr = sock.recvfrom(65535)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:
                    break  # ICMP errors on some kernels; nothing to do
                self._ingest(parser, data, addr)

    def _ingest(self, parser, data: bytes, addr) -> None:
        c = self.counters
        c["rx_bytes"] += len(data)
        # Each datagram parses on its own: a truncated frame never poisons the next one.
        parser.buf = bytearray()
        parser.buf_index = 0
        parser.expected_length = HEADER_LEN_V1 + 2
        parser.have_prefix_error = False
        try:
            msgs = parser.parse_buffer(data) or []
        except Exception as e:  # pymavlink raises a few non-MAVError types on odd input
            c["rx_parse_errors"] += 1
            self._push(("bad", f"parse error: {type(e).__name__}", addr))
            msgs = None
        for m in msgs or ():
            if m.get_type() == "BAD_DATA":
                self._push(("bad", str(getattr(m, "reason", "bad data")), addr))
                c["rx_bad"] += 1
            else:
                self._push(("msg", m, addr))
                c["rx_frames"] += 1
        if msgs is not None and parser.buf_len() > 0:
            c["rx_truncated"] += 1
            self._push(("bad", "truncated frame", addr))
        c["rx_datagrams"] += 1  # last: once counted, everything from it is queued

    def _push(self, item) -> None:
        if len(self._queue) >= self.QUEUE_MAX:
            self.counters["rx_queue_overflow"] += 1
            return
        self._queue.append(item)

    # ---- poller side --------------------------------------------------------------------
    def drain(self, max_items: int) -> list:
        out = []
        q = self._queue
        while q and len(out) < max_items:
            out.append(q.popleft())
        return out

    def pending(self) -> int:
        return len(self._queue)

    def pending_of(self, msg_type: str) -> int:
        """Queued messages of one type (tests, diagnostics)."""
        return sum(1 for item in list(self._queue) if item[0] == "msg" and item[1].get_type() == msg_type)

    def peek(self):
        """The oldest queued item without taking it (None when empty)."""
        q = self._queue
        return q[0] if q else None

    def note_partner(self, addr) -> None:
        """A sender of a valid, accepted message: it gets our streams from now on."""
        if addr == self.remote:
            return
        p = self._partners
        p[addr] = time.monotonic()
        if len(p) > self.MAX_PARTNERS:
            del p[min(p, key=p.get)]

    def destinations(self) -> list[tuple[str, int]]:
        now = time.monotonic()
        stale = [a for a, t in self._partners.items() if now - t > self.PARTNER_TIMEOUT_S]
        for a in stale:
            del self._partners[a]
        return [self.remote, *self._partners]

    def send(self, buf: bytes, addr=None) -> None:
        """Non-blocking send to one address, or to every destination when addr is None."""
        if self._sock is None:
            return
        for a in ([addr] if addr is not None else self.destinations()):
            try:
                self._sock.sendto(buf, a)
                self.counters["tx_messages"] += 1
                self.counters["tx_bytes"] += len(buf)
            except (BlockingIOError, InterruptedError):
                self.counters["tx_dropped"] += 1
            except OSError:
                self.counters["tx_errors"] += 1


# ---------------------------------------------------------------------------------------
# GCS side
# ---------------------------------------------------------------------------------------
def _mavutil():
    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil

    if getattr(mavutil.mavlink, "WIRE_PROTOCOL_VERSION", "1.0") != "2.0":
        mavutil.set_dialect(mavutil.current_dialect)  # re-import the v2.0 build
    return mavutil


def open_client(url: str, source_system: int = 255, source_component: int = 190):
    """A pymavlink connection (udpin:/udpout:/udp:/tcp:/serial) speaking MAVLink 2."""
    mavutil = _mavutil()
    conn = mavutil.mavlink_connection(url, source_system=source_system,
                                      source_component=source_component, robust_parsing=True)
    port = getattr(conn, "port", None)
    if isinstance(port, socket.socket) and port.type == socket.SOCK_DGRAM:
        try:  # 50 Hz streams fill the default buffer in a second if the caller is busy
            port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        except OSError:
            pass
    return conn
