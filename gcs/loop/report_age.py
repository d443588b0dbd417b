"""How old each vehicle's position report is, seen from the loop (for dead reckoning, F8).

The Fleet table carries the latest position but not when it arrived (``last_heard_s`` is any
packet's time: HEARTBEATs and ATTITUDEs keep it fresh while positions are lost). A report is
new when the vehicle's position differs from what the previous tick saw; it arrived somewhere
between the two ticks, so it is dated half a tick before this one (error at most half a tick).
After a late tick (a starved process) it is still dated half a *nominal* tick back, not half the
gap: the newest of the datagrams that queued meanwhile was sent just before they were read.
Arrays indexed by sysid: no per-vehicle Python work per tick.
"""

from __future__ import annotations

import numpy as np

__all__ = ["ReportAges"]

_SYSIDS = 256


class ReportAges:
    def __init__(self, period_s: float = 0.05) -> None:
        self.period_s = period_s
        self._pos = np.full((_SYSIDS, 3), np.nan)
        self._t = np.full(_SYSIDS, np.nan)
        self._last_tick_t: float | None = None

    def update(self, sysid: np.ndarray, pos_ned: np.ndarray, t_s: float) -> np.ndarray:
        """Ages (N,) in seconds of the positions ``pos_ned`` (N,3) of vehicles ``sysid`` (N,) at
        loop time ``t_s`` (0 for a vehicle seen for the first time; NaN positions: age 0)."""
        idx = np.asarray(sysid, dtype=np.intp)
        p = np.asarray(pos_ned, dtype=float)
        prev_t = t_s if self._last_tick_t is None else self._last_tick_t
        seen = self._pos[idx]
        new = ~(p == seen).all(axis=1)  # NaN never equals: a first or unknown position is "new"
        first = ~np.isfinite(seen).all(axis=1)  # nothing known before: the report is dated now
        arrived = t_s - 0.5 * min(t_s - prev_t, self.period_s)
        self._t[idx[new]] = np.where(first[new], t_s, arrived)
        self._pos[idx] = p
        self._last_tick_t = t_s
        age = t_s - self._t[idx]
        return np.where(np.isfinite(p).all(axis=1), np.maximum(age, 0.0), 0.0)
