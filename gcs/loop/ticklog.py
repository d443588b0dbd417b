"""The side-car per-tick log: one JSON object per line, on the loop's clock, beside the tlogs.

Each line is written and flushed at the end of its tick, so a crash loses at most the tick in
progress. Numbers are rounded (mm, mm/s, 1e-4) to keep 256-vehicle lines small.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from gcs.types import ControllerPair, ControllerPose, Tuning

__all__ = ["TickLog", "tuning_changes", "tuning_record"]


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
    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f: TextIO | None = open(self.path, "a", encoding="utf-8", buffering=1 << 16)  # noqa: SIM115
        self.lines = 0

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
        self._f.write(json.dumps(rec, separators=(",", ":")) + "\n")
        self._f.flush()
        self.lines += 1

    def close(self) -> None:
        if self._f is not None:
            self._f.close()
            self._f = None
