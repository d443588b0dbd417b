"""Discovery and routing: which sysid a message is from, whether it is a vehicle we know (a new
one is known by its first autopilot HEARTBEAT), over which peer (one vehicle heard from several
addresses on one role is a duplicate), then telemetry, the expectations and the state waiters.
Also the bounded waits for vehicles to appear and for a vehicle's state."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable, Coroutine, Iterable
from dataclasses import dataclass, field
from typing import Any

from gcs.clock import clock_timeout
from gcs.link.codec import Codec, MAVLinkMessage
from gcs.link.core import LinkCore, tlog_time_us
from gcs.link.enums import MavAutopilot, MavComponent, MavType, MsgId
from gcs.link.events import EventKind
from gcs.link.fleet import PeerLink, VehicleRecord
from gcs.link.sockets import PeerKey
from gcs.link.telemetry import Telemetry
from gcs.link.transport import Address, Endpoint, PortRole

__all__ = ["Discovery"]


@dataclass(slots=True)
class _StateWaiter:
    predicate: Callable[[VehicleRecord], bool]
    future: asyncio.Future[None] = field(default_factory=lambda: asyncio.get_running_loop().create_future())


class Discovery:
    def __init__(self, core: LinkCore, on_discovered: Callable[[int], Coroutine[Any, Any, None]]) -> None:
        self._core = core
        self._on_discovered = on_discovered  # the bring-up of a new vehicle (message rates, origin)
        self.telemetry = Telemetry(core, self.check_discovery_waiters)
        self._handlers = self.telemetry.handlers
        self._state_waiters: dict[int, list[_StateWaiter]] = {}
        self._discovery_waiters: list[tuple[Callable[[], bool], asyncio.Future[None]]] = []

    # ------------------------------------------------------------------ routing
    def deliver(self, msg: MAVLinkMessage, key: PeerKey, ep: Endpoint, addr: Address, codec: Codec,
                now: float) -> None:
        core = self._core
        hdr = msg._header  # the get_* accessors, without a call each
        sysid = hdr.srcSystem
        msgid = hdr.msgId
        if hdr.srcComponent != MavComponent.AUTOPILOT1:
            return  # not an autopilot: ourselves, a ground station, a camera ... (a vehicle whose
            # sysid is ours, in a fleet of more than 244, is still told apart by its component)
        rec = core.vehicles.get(sysid)
        if rec is None:
            if msgid != MsgId.HEARTBEAT or msg.type == MavType.GCS or msg.autopilot == MavAutopilot.INVALID:
                return
            rec = core.vehicles[sysid] = core.table.new_record(sysid, now)
            core.events.emit(sysid, EventKind.DISCOVERED, f"{ep.role}:{ep.port} from {addr[0]}:{addr[1]}")
            core.spawn(self._on_discovered(sysid))
        peer = rec.links.get(key)
        new_peer = peer is None
        if peer is None:
            peer = rec.links[key] = PeerLink(ep, addr, codec)
        # a sender becomes alive when it is new or heard again after lost_after_s of silence: only
        # then can two senders on one role be alive at once (a second sender that appeared while
        # the first was silent is caught when the first is heard again)
        revived = new_peer or now - peer.last_heard_s >= core.config.lost_after_s
        peer.stats.update(hdr.seq, now)
        rec.signed = msg._signed
        peer.last_heard_s = now
        rec.last_heard_s = now
        if new_peer:
            rec.primary_peer = rec.primary(now, core.config.lost_after_s)
        if revived and len(rec.links) > 1:
            self._check_duplicate_peers(rec, now)
        if core.tlog is not None:
            core.tlog.write(sysid, tlog_time_us(now), bytes(msg.get_msgbuf()))
        handler = self._handlers.get(msgid)
        if handler is not None:
            try:
                handler(rec, msg, peer, now)
            except (ValueError, OverflowError, TypeError) as exc:  # a well-formed frame with absurd values
                rec.bad_messages += 1
                core.events.emit(sysid, EventKind.STATUSTEXT, f"ignored {msg.get_type()}: {exc}")
                return
        if core.expectations:
            core.deliver_expected(sysid, msgid, msg)
        waiters = self._state_waiters.get(sysid)
        if waiters:
            for w in waiters:
                if not w.future.done() and w.predicate(rec):
                    w.future.set_result(None)

    # ------------------------------------------------------------------ duplicates
    def _check_duplicate_peers(self, rec: VehicleRecord, now: float) -> None:
        for role in (PortRole.API, PortRole.GCS):
            alive = [p for p in rec.links.values()
                     if p.role == role and now - p.last_heard_s < self._core.config.lost_after_s]
            if len(alive) >= 2 and not rec.duplicate:
                where = ", ".join(f"{p.addr[0]}:{p.addr[1]}->{p.endpoint.port}" for p in alive)
                self.mark_duplicate(rec, f"sysid {rec.sysid} heard from several addresses ({where})")

    def mark_duplicate(self, rec: VehicleRecord, reason: str) -> None:
        """Two senders claim this sysid: stop streaming to it and refuse to command it."""
        rec.duplicate = True
        rec.duplicate_reason = reason
        rec.streaming = False
        self._core.events.emit(rec.sysid, EventKind.DUPLICATE, reason)

    # ------------------------------------------------------------------ waiting
    def waiting(self) -> bool:
        """Someone waits for a vehicle to be heard or for a vehicle's state."""
        return bool(self._discovery_waiters) or any(self._state_waiters.values())

    def check_discovery_waiters(self) -> None:
        for ready, fut in self._discovery_waiters:
            if not fut.done() and ready():
                fut.set_result(None)

    async def wait_for_vehicles(self, count: int | None = None, sysids: Iterable[int] | None = None, *,
                                aligned: bool = False, timeout_s: float = 10.0) -> list[int]:
        """Wait (bounded) until ``count`` vehicles or all of ``sysids`` have been heard (and
        aligned, if asked). Returns the sysids seen; raises TimeoutError naming the missing."""
        vehicles = self._core.vehicles
        wanted = set(sysids) if sysids is not None else None

        def ready() -> bool:
            seen = {s for s, r in vehicles.items() if not aligned or r.alignment is not None}
            if wanted is not None:
                return wanted <= seen
            return len(seen) >= (count or 1)

        fut: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        if ready():
            fut.set_result(None)
        entry = (ready, fut)
        self._discovery_waiters.append(entry)
        if self._core.on_wait is not None:
            self._core.on_wait()
        try:
            await clock_timeout(self._core.clock, asyncio.shield(fut), timeout_s)
        except TimeoutError:
            have = sorted(s for s, r in vehicles.items() if not aligned or r.alignment is not None)
            missing = sorted(wanted - set(have)) if wanted is not None else f"{(count or 1) - len(have)} more"
            raise TimeoutError(f"vehicles not {'aligned' if aligned else 'heard'} within {timeout_s} s: "
                               f"missing {missing}, have {have}") from None
        finally:
            self._discovery_waiters.remove(entry)
        return sorted(vehicles)

    async def wait_for_state(self, sysid: int, predicate: Callable[[VehicleRecord], bool], timeout_s: float) -> bool:
        """Wait (bounded) until ``predicate(record)`` holds after some message from ``sysid``."""
        rec = self._core.vehicles.get(sysid)
        if rec is not None and predicate(rec):
            return True
        waiter = _StateWaiter(predicate)
        self._state_waiters.setdefault(sysid, []).append(waiter)
        if self._core.on_wait is not None:
            self._core.on_wait()
        try:
            await clock_timeout(self._core.clock, asyncio.shield(waiter.future), timeout_s)
            return True
        except TimeoutError:
            return False
        finally:
            with contextlib.suppress(ValueError):
                self._state_waiters[sysid].remove(waiter)
