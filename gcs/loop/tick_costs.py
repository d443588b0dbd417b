"""What each tick cost, kept in bounded memory: the last ``capacity`` ticks' wall and CPU seconds
in a ring, and totals over every tick since the loop started.

A console left running all day ticks 864 000 times at 10 Hz; lists that grow by two floats a
tick would hold 14 MB by the evening and never give it back. The ring holds the last 65 536
ticks (1.8 hours at 10 Hz, 1 MB); what a benchmark or a run's summary wants (the median of a
flight, the ticks since a mark) comes from it, and asking for ticks it no longer holds is an
error, not a silently shorter answer.
"""

from __future__ import annotations

import numpy as np

__all__ = ["TickCosts"]


class TickCosts:
    def __init__(self, capacity: int = 1 << 16) -> None:
        if capacity < 1:
            raise ValueError(f"TickCosts.capacity must be >= 1, got {capacity}")
        self.capacity = capacity
        self._wall = np.zeros(capacity)
        self._cpu = np.zeros(capacity)
        self.count = 0  # ticks ever added
        self.total_wall_s = 0.0
        self.total_cpu_s = 0.0
        self.max_wall_s = 0.0

    def add(self, wall_s: float, cpu_s: float) -> None:
        k = self.count % self.capacity
        self._wall[k] = wall_s
        self._cpu[k] = cpu_s
        self.count += 1
        self.total_wall_s += wall_s
        self.total_cpu_s += cpu_s
        self.max_wall_s = max(self.max_wall_s, wall_s)

    def since(self, mark: int) -> tuple[np.ndarray, np.ndarray]:
        """(wall_s, cpu_s) of the ticks from tick number ``mark`` (a past ``count``) on, oldest
        first. ``ValueError`` if the ring no longer holds them all."""
        if not 0 <= mark <= self.count:
            raise ValueError(f"tick {mark} is not between 0 and {self.count}")
        if self.count - mark > self.capacity:
            raise ValueError(f"ticks since {mark}: only the last {self.capacity} of {self.count} are kept")
        idx = np.arange(mark, self.count) % self.capacity
        return self._wall[idx].copy(), self._cpu[idx].copy()

    def recent(self) -> tuple[np.ndarray, np.ndarray]:
        """(wall_s, cpu_s) of the ticks the ring holds, oldest first."""
        return self.since(max(0, self.count - self.capacity))

    def __len__(self) -> int:
        return min(self.count, self.capacity)
