"""The link's event log: discoveries, losses, duplicates, modes, status texts, in a ring buffer
numbered from the start, with waiters that are woken by the event they wait for."""

from __future__ import annotations

import asyncio
import enum
import logging
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from gcs.clock import Clock, clock_timeout

__all__ = ["EventKind", "EventLog", "LinkEvent"]


class EventKind(enum.StrEnum):
    DISCOVERED = "discovered"
    LOST = "lost"
    REGAINED = "regained"
    DUPLICATE = "duplicate"
    DUPLICATE_CLEARED = "duplicate_cleared"
    ALIGNED = "aligned"
    MODE = "mode"
    ARMED = "armed"
    DISARMED = "disarmed"
    OFFBOARD_LOST = "offboard_lost"
    STATUSTEXT = "statustext"


WARN_EVENTS = frozenset({EventKind.LOST, EventKind.DUPLICATE, EventKind.OFFBOARD_LOST})  # logged as warnings
log = logging.getLogger("gcs.link")


@dataclass(frozen=True, slots=True)
class LinkEvent:
    t_s: float
    sysid: int
    kind: EventKind
    detail: str = ""


class EventLog:
    """The last ``maxlen`` events, numbered 0, 1, ... since the link started (``total`` is the
    next number)."""

    def __init__(self, clock: Clock, maxlen: int = 2000) -> None:
        self._clock = clock
        self._ring: deque[LinkEvent] = deque(maxlen=maxlen)
        self.total = 0
        self._waiters: list[tuple[Callable[[LinkEvent], bool], asyncio.Future[LinkEvent]]] = []

    def emit(self, sysid: int, kind: EventKind, detail: str = "") -> None:
        event = LinkEvent(self._clock.now(), sysid, kind, detail)
        log.log(logging.WARNING if kind in WARN_EVENTS else logging.INFO, "vehicle %d: %s %s", sysid, kind, detail)
        self._ring.append(event)
        self.total += 1
        for predicate, fut in self._waiters:
            if not fut.done() and predicate(event):
                fut.set_result(event)

    def since(self, since: int = 0) -> tuple[list[LinkEvent], int]:
        """Events numbered ``since`` onwards (as far as the ring buffer holds), and the next number."""
        start = self.total - len(self._ring)
        skip = max(0, since - start)
        return list(self._ring)[skip:], self.total

    async def wait_for(self, predicate: Callable[[LinkEvent], bool], timeout_s: float, *,
                       since: int | None = None) -> LinkEvent:
        """The first event matching ``predicate`` (numbered ``since`` or later, if given: events
        already in the ring buffer count), waiting at most ``timeout_s``; TimeoutError otherwise."""
        if since is not None:
            for e in self.since(since)[0]:
                if predicate(e):
                    return e
        fut: asyncio.Future[LinkEvent] = asyncio.get_running_loop().create_future()
        entry = (predicate, fut)
        self._waiters.append(entry)
        try:
            return await clock_timeout(self._clock, asyncio.shield(fut), timeout_s)
        finally:
            self._waiters.remove(entry)
