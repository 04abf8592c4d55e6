"""STATUSTEXT chunking (pure), as the MAVLink spec and PX4: a text longer than one message's
50 characters goes out in numbered chunks that share an id (1..65535, 0 = a single chunk),
ended by a shorter (possibly empty) chunk."""
from __future__ import annotations

STATUSTEXT_LEN = 50


class StatusTextChunker:
    def __init__(self):
        self.last_id = 0

    def chunks(self, text: str, severity: int) -> list[tuple[int, bytes, int, int]]:
        """(severity, chunk, id, chunk_seq) for each STATUSTEXT one text needs."""
        raw = str(text).encode("ascii", errors="replace")
        parts = [raw[i:i + STATUSTEXT_LEN] for i in range(0, max(len(raw), 1), STATUSTEXT_LEN)]
        if len(parts) > 1:
            self.last_id = self.last_id % 65535 + 1
            if len(parts[-1]) == STATUSTEXT_LEN:
                parts.append(b"")  # the terminating chunk
        sid = self.last_id if len(parts) > 1 else 0
        sev = max(0, min(7, int(severity)))
        return [(sev, c, sid, i) for i, c in enumerate(parts)]
