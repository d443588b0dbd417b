"""Log files kept as numbered segments under a disk budget: the part the tlogs
(``gcs/link/tlog.py``) and the tick log (``gcs/loop/ticklog.py``) share.

A writer closes its file when the file reaches a segment size, renames it with the next index
of its stream (``sysid_001.0001.tlog``, ``ticks.0001.jsonl``) and goes on in a fresh file of
the old name. :class:`SegmentStore` keeps the closed segments of one directory oldest first,
numbers each stream's next segment after any an earlier run left there, and with a budget
deletes the oldest closed segments while everything together exceeds it. A file being written
is never deleted, and nothing is deleted without a budget.
"""

from __future__ import annotations

import logging
import math
import re
from collections import deque
from pathlib import Path

__all__ = ["SegmentStore", "check_config_sizes_mb", "check_segment_budget", "mb_to_bytes"]

log = logging.getLogger(__name__)


def mb_to_bytes(mb: float | None) -> int | None:
    """Megabytes (10^6 bytes) as a byte count; None stays None."""
    return None if mb is None else max(1, int(mb * 1e6))


def check_config_sizes_mb(owner: str, segment_name: str, segment_mb: float | None, budget_name: str,
                          budget_mb: float | None) -> None:
    """A configuration's segment size and budget in MB (``LinkConfig``'s tlogs, ``LoopConfig``'s
    tick log): ValueError naming ``owner.field`` for a size that is not finite and > 0, or a
    budget without a segment size."""
    for name, v in ((segment_name, segment_mb), (budget_name, budget_mb)):
        if v is not None and not (math.isfinite(v) and v > 0):
            raise ValueError(f"{owner}.{name} must be a finite number of MB > 0, got {v!r}")
    if budget_mb is not None and segment_mb is None:
        raise ValueError(f"{owner}.{budget_name} needs {segment_name} (only closed segments are deleted)")


def check_segment_budget(segment_bytes: int | None, budget_bytes: int | None, what: str) -> None:
    """ValueError (one line naming ``what``) for a size <= 0 or a budget without segments."""
    if segment_bytes is not None and segment_bytes <= 0:
        raise ValueError(f"{what} segment size must be > 0 bytes, got {segment_bytes}")
    if budget_bytes is not None and (segment_bytes is None or budget_bytes <= 0):
        raise ValueError(f"a {what} budget needs a segment size and must be > 0 bytes")


class SegmentStore:
    """The closed segments in ``directory`` whose names ``pattern`` matches in full; the pattern
    has a group ``stream`` (which writer's file: a sysid, or a constant) and a group ``index``.
    ``budget_bytes``: what all segments plus the open files may take (None: no limit)."""

    def __init__(self, directory: Path, pattern: re.Pattern[str], budget_bytes: int | None, what: str) -> None:
        self.directory = Path(directory)
        self.pattern = pattern
        self.budget_bytes = budget_bytes
        self.what = what  # "tlog", "tick log": for the log line
        self._closed: deque[tuple[Path, int]] = deque()  # oldest first, with sizes
        self.closed_bytes = 0
        self.segments_closed = 0
        self.segments_deleted = 0
        self.bytes_deleted = 0
        self._next_index: dict[str, int] = {}
        self._adopt_earlier()

    def take_index(self, stream: str) -> int:
        """The index the next closed segment of ``stream`` gets (1, 2, ... after an earlier run's)."""
        index = self._next_index.get(stream, 1)
        self._next_index[stream] = index + 1
        return index

    def add_closed(self, path: Path, size: int) -> None:
        self._closed.append((path, size))
        self.closed_bytes += size
        self.segments_closed += 1

    def trim(self, open_bytes: int) -> None:
        """Delete the oldest closed segments while they and ``open_bytes`` exceed the budget."""
        if self.budget_bytes is None:
            return
        while self._closed and self.closed_bytes + open_bytes > self.budget_bytes:
            path, size = self._closed.popleft()
            self.closed_bytes -= size
            try:
                path.unlink()
            except FileNotFoundError:
                pass  # removed by someone else: it no longer takes the disk either
            self.segments_deleted += 1
            self.bytes_deleted += size
            log.info("%s budget %.0f MB: deleted the oldest segment %s (%.1f MB)", self.what,
                     self.budget_bytes / 1e6, path.name, size / 1e6)

    def closed_paths(self) -> list[Path]:
        """The closed segments kept, oldest first."""
        return [p for p, _ in self._closed]

    def _adopt_earlier(self) -> None:
        # oldest first: by time stamp, then (files copied without their times) by stream and number
        found: list[tuple[float, str, int, Path, int]] = []
        if not self.directory.is_dir():
            return
        for path in self.directory.iterdir():
            m = self.pattern.fullmatch(path.name)
            if m is None:
                continue
            stream, index = m.group("stream"), int(m.group("index"))
            self._next_index[stream] = max(self._next_index.get(stream, 1), index + 1)
            st = path.stat()
            found.append((st.st_mtime, stream, index, path, st.st_size))
        for *_, path, size in sorted(found):
            self._closed.append((path, size))
            self.closed_bytes += size

