"""Standard ``.tlog`` files: for each MAVLink frame, an 8-byte big-endian timestamp in
microseconds since the Unix epoch, then the raw frame. Both directions go into one file per
vehicle. MAVProxy and pymavlink's ``mavlogfile`` read this format.

Writes are buffered and flushed by the link's housekeeping timer (10 Hz), so a crash loses at
most the last tenth of a second.

A GCS that runs all day writes about 12 MB of tlog per vehicle and simulated hour (16 vehicles
at the loop's rates, docs/reliability.md "All day"). With a segment size each vehicle's file is
closed when it reaches that size and kept as a numbered segment, and with a budget the oldest
closed segments are deleted while all the tlogs together exceed it, so the disk a run takes is
bounded; nothing is deleted without a budget.
"""

from __future__ import annotations

import logging
import re
import struct
from collections import deque
from pathlib import Path
from typing import BinaryIO

__all__ = ["TlogWriter"]

_TS = struct.Struct(">Q")
_SEGMENT = re.compile(r"sysid_(\d{3})\.(\d{4,})\.tlog")
log = logging.getLogger("gcs.link")


class TlogWriter:
    """One ``.tlog`` per sysid under ``directory`` (``sysid_001.tlog`` ...), the file being written.

    ``segment_bytes``: once a vehicle's file holds at least this many bytes it is closed, renamed
    ``sysid_001.0001.tlog`` (``.0002`` next, in the order written) and a new ``sysid_001.tlog``
    begins; every segment starts at a record, so each one is a whole tlog. ``budget_bytes``
    (only with segments): after each rotation the oldest closed segments, of any vehicle, are
    deleted while the tlogs together exceed the budget; the files being written are never
    deleted, so a budget below (vehicles + 1) x segment keeps just the open files. Segments of an
    earlier run in ``directory`` count toward the budget, oldest first by their time stamps.
    """

    def __init__(self, directory: Path, *, segment_bytes: int | None = None,
                 budget_bytes: int | None = None) -> None:
        if segment_bytes is not None and segment_bytes <= 0:
            raise ValueError(f"tlog segment size must be > 0 bytes, got {segment_bytes}")
        if budget_bytes is not None and (segment_bytes is None or budget_bytes <= 0):
            raise ValueError("a tlog budget needs a segment size and must be > 0 bytes")
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.segment_bytes = segment_bytes
        self.budget_bytes = budget_bytes
        self._files: dict[int, BinaryIO] = {}
        self._sizes: dict[int, int] = {}  # bytes in each open file
        self._next_index: dict[int, int] = {}
        self._closed: deque[tuple[Path, int]] = deque()  # closed segments, oldest first, with sizes
        self._closed_bytes = 0
        self.frames_written = 0
        self.segments_closed = 0
        self.segments_deleted = 0
        self.bytes_deleted = 0
        self._adopt_earlier_segments()

    def path_for(self, sysid: int) -> Path:
        """The file being written for ``sysid``."""
        return self.directory / f"sysid_{sysid:03d}.tlog"

    def segment_path(self, sysid: int, index: int) -> Path:
        return self.directory / f"sysid_{sysid:03d}.{index:04d}.tlog"

    def total_bytes(self) -> int:
        """The closed segments kept plus the open files (buffered bytes included)."""
        return self._closed_bytes + sum(self._sizes.values())

    def write(self, sysid: int, t_unix_us: int, frame: bytes) -> None:
        f = self._files.get(sysid)
        if f is None:
            f = self._open(sysid)
        f.write(_TS.pack(t_unix_us))
        f.write(frame)
        self.frames_written += 1
        size = self._sizes[sysid] = self._sizes[sysid] + _TS.size + len(frame)
        if self.segment_bytes is not None and size >= self.segment_bytes:
            self._rotate(sysid)

    def flush(self) -> None:
        for f in self._files.values():
            f.flush()

    def close(self) -> None:
        for f in self._files.values():
            f.close()
        self._files.clear()
        self._sizes.clear()

    # ------------------------------------------------------------------ segments
    def _open(self, sysid: int) -> BinaryIO:
        path = self.path_for(sysid)
        f = self._files[sysid] = open(path, "ab", buffering=1 << 16)  # noqa: SIM115
        self._sizes[sysid] = path.stat().st_size
        return f

    def _rotate(self, sysid: int) -> None:
        self._files.pop(sysid).close()
        size = self._sizes.pop(sysid)
        index = self._next_index.get(sysid, 1)
        self._next_index[sysid] = index + 1
        segment = self.segment_path(sysid, index)
        self.path_for(sysid).rename(segment)
        self._closed.append((segment, size))
        self._closed_bytes += size
        self.segments_closed += 1
        if self.budget_bytes is not None:
            self._keep_within_budget()

    def _keep_within_budget(self) -> None:
        assert self.budget_bytes is not None
        while self._closed and self.total_bytes() > self.budget_bytes:
            path, size = self._closed.popleft()
            self._closed_bytes -= size
            try:
                path.unlink()
            except FileNotFoundError:
                pass  # removed by someone else: it no longer takes the disk either
            self.segments_deleted += 1
            self.bytes_deleted += size
            log.info("tlog budget %.0f MB: deleted the oldest segment %s (%.1f MB)",
                     self.budget_bytes / 1e6, path.name, size / 1e6)

    def _adopt_earlier_segments(self) -> None:
        """Segments left in ``directory`` by an earlier run: numbering goes on after them, and
        they are the oldest under the budget."""
        found: list[tuple[float, str, Path, int]] = []
        for path in self.directory.glob("sysid_*.tlog"):
            m = _SEGMENT.fullmatch(path.name)
            if m is None:
                continue
            sysid, index = int(m.group(1)), int(m.group(2))
            self._next_index[sysid] = max(self._next_index.get(sysid, 1), index + 1)
            st = path.stat()
            found.append((st.st_mtime, path.name, path, st.st_size))
        for _, _, path, size in sorted(found):
            self._closed.append((path, size))
            self._closed_bytes += size
