"""The side-car per-tick log: one JSON object per line, on the loop's clock, beside the tlogs.

Each line is written and flushed at the end of its tick, so a crash loses at most the tick in
progress. Numbers are rounded (mm, mm/s, 1e-4) to keep 256-vehicle lines small.

A GCS that runs all day writes about 92 MB of tick log per simulated hour for 16 vehicles
(docs/reliability.md, "All day"). With a segment size the file is closed when it reaches that
size and kept as ``ticks.0001.jsonl``, ``ticks.0002.jsonl`` ... (each a whole tick log, starting
at a tick), and with a budget the oldest closed segments are deleted while the tick log takes
more than the budget (gcs/segments.py); :func:`tick_log_files` lists what is left, in order.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import logging
import math
import re
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from gcs.segments import SegmentStore, check_segment_budget
from gcs.types import ControllerPair, ControllerPose, Tuning

__all__ = ["TickLog", "tick_log_files", "tuning_changes", "tuning_record"]

log = logging.getLogger(__name__)


def _segment_pattern(path: Path) -> re.Pattern[str]:
    return re.compile(rf"(?P<stream>{re.escape(path.stem)})\.(?P<index>\d{{4,}}){re.escape(path.suffix)}")


def tick_log_files(path: Path) -> list[Path]:
    """The tick log written at ``path`` as files in the order written: its closed segments
    (``ticks.0001.jsonl`` ...) that are left, then ``path`` itself if it exists."""
    path = Path(path)
    pattern = _segment_pattern(path)
    found = []
    if path.parent.is_dir():
        for p in path.parent.iterdir():
            m = pattern.fullmatch(p.name)
            if m is not None:
                found.append((int(m.group("index")), p))
    return [p for _, p in sorted(found)] + ([path] if path.exists() else [])


def _r(a: np.ndarray, nd: int = 3) -> list[Any]:
    return np.round(np.nan_to_num(np.asarray(a, dtype=float), nan=0.0, posinf=0.0, neginf=0.0), nd).tolist()


def _pose(p: ControllerPose) -> dict[str, Any]:
    return {"pos_ned": _r(p.pos_ned), "normal_ned": _r(p.normal_ned, 4), "vel_ned": _r(p.vel_ned), "valid": p.valid,
            "engaged": p.engaged, "weight": round(p.weight, 4), "t_s": round(p.t_s, 4)}


def tuning_record(tuning: Tuning) -> dict[str, Any]:
    """Every influence key of ``tuning`` as JSON values (matrices as nested lists, enums by
    value, unset optionals as null), read off the dataclass: a key the science adds is logged
    without a change here."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(tuning):
        v = getattr(tuning, f.name)
        out[f.name] = (_r(v, 4) if isinstance(v, np.ndarray) else str(v.value) if isinstance(v, enum.Enum)
                       else v if v is None or isinstance(v, bool) else float(v))
    return out


def tuning_changes(before: Tuning, after: Tuning) -> dict[str, list[Any]]:
    """key -> [old, new] for every influence key that differs (JSON values)."""
    a, b = tuning_record(before), tuning_record(after)
    return {k: [a[k], b[k]] for k in b if a.get(k) != b[k]}


class TickLog:
    """The tick log at ``path``; ``segment_bytes`` / ``budget_bytes`` as the tlogs' (module doc)."""

    def __init__(self, path: Path, *, segment_bytes: int | None = None, budget_bytes: int | None = None) -> None:
        check_segment_budget(segment_bytes, budget_bytes, "tick log")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.segment_bytes = segment_bytes
        self._segments = SegmentStore(self.path.parent, _segment_pattern(self.path), budget_bytes, "tick log")
        self._f: TextIO | None = None
        self._size = 0
        self._open()
        self.lines = 0

    @property
    def segments_deleted(self) -> int:
        return self._segments.segments_deleted

    def total_bytes(self) -> int:
        """The closed segments kept plus the file being written."""
        return self._segments.closed_bytes + self._size

    def _open(self) -> None:
        # newline="\n": one byte a line end on any system, so the size counted is the size on disk
        self._f = open(self.path, "a", encoding="utf-8", newline="\n", buffering=1 << 16)  # noqa: SIM115
        self._size = self.path.stat().st_size

    def _rotate(self) -> None:
        assert self._f is not None
        self._f.close()
        segment = self.path.with_name(f"{self.path.stem}.{self._segments.take_index(self.path.stem):04d}{self.path.suffix}")
        try:
            self.path.rename(segment)
        except OSError as exc:  # the file stays whole and goes on growing: no tick is lost
            log.error("tick log: could not close %s as %s (%s); no more segments, writing on in it",
                      self.path.name, segment.name, exc)
            self.segment_bytes = None
            self._open()
            return
        self._segments.add_closed(segment, self._size)
        self._open()
        self._segments.trim(self._size)

    def write(self, *, tick: int, t_s: float, tuning: Tuning, pair: ControllerPair | None, sysids: np.ndarray,
              members: np.ndarray, u_ned: np.ndarray, desired_ned: np.ndarray, vel_sp_ned: np.ndarray,
              yaw_sp_rad: np.ndarray, events: list[dict[str, Any]], extra: dict[str, Any] | None = None) -> None:
        if self._f is None:
            return
        rec: dict[str, Any] = {
            "tick": tick, "t_s": round(t_s, 4),
            "tuning": tuning_record(tuning),
            "pair": None if pair is None else {"left": _pose(pair.left), "right": _pose(pair.right)},
            "sysid": [int(s) for s in sysids], "member": [bool(m) for m in members],
            "u_ned": _r(u_ned), "d_ned": _r(desired_ned, 4), "vel_sp_ned": _r(vel_sp_ned), "yaw_sp_rad": _r(yaw_sp_rad, 4),
            "events": events,
        }
        if extra:
            rec.update({k: (v if not isinstance(v, float) or math.isfinite(v) else None) for k, v in extra.items()})
        line = json.dumps(rec, separators=(",", ":")) + "\n"  # ASCII (ensure_ascii): a char is a byte
        self._f.write(line)
        self._f.flush()
        self.lines += 1
        self._size += len(line)
        if self.segment_bytes is not None and self._size >= self.segment_bytes:
            self._rotate()

    def close(self) -> None:
        if self._f is not None:
            self._f.close()
            self._f = None
