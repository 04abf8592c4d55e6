"""Flight-log downloads as a ground station makes them: MAVSDK's LogFiles plugin (unmodified)
against the vehicle, optionally across a real UDP relay that drops a share of LOG_DATA (the
client then re-requests). Used by the log-download tests and `m4 bench log_download`."""
from __future__ import annotations

import socket
import threading
import time

import numpy as np


class LossyRelay:
    """A real UDP hop between the vehicle and a client that drops a fraction of LOG_DATA
    (MAVLink 2 msgid 120) on its way to the client; the client itself stays unmodified."""

    def __init__(self, listen_port: int, vehicle_port: int, loss: float, seed: int = 0):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        self.client_port = s.getsockname()[1]
        s.close()
        self.vehicle = ("127.0.0.1", vehicle_port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self.sock.bind(("127.0.0.1", listen_port))
        self.sock.settimeout(0.1)
        self.loss, self.rng = loss, np.random.default_rng(seed)
        self.dropped = self.forwarded = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data, addr = self.sock.recvfrom(65535)
            except OSError:
                continue
            if addr == self.vehicle:
                if len(data) > 9 and data[0] == 0xFD and data[7:10] == b"\x78\x00\x00" \
                        and self.rng.random() < self.loss:
                    self.dropped += 1
                    continue
                self.forwarded += 1
                self.sock.sendto(data, ("127.0.0.1", self.client_port))
            else:
                self.sock.sendto(data, self.vehicle)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.sock.close()


def mavsdk_download(port: int, out: str, index: int = -1, timeout_s: float = 900.0) -> dict:
    """get_entries + download_log_file of entry `index` through MAVSDK on udpin port."""
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.log_files.log_files import LogFiles, LogFilesResult
    drone = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        drone.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = drone.first_autopilot(min(120.0, timeout_s))
        if system is None:
            raise RuntimeError("MAVSDK found no autopilot")
        lf = LogFiles(system)
        entries = lf.get_entries()
        done, results = threading.Event(), []

        def cb(result, progress, _):
            if result != LogFilesResult.NEXT:
                results.append(result)
                done.set()
        t0 = time.perf_counter()
        lf.download_log_file_async(entries[index], out, cb)
        done.wait(timeout_s)
        wall = time.perf_counter() - t0
        return {"entries": len(entries), "size": entries[index].size_bytes, "wall_s": wall,
                "result": results[0].name if results else "TIMEOUT"}
    finally:
        drone.destroy()
