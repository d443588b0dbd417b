"""What a scripted operator reads off the swarm it watches, and when it may engage.

A person at the console sees the swarm through a delay and judges it by eye; the scripted
operators do the same with these estimates of the ``SwarmView`` they are given (never model
internals): the milling order of what they see, the swarm's lateral spread about a line, and
the engagement gate of issue 18 (engage only once the swarm has milled, m >= ``m_min``, for
``hold_s`` without a break). ``Delayed`` hands out the view of ``latency_s`` ago.
"""

from __future__ import annotations

import collections
import math
from typing import Generic, TypeVar

import numpy as np

from gcs.types import SwarmView

__all__ = ["Delayed", "EngageGate", "seen_milling"]

T = TypeVar("T")


def seen_milling(view: SwarmView) -> float:
    """m = |sum_i r_ic x v_i| / N of the agents in view (v_i their unit velocities, r_ic the unit
    vector from the centroid): 1 for a perfect torus; NaN with fewer than two agents moving."""
    pos = np.asarray(view.pos_ned, dtype=float)
    vel = np.asarray(view.vel_ned, dtype=float)
    if len(pos) < 2:
        return math.nan
    speed = np.linalg.norm(vel, axis=1, keepdims=True)
    moving = speed[:, 0] > 1e-9
    if moving.sum() < 2:
        return math.nan
    r = pos - pos.mean(axis=0)
    rn = np.linalg.norm(r, axis=1, keepdims=True)
    r = np.divide(r, rn, out=np.zeros_like(r), where=rn > 1e-9)
    v = np.divide(vel, speed, out=np.zeros_like(vel), where=speed > 1e-9)
    return float(np.linalg.norm(np.cross(r, v).sum(axis=0)) / len(pos))


class EngageGate:
    """Opens (for good) once the milling seen has stayed at or above ``m_min`` for ``hold_s``
    seconds; with ``m_min`` <= 0 it is open from the start. ``opened_at_s`` says when."""

    def __init__(self, m_min: float, hold_s: float) -> None:
        self.m_min, self.hold_s = float(m_min), float(hold_s)
        self._since: float | None = None
        self.opened_at_s: float | None = None if self.m_min > 0 else 0.0

    @property
    def open(self) -> bool:
        return self.opened_at_s is not None

    def update(self, t_s: float, view: SwarmView) -> bool:
        if self.open:
            return True
        m = seen_milling(view)
        if not (m >= self.m_min):  # NaN breaks the run too
            self._since = None
            return False
        if self._since is None:
            self._since = t_s
        if t_s - self._since >= self.hold_s - 1e-9:
            self.opened_at_s = t_s
        return self.open


class Delayed(Generic[T]):
    """A queue of timestamped items that hands out the newest one at least ``latency_s`` old
    (None until one is that old): what the operator acts on."""

    def __init__(self, latency_s: float) -> None:
        self.latency_s = float(latency_s)
        self._items: collections.deque[tuple[float, T]] = collections.deque()
        self._current: T | None = None

    def push(self, t_s: float, item: T) -> T | None:
        self._items.append((t_s, item))
        while self._items and self._items[0][0] <= t_s - self.latency_s + 1e-9:
            self._current = self._items.popleft()[1]
        return self._current
