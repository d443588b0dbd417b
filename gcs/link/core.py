"""What every part of the link shares: the configuration, the clock, the vehicle table, the event
log, the tlog, the expectations registry, background tasks, and the one way to send a message.

Each concern of the link (``sockets``, ``discovery``, ``telemetry``, ``commands``, ``params``,
``offboard``, ``housekeeping``) holds one ``LinkCore`` and nothing of the others' internals;
:class:`gcs.link.link.Link` is the facade that wires them.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Callable, Coroutine, Iterator
from typing import Any

from gcs.clock import Clock
from gcs.frames import GeoPoint
from gcs.link.codec import MAVLinkMessage
from gcs.link.config import LinkConfig
from gcs.link.events import EventKind, EventLog
from gcs.link.fleet import FleetTable, PeerLink, VehicleRecord
from gcs.link.tlog import TlogWriter
from gcs.segments import mb_to_bytes

__all__ = ["Inbox", "LinkCore"]

_UNIX_T0_S = time.time()


def tlog_time_us(now_s: float) -> int:
    """A clock time as the tlog's Unix microseconds."""
    return int((_UNIX_T0_S + now_s) * 1e6)


class Inbox:
    """Messages matching one expectation, queued until awaited."""

    __slots__ = ("predicate", "queue")

    def __init__(self, predicate: Callable[[MAVLinkMessage], bool] | None) -> None:
        self.predicate = predicate
        self.queue: asyncio.Queue[MAVLinkMessage] = asyncio.Queue()

    async def get(self) -> MAVLinkMessage:
        return await self.queue.get()


class LinkCore:
    """The link's shared state (see the module docstring)."""

    def __init__(self, config: LinkConfig, clock: Clock, reference: GeoPoint | None) -> None:
        self.config = config
        self.clock = clock
        self.reference = reference  # the world frame's origin; the first vehicle's if None
        self.vehicles: dict[int, VehicleRecord] = {}
        self.table = FleetTable()  # the records' arrays, one row per sysid (what a Fleet is built from)
        self.events = EventLog(clock)
        self.tlog = None
        if config.tlog_dir is not None:
            self.tlog = TlogWriter(config.tlog_dir, segment_bytes=mb_to_bytes(config.tlog_segment_mb),
                                   budget_bytes=mb_to_bytes(config.tlog_budget_mb))
        self.lost: set[int] = set()  # sysids whose HEARTBEAT stopped (until one arrives)
        self.expectations: dict[tuple[int, int], list[Inbox]] = {}
        # called when something starts waiting for a reply (``Link.poll``: read on readiness again)
        self.on_wait: Callable[[], None] | None = None
        self.running = False
        self.tasks: set[asyncio.Task[object]] = set()
        self.task_errors: list[str] = []
        self.tx_messages = 0  # frames sent

    # ------------------------------------------------------------------ tasks
    def spawn(self, coro: Coroutine[Any, Any, object]) -> asyncio.Task[object]:
        task = asyncio.ensure_future(coro)
        self.tasks.add(task)
        task.add_done_callback(self._task_done)
        return task

    def _task_done(self, task: asyncio.Task[object]) -> None:
        self.tasks.discard(task)
        if not task.cancelled() and task.exception() is not None:
            self.task_errors.append(repr(task.exception()))
            self.events.emit(0, EventKind.STATUSTEXT, f"link task failed: {task.exception()!r}")

    async def cancel_tasks(self) -> None:
        self.running = False
        tasks = list(self.tasks)
        for t in tasks:
            t.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)

    # ------------------------------------------------------------------ sending
    def send(self, rec: VehicleRecord, msg: MAVLinkMessage, peer: PeerLink | None = None) -> bool:
        """Encode ``msg`` with the peer's codec (the primary link unless given) and send it."""
        peer = peer or rec.primary_peer or rec.primary(self.clock.now(), self.config.lost_after_s)
        if peer is None:
            return False
        buf = peer.codec.encode(msg)  # type: ignore[attr-defined]
        peer.endpoint.sendto(buf, peer.addr)
        self.tx_messages += 1
        if self.tlog is not None:
            self.tlog.write(rec.sysid, tlog_time_us(self.clock.now()), buf)
        return True

    def commandable(self, sysid: int) -> tuple[VehicleRecord | None, str]:
        """The record of a vehicle we may command, or None and why not."""
        rec = self.vehicles.get(sysid)
        if rec is None:
            return None, f"sysid {sysid} never heard"
        if rec.duplicate:
            return None, f"sysid {sysid} is a duplicate: {rec.duplicate_reason}"
        if rec.primary(self.clock.now(), self.config.lost_after_s) is None:
            return None, f"sysid {sysid} has no link"
        return rec, ""

    def ack_timeout(self, timeout_s: float | None) -> float:
        """A reply timeout on the clock, never shorter than ``command_timeout_min_wall_s`` of wall time."""
        t = self.config.command_timeout_s if timeout_s is None else timeout_s
        # (only a wall-paced clock runs on while a starved vehicle process falls behind it; a driven
        # one, lockstep, waits for the vehicles)
        return max(t, self.config.command_timeout_min_wall_s * self.clock.speed_factor) if self.clock.paced_by_wall else t

    # ------------------------------------------------------------------ expectations
    @contextlib.contextmanager
    def expect(self, sysid: int, msgid: int, predicate: Callable[[MAVLinkMessage], bool] | None = None
               ) -> Iterator[Inbox]:
        """Register interest in messages *before* sending the request that provokes them."""
        inbox = Inbox(predicate)
        lst = self.expectations.setdefault((sysid, int(msgid)), [])
        lst.append(inbox)
        if self.on_wait is not None:
            self.on_wait()
        try:
            yield inbox
        finally:
            lst.remove(inbox)
            if not lst:
                self.expectations.pop((sysid, int(msgid)), None)

    def deliver_expected(self, sysid: int, msgid: int, msg: MAVLinkMessage) -> None:
        inboxes = self.expectations.get((sysid, msgid))
        if inboxes:
            for inbox in inboxes:
                if inbox.predicate is None or inbox.predicate(msg):
                    inbox.queue.put_nowait(msg)
