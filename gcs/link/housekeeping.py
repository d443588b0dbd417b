"""Housekeeping: our HEARTBEAT to every live peer; at 10 Hz lost/regained, duplicate detection
and clearing, alignment re-requests and the tlog flush; the bring-up of a new vehicle (message
rates, then its origin)."""

from __future__ import annotations

import math

from gcs.link.commands import Commands
from gcs.link.codec import mavlink
from gcs.link.core import LinkCore
from gcs.link.discovery import Discovery
from gcs.link.enums import MavAutopilot, MavState, MavType, MsgId
from gcs.link.events import EventKind

__all__ = ["Housekeeping"]


class Housekeeping:
    def __init__(self, core: LinkCore, discovery: Discovery, commands: Commands) -> None:
        self._core = core
        self._discovery = discovery
        self._commands = commands

    async def run_heartbeat(self) -> None:
        core = self._core
        period = 1.0 / core.config.heartbeat_hz
        while core.running:
            now = core.clock.now()
            hb = mavlink.MAVLink_heartbeat_message(MavType.GCS, MavAutopilot.INVALID, 0, 0, MavState.ACTIVE, 3)
            for rec in list(core.vehicles.values()):
                for peer in rec.links.values():
                    if now - peer.last_heard_s < core.config.lost_after_s:
                        core.send(rec, hb, peer)
            await core.clock.sleep(period)

    async def run_housekeeping(self) -> None:
        """10 Hz: lost/regained, duplicates, alignment re-requests, tlog flush."""
        core = self._core
        last_request: dict[int, float] = {}
        while core.running:
            now = core.clock.now()
            lost_after = core.config.lost_after_s
            for rec in list(core.vehicles.values()):
                rec.primary_peer = rec.primary(now, lost_after)
                if now - rec.last_heartbeat_s >= lost_after and rec.sysid not in core.lost:
                    core.lost.add(rec.sysid)
                    core.events.emit(rec.sysid, EventKind.LOST, f"no HEARTBEAT for {now - rec.last_heartbeat_s:.2f} s")
                for peer in rec.links.values():
                    if not rec.duplicate and peer.stats.interleaving(now):
                        self._discovery.mark_duplicate(rec, f"sysid {rec.sysid}: sequence numbers interleave from "
                                                       f"{peer.addr[0]}:{peer.addr[1]} (two senders)")
                if rec.duplicate:
                    alive = [p for p in rec.links.values() if now - p.last_heard_s < lost_after]
                    roles = [p.role for p in alive]
                    if (len(roles) == len(set(roles)) and not any(p.stats.interleaving(now) for p in alive)
                            and now - max((p.stats.backwards[-1] for p in alive if p.stats.backwards),
                                          default=-math.inf) > 5.0):
                        rec.duplicate = False
                        core.events.emit(rec.sysid, EventKind.DUPLICATE_CLEARED, "one sender again")
                if rec.alignment is None and now - last_request.get(rec.sysid, -math.inf) > 2.0 and \
                        rec.sysid not in core.lost:
                    last_request[rec.sysid] = now
                    core.spawn(self.request_origin(rec.sysid))
            if core.tlog is not None:
                core.tlog.flush()
            await core.clock.sleep(0.1)

    async def request_origin(self, sysid: int) -> None:
        for msgid in (MsgId.GPS_GLOBAL_ORIGIN, MsgId.HOME_POSITION):
            rec = self._core.vehicles.get(sysid)
            if rec is None or rec.alignment is not None and msgid == MsgId.GPS_GLOBAL_ORIGIN:
                return
            await self._commands.request_message(sysid, msgid)

    async def bring_up(self, sysid: int) -> None:
        """A new vehicle: ask for the message rates we want, then for its origin."""
        for msgid, rate in self._core.config.message_rates_hz:
            await self._commands.set_message_interval(sysid, msgid, rate)
        await self.request_origin(sysid)
