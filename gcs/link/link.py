"""The MAVLink link: every vehicle over one asyncio loop, behind one facade.

``Link`` binds PX4's client ports (API 14540..14549, GCS 14550; shifted by ``port_offset``),
discovers vehicles by HEARTBEAT, demultiplexes by sysid (instances > 9 share 14549), keeps one
:class:`~gcs.link.fleet.VehicleRecord` per sysid, and offers:

* ``fleet()``: an immutable :class:`~gcs.link.fleet.Fleet` snapshot in world NED;
* commands: ``command_long`` with the ACK expectation registered *before* the first send,
  bounded retries and a typed :class:`CommandResult`; mode, arm, take-off, land, RTL, hold,
  terminate; ``set_message_interval``; ``param_get``/``param_set``; ``expect`` and ``send`` for
  protocols built on the link from outside;
* offboard streaming: ``start_stream``/``set_velocity_setpoints``; the link's own timer re-sends
  the latest velocity+yaw setpoint of every streaming vehicle at ``offboard_rate_hz``.

Each concern lives in its own module, as MAVSDK splits its plugins, and shares only
:class:`~gcs.link.core.LinkCore`:

=================  ==========================================================================
``sockets``        bound endpoints, one parser per port and source address
``discovery``      routing by sysid, peers, duplicates, waiting for vehicles and states
``telemetry``      what each message changes in a record; frame alignment
``commands``       COMMAND_LONG with ACK and retries; the PX4 verbs
``params``         PARAM_REQUEST_READ / PARAM_SET
``offboard``       the setpoint stream and its timer
``housekeeping``   our heartbeat, lost/duplicate bookkeeping, a new vehicle's bring-up
=================  ==========================================================================

Timers and timeouts all run on the injected clock. Nothing here knows about Couzin.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable, Iterable, Sequence
from typing import Self

import numpy as np

from gcs.clock import Clock, RealClock
from gcs.frames import GeoPoint
from gcs.link.codec import Codec, MAVLinkMessage
from gcs.link.commands import CommandResult, Commands
from gcs.link.config import LinkConfig
from gcs.link.core import Inbox, LinkCore
from gcs.link.discovery import Discovery
from gcs.link.events import EventKind, LinkEvent
from gcs.link.fleet import Fleet, VehicleRecord
from gcs.link.housekeeping import Housekeeping
from gcs.link.offboard import Offboard
from gcs.link.params import Params
from gcs.link.sockets import PeerKey, Sockets
from gcs.link.tlog import TlogWriter
from gcs.link.transport import EndpointFactory, open_udp_endpoint
from px4_contract import FlightMode, ParamType

__all__ = ["CommandResult", "EventKind", "Link", "LinkConfig", "LinkEvent"]


class Link:
    """All MAVLink vehicles on one event loop. Use as ``async with Link(...) as link``.

    The parts are reachable as attributes (``sockets``, ``discovery``, ``commands``, ``params``,
    ``offboard``, ``housekeeping``) for code that needs more than the facade."""

    def __init__(self, config: LinkConfig = LinkConfig(), *, clock: Clock | None = None,
                 reference: GeoPoint | None = None, endpoint_factory: EndpointFactory = open_udp_endpoint) -> None:
        self.config = config
        self.clock: Clock = clock if clock is not None else RealClock()
        self.core = LinkCore(config, self.clock, reference)
        self.commands = Commands(self.core)
        self.params = Params(self.core)
        self.offboard = Offboard(self.core)
        self.discovery = Discovery(self.core, lambda sysid: self.housekeeping.bring_up(sysid))
        self.housekeeping = Housekeeping(self.core, self.discovery, self.commands)
        self.sockets = Sockets(self.core, endpoint_factory, self.discovery.deliver)

    # ------------------------------------------------------------------ lifecycle
    async def __aenter__(self) -> Self:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    async def start(self) -> None:
        await self.sockets.open()
        core = self.core
        core.running = True
        core.spawn(self.housekeeping.run_heartbeat())
        core.spawn(self.housekeeping.run_housekeeping())
        core.spawn(self.offboard.run_timer())

    def poll(self) -> None:
        """Read every datagram queued on the sockets now, and until the next call read them on
        readiness only while something awaits a reply (``core.expect``, the discovery waiters:
        they turn readiness reading back on the moment they start waiting).

        ``SwarmLoop.run`` calls this just before each tick: the tick sees everything that
        arrived before it, as when every burst was read on arrival, but telemetry costs the
        event loop one wake-up per tick instead of one per burst (about ten a period at 16
        vehicles; docs/loop.md, "Loop cost"). Timestamps taken on receipt (``last_heard_s``)
        are then up to a period late, far inside ``lost_after_s``. :meth:`stop_polling` goes
        back to reading on readiness only."""
        core = self.core
        if core.on_wait is None:
            core.on_wait = self.sockets.watch_all
        self.sockets.poll(watch=bool(core.expectations) or self.discovery.waiting())

    def stop_polling(self) -> None:
        self.core.on_wait = None
        self.sockets.watch_all()

    async def close(self) -> None:
        await self.core.cancel_tasks()
        self.sockets.close()
        await asyncio.sleep(0)  # the transports release their sockets on the next loop iteration
        if self.core.tlog is not None:
            self.core.tlog.close()

    @property
    def ports(self) -> list[int]:
        return self.sockets.ports

    @property
    def tlog(self) -> TlogWriter | None:
        """The tlog writer (None without ``tlog_dir``): its sizes and segment counts."""
        return self.core.tlog

    # ------------------------------------------------------------------ reading
    @property
    def reference(self) -> GeoPoint | None:
        """The world frame's geodetic origin (the first vehicle's origin unless given)."""
        return self.core.reference

    def fleet(self) -> Fleet:
        return self.core.table.build(self.core.vehicles, self.clock.now(), self.config.lost_after_s)

    def sysids(self) -> list[int]:
        return sorted(self.core.vehicles)

    def record(self, sysid: int) -> VehicleRecord | None:
        """The live record (read it, do not keep it: it changes under you)."""
        return self.core.vehicles.get(sysid)

    def events(self, since: int = 0) -> tuple[list[LinkEvent], int]:
        """Events numbered ``since`` onwards (as far as the ring buffer holds), and the next number."""
        return self.core.events.since(since)

    @property
    def events_total(self) -> int:
        return self.core.events.total

    async def wait_for_event(self, predicate: Callable[[LinkEvent], bool], timeout_s: float, *,
                             since: int | None = None) -> LinkEvent:
        """The first event matching ``predicate`` (numbered ``since`` or later, if given: events
        already in the ring buffer count), waiting at most ``timeout_s``; TimeoutError otherwise."""
        return await self.core.events.wait_for(predicate, timeout_s, since=since)

    async def wait_for_vehicles(self, count: int | None = None, sysids: Iterable[int] | None = None, *,
                                aligned: bool = False, timeout_s: float = 10.0) -> list[int]:
        """Wait (bounded) until ``count`` vehicles or all of ``sysids`` have been heard (and
        aligned, if asked). Returns the sysids seen; raises TimeoutError naming the missing."""
        return await self.discovery.wait_for_vehicles(count, sysids, aligned=aligned, timeout_s=timeout_s)

    async def wait_for_state(self, sysid: int, predicate: Callable[[VehicleRecord], bool], timeout_s: float) -> bool:
        """Wait (bounded) until ``predicate(record)`` holds after some message from ``sysid``."""
        return await self.discovery.wait_for_state(sysid, predicate, timeout_s)

    # counters, for benches, chaos runs and tests
    @property
    def task_errors(self) -> list[str]:
        return self.core.task_errors

    @property
    def rx_datagrams(self) -> int:
        return self.sockets.rx_datagrams

    @property
    def rx_skipped(self) -> int:
        return self.sockets.rx_skipped

    @property
    def rx_messages(self) -> int:
        """Messages decoded (and handed to discovery)."""
        return self.sockets.rx_messages

    @property
    def tx_messages(self) -> int:
        """Frames sent: commands, parameters, heartbeats, setpoints."""
        return self.core.tx_messages

    @property
    def strangers_forgotten(self) -> int:
        return self.sockets.strangers_forgotten

    @property
    def strangers_rejected(self) -> int:
        return self.sockets.strangers_rejected

    @property
    def codecs(self) -> dict[PeerKey, Codec]:
        """The parsers, one per (our port, remote address)."""
        return self.sockets.codecs

    @property
    def setpoints_sent(self) -> int:
        return self.offboard.setpoints_sent

    @property
    def offboard_late(self) -> int:
        return self.offboard.late

    @property
    def send_hook(self) -> Callable[[int, float], None] | None:
        """Called with (sysid, perf_counter) for every setpoint sent."""
        return self.offboard.send_hook

    @send_hook.setter
    def send_hook(self, hook: Callable[[int, float], None] | None) -> None:
        self.offboard.send_hook = hook

    # ------------------------------------------------------------------ protocol primitives
    def send(self, sysid: int, msg: MAVLinkMessage) -> bool:
        """Send one message to ``sysid`` over its primary link (False: unknown, duplicate or no link)."""
        rec, _ = self.core.commandable(sysid)
        return rec is not None and self.core.send(rec, msg)

    def expect(self, sysid: int, msgid: int, predicate: Callable[[MAVLinkMessage], bool] | None = None
               ) -> contextlib.AbstractContextManager[Inbox]:
        """Register interest in messages *before* sending the request that provokes them::

            with link.expect(sysid, MsgId.MISSION_ACK) as inbox:
                link.send(sysid, request)
                ack = await clock_timeout(link.clock, inbox.get(), timeout_s)
        """
        return self.core.expect(sysid, msgid, predicate)

    def ack_timeout(self, timeout_s: float | None = None) -> float:
        """The reply timeout the link's own protocols use (``command_timeout_s`` unless given,
        never shorter than ``command_timeout_min_wall_s`` of wall time)."""
        return self.core.ack_timeout(timeout_s)

    # ------------------------------------------------------------------ commands
    async def command_long(self, sysid: int, command: int, params: Sequence[float] = (), *,
                           timeout_s: float | None = None, attempts: int | None = None) -> CommandResult:
        """COMMAND_LONG with ACK and bounded retries; see :meth:`gcs.link.commands.Commands.command_long`."""
        return await self.commands.command_long(sysid, command, params, timeout_s=timeout_s, attempts=attempts)

    async def set_mode(self, sysid: int, mode: FlightMode) -> CommandResult:
        return await self.commands.set_mode(sysid, mode)

    async def arm(self, sysid: int, *, force: bool = False) -> CommandResult:
        return await self.commands.arm(sysid, force=force)

    async def disarm(self, sysid: int, *, force: bool = False) -> CommandResult:
        return await self.commands.disarm(sysid, force=force)

    async def takeoff(self, sysid: int, alt_amsl_m: float) -> CommandResult:
        """NAV_TAKEOFF to an altitude AMSL (PX4 reads param7 as AMSL; lat/lon NaN: here)."""
        return await self.commands.takeoff(sysid, alt_amsl_m)

    async def land(self, sysid: int) -> CommandResult:
        return await self.commands.land(sysid)

    async def return_to_launch(self, sysid: int) -> CommandResult:
        return await self.commands.return_to_launch(sysid)

    async def hold(self, sysid: int) -> CommandResult:
        return await self.commands.hold(sysid)

    async def terminate(self, sysid: int) -> CommandResult:
        return await self.commands.terminate(sysid)

    async def set_message_interval(self, sysid: int, msgid: int, rate_hz: float) -> CommandResult:
        """SET_MESSAGE_INTERVAL: ``rate_hz`` > 0 sets, 0 restores the default, < 0 disables."""
        return await self.commands.set_message_interval(sysid, msgid, rate_hz)

    async def request_message(self, sysid: int, msgid: int) -> CommandResult:
        return await self.commands.request_message(sysid, msgid)

    # ------------------------------------------------------------------ parameters
    async def param_get(self, sysid: int, name: str, *, timeout_s: float | None = None) -> float | int:
        """The value of parameter ``name`` (decoded with PX4's bytewise encoding)."""
        return await self.params.param_get(sysid, name, timeout_s=timeout_s)

    async def param_set(self, sysid: int, name: str, value: float, param_type: ParamType | None = None, *,
                        timeout_s: float | None = None) -> float | int:
        """Set a parameter; returns the value the vehicle echoes (which may differ if it clamps)."""
        return await self.params.param_set(sysid, name, value, param_type, timeout_s=timeout_s)

    # ------------------------------------------------------------------ offboard
    def start_stream(self, sysid: int) -> bool:
        """Begin streaming setpoints to ``sysid`` (zero velocity, current heading until the loop
        sets one). Returns False for unknown or duplicate vehicles."""
        return self.offboard.start_stream(sysid)

    def stop_stream(self, sysid: int) -> None:
        self.offboard.stop_stream(sysid)

    def streaming_for_s(self, sysid: int) -> float:
        return self.offboard.streaming_for_s(sysid)

    def set_velocity_setpoints(self, sysids: Sequence[int], vel_ned: np.ndarray, yaw_rad: np.ndarray, *,
                               send_now: bool = False) -> None:
        """Latest world-frame velocity (m/s) and yaw (rad) for streaming vehicles. With
        ``send_now`` they also go out at once (the timer then skips them this period)."""
        self.offboard.set_velocity_setpoints(sysids, vel_ned, yaw_rad, send_now=send_now)
