"""One injectable clock for the whole GCS process. Leaf: stdlib only.

Every periodic task (the loop tick, the offboard re-send timer, heartbeats, command timeouts)
reads time and waits through a :class:`Clock`, never through ``time`` or ``asyncio.sleep``
directly. That is what lets a run go faster than real time with the same speed factor the
vehicles use (PX4's ``PX4_SIM_SPEED_FACTOR`` idea): with ``RealClock(speed_factor=10)`` one
simulated second passes in 0.1 s of wall time, and every period and timeout shrinks with it.

``ManualClock`` is for unit tests: time moves only when the test calls ``advance``; sleepers
wake in deadline order. It never touches the wall clock. Both it and the lockstep clock
(``gcs.loop.lockstep``) are ``DrivenClock``s: time moves only when driven, so waits on them
are waits on the clock (``paced_by_wall`` is False), never wall-clock timeouts.
"""

from __future__ import annotations

import asyncio
import heapq
import itertools
import math
import time
from collections.abc import Awaitable
from typing import Protocol, TypeVar, runtime_checkable

__all__ = ["Clock", "DrivenClock", "ManualClock", "RealClock", "clock_timeout"]

T = TypeVar("T")


@runtime_checkable
class Clock(Protocol):
    """Simulated seconds since the clock started, and waits measured in them."""

    @property
    def speed_factor(self) -> float: ...

    def now(self) -> float: ...

    async def sleep(self, dt_s: float) -> None: ...

    async def sleep_until(self, t_s: float) -> None: ...

    def to_wall_s(self, dt_s: float) -> float:
        """The least wall time ``dt_s`` of this clock's seconds can take (``dt_s / speed_factor``;
        0 for a clock with no pace). A wall-clock bound from it is honest only when
        ``paced_by_wall``; otherwise wait on the clock itself (``clock_timeout`` does)."""
        ...

    @property
    def paced_by_wall(self) -> bool:
        """True when this clock's time *is* scaled wall time: it runs on however starved the
        process is. False when time moves only as something drives it (a test, the lockstep
        driver), so a wait measured on it cannot be turned into a wall-clock timeout."""
        ...


class RealClock:
    """Wall time (monotonic) scaled by ``speed_factor``: sim seconds = wall seconds * factor."""

    def __init__(self, speed_factor: float = 1.0, *, start_wall_s: float | None = None) -> None:
        if not (math.isfinite(speed_factor) and speed_factor > 0):
            raise ValueError(f"RealClock.speed_factor must be a finite number > 0, got {speed_factor!r}")
        self._k = float(speed_factor)
        self._t0 = time.monotonic() if start_wall_s is None else start_wall_s

    @property
    def speed_factor(self) -> float:
        return self._k

    def now(self) -> float:
        return (time.monotonic() - self._t0) * self._k

    def wall_of(self, t_s: float) -> float:
        """The monotonic wall time at which this clock reads ``t_s``."""
        return self._t0 + t_s / self._k

    def to_wall_s(self, dt_s: float) -> float:
        return dt_s / self._k

    @property
    def paced_by_wall(self) -> bool:
        return True

    async def sleep(self, dt_s: float) -> None:
        await asyncio.sleep(max(0.0, dt_s) / self._k)

    async def sleep_until(self, t_s: float) -> None:
        await asyncio.sleep(max(0.0, self.wall_of(t_s) - time.monotonic()))


class DrivenClock:
    """Time that moves only when something moves it (``_t``), and the tasks sleeping on it in
    deadline order. The base of ``ManualClock`` (a test moves it) and
    ``gcs.loop.lockstep.LockstepClock`` (its driver moves it with the vehicles); each says what its
    pace is (``speed_factor``, ``to_wall_s``). Never ``paced_by_wall``: waits are on the clock."""

    def __init__(self, t0_s: float = 0.0) -> None:
        self._t = float(t0_s)
        self._sleepers: list[tuple[float, int, asyncio.Future[None]]] = []
        self._counter = itertools.count()

    @property
    def paced_by_wall(self) -> bool:
        return False

    def now(self) -> float:
        return self._t

    async def sleep(self, dt_s: float) -> None:
        await self.sleep_until(self._t + max(0.0, dt_s))

    async def sleep_until(self, t_s: float) -> None:
        if t_s <= self._t:
            await asyncio.sleep(0)
            return
        fut: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        heapq.heappush(self._sleepers, (t_s, next(self._counter), fut))
        await fut

    @property
    def pending(self) -> int:
        """How many sleepers are waiting (cancelled ones included until they are reached)."""
        return sum(1 for _, _, f in self._sleepers if not f.done())

    def next_deadline(self) -> float | None:
        live = [t for t, _, f in self._sleepers if not f.done()]
        return min(live) if live else None


class ManualClock(DrivenClock):
    """A clock that only moves when a test tells it to (``advance``): no pace at all, so
    ``speed_factor`` is infinite and the least wall time of any wait is 0."""

    @property
    def speed_factor(self) -> float:
        return math.inf

    def to_wall_s(self, dt_s: float) -> float:
        return 0.0

    async def advance(self, dt_s: float) -> None:
        """Move time forward by ``dt_s``, waking every sleeper whose deadline passes, in order,
        letting each run until it next waits (so a periodic task ticks once per period)."""
        target = self._t + dt_s
        while self._sleepers and self._sleepers[0][0] <= target:
            t_s, _, fut = heapq.heappop(self._sleepers)
            self._t = max(self._t, t_s)
            if not fut.done():
                fut.set_result(None)
                for _ in range(5):  # let the woken task run to its next await
                    await asyncio.sleep(0)
        self._t = target
        await asyncio.sleep(0)


async def clock_timeout(clock: Clock, awaitable: Awaitable[T], timeout_s: float) -> T:
    """Await ``awaitable`` for at most ``timeout_s`` seconds of ``clock`` time; raise
    ``TimeoutError`` otherwise. With a wall-paced clock this is ``asyncio.timeout`` in wall
    seconds; with a driven one (manual, lockstep) a race against a sleep on the clock."""
    if clock.paced_by_wall:
        async with asyncio.timeout(clock.to_wall_s(timeout_s)):
            return await awaitable
    task = asyncio.ensure_future(awaitable)
    timer = asyncio.ensure_future(clock.sleep(timeout_s))
    try:
        done, _ = await asyncio.wait({task, timer}, return_when=asyncio.FIRST_COMPLETED)
        if task in done:
            return task.result()
        task.cancel()
        raise TimeoutError(f"no result within {timeout_s} s of clock time")
    finally:
        timer.cancel()
