"""The operator side-car log: one JSON object per line beside the loop's per-tick log.

Every tuning change and group action the console makes is written here with the wall time, the
loop time and tick it was made at; each tick line of the loop's own log carries the tuning in use,
so the tick a change took effect at can be read from there (and the console shows it too).
Lines are flushed as written.
"""

from __future__ import annotations

import json
import math
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from gcs.loop.ticklog import tuning_record
from gcs.types import CouzinParams, Tuning

__all__ = ["OperatorLog", "settings_record"]


def _clean(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, np.ndarray):
        return np.round(v, 6).tolist()
    return v


def settings_record(tuning: Tuning, params: CouzinParams) -> dict[str, Any]:
    """Every influence key (``tuning_record``) and the Couzin fields the console edits."""
    return {**tuning_record(tuning), "dr_o": params.dr_o, "dr_a": params.dr_a, "speed_m_s": params.speed_m_s}


class OperatorLog:
    def __init__(self, path: Path | None) -> None:
        self.path = path
        self._f: TextIO | None = None
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._f = open(path, "a", encoding="utf-8")  # noqa: SIM115

    def write(self, kind: str, *, t_s: float | None, tick: int | None, **fields: Any) -> None:
        if self._f is None:
            return
        rec = {"wall_utc": datetime.now(UTC).isoformat(timespec="milliseconds"), "t_s": t_s, "tick": tick,
               "kind": kind, **{k: _clean(v) for k, v in fields.items()}}
        self._f.write(json.dumps(rec, separators=(",", ":"), default=str, ensure_ascii=False) + "\n")
        self._f.flush()

    def close(self) -> None:
        if self._f is not None:
            self._f.close()
            self._f = None
