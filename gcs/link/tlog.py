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

import re
import struct
from pathlib import Path
from typing import BinaryIO

from gcs.segments import SegmentStore, check_segment_budget

__all__ = ["TlogWriter"]

_TS = struct.Struct(">Q")
_SEGMENT = re.compile(r"sysid_(?P<stream>\d{3})\.(?P<index>\d{4,})\.tlog")


class TlogWriter:
    """One ``.tlog`` per sysid under ``directory`` (``sysid_001.tlog`` ...), the file being written.

    ``segment_bytes``: once a vehicle's file holds at least this many bytes it is closed, renamed
    ``sysid_001.0001.tlog`` (``.0002`` next, in the order written) and a new ``sysid_001.tlog``
    begins; every segment starts at a record, so each one is a whole tlog. ``budget_bytes``
    (only with segments): after each rotation the oldest closed segments, of any vehicle, are
    deleted while the tlogs together exceed the budget; the files being written are never
    deleted, so a budget below (vehicles + 1) x segment keeps just the open files. Segments of an
    earlier run in ``directory`` count toward the budget, oldest first by their time stamps
    (gcs/segments.py).
    """

    def __init__(self, directory: Path, *, segment_bytes: int | None = None,
                 budget_bytes: int | None = None) -> None:
        check_segment_budget(segment_bytes, budget_bytes, "tlog")
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.segment_bytes = segment_bytes
        self.budget_bytes = budget_bytes
        self._files: dict[int, BinaryIO] = {}
        self._sizes: dict[int, int] = {}  # bytes in each open file
        self._segments = SegmentStore(self.directory, _SEGMENT, budget_bytes, "tlog")
        self.frames_written = 0

    @property
    def segments_closed(self) -> int:
        return self._segments.segments_closed

    @property
    def segments_deleted(self) -> int:
        return self._segments.segments_deleted

    @property
    def bytes_deleted(self) -> int:
        return self._segments.bytes_deleted

    def path_for(self, sysid: int) -> Path:
        """The file being written for ``sysid``."""
        return self.directory / f"sysid_{sysid:03d}.tlog"

    def segment_path(self, sysid: int, index: int) -> Path:
        return self.directory / f"sysid_{sysid:03d}.{index:04d}.tlog"

    def total_bytes(self) -> int:
        """The closed segments kept plus the open files (buffered bytes included)."""
        return self._segments.closed_bytes + sum(self._sizes.values())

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
        segment = self.segment_path(sysid, self._segments.take_index(f"{sysid:03d}"))
        self.path_for(sysid).rename(segment)
        self._segments.add_closed(segment, size)
        self._segments.trim(sum(self._sizes.values()))
