"""The MAVLink link: every vehicle over one asyncio loop.

``Link`` binds PX4's client ports (API 14540..14549, GCS 14550; shifted by ``port_offset``),
discovers vehicles by HEARTBEAT, demultiplexes by sysid (instances > 9 share 14549), keeps one
:class:`~gcs.link.fleet.VehicleRecord` per sysid, and offers:

* ``fleet()``: an immutable :class:`~gcs.link.fleet.Fleet` snapshot in world NED;
* commands: ``command_long`` with the ACK expectation registered *before* the first send,
  bounded retries and a typed :class:`CommandResult`; mode, arm, take-off, land, RTL, hold,
  terminate; ``set_message_interval``; ``param_get``/``param_set``;
* offboard streaming: ``start_stream``/``set_velocity_setpoints``; the link's own timer re-sends
  the latest velocity+yaw setpoint of every streaming vehicle at ``offboard_rate_hz``.

Timers and timeouts all run on the injected clock. Nothing here knows about Couzin.
"""

from __future__ import annotations

import asyncio
import contextlib
import enum
import logging
import math
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Self

import numpy as np

from gcs.clock import Clock, RealClock, clock_timeout
from gcs.frames import GeoPoint, LocalFrameAlignment, ned_to_geodetic
from gcs.link.codec import (
    Codec,
    MAVLinkMessage,
    SigningConfig,
    encode_setpoints_v2,
    frame_header,
    mavlink,
)
from gcs.link.enums import (
    ARM_FORCE_MAGIC,
    VELOCITY_YAW_TYPEMASK,
    CommandOutcome,
    MavAutopilot,
    MavCmd,
    MavComponent,
    MavFrame,
    MavModeFlag,
    MavResult,
    MavState,
    MavType,
    MsgId,
)
from gcs.link.fleet import (
    TELEMETRY_OK_AFTER_S,
    Fleet,
    PeerLink,
    VehicleRecord,
    build_fleet,
)
from gcs.link.tlog import TlogWriter
from gcs.link.transport import (
    Address,
    Endpoint,
    EndpointFactory,
    PortRole,
    open_udp_endpoint,
)
from px4_contract import (
    API_REMOTE_BASE,
    GCS_REMOTE,
    PARAMS_BY_NAME,
    FlightMode,
    ParamType,
    decode_param_value,
    encode_param_value,
)

__all__ = ["CommandResult", "EventKind", "Link", "LinkConfig", "LinkEvent"]

_UNIX_T0_S = time.time()
MAX_PARSERS = 1024  # parsers (one per port and source address) before strangers' are dropped

# a LOCAL_POSITION_NED beyond these is refused (counted, reported) rather than believed
MAX_LOCAL_POS_M = 1.0e5  # 100 km from the vehicle's own origin
MAX_SPEED_M_S = 100.0


@dataclass(frozen=True, slots=True)
class LinkConfig:
    host: str = "0.0.0.0"
    port_offset: int = 0
    api_ports: tuple[int, ...] = tuple(range(API_REMOTE_BASE, API_REMOTE_BASE + 10))
    gcs_port: int | None = GCS_REMOTE
    system_id: int = 255
    component_id: int = int(MavComponent.MISSIONPLANNER)
    heartbeat_hz: float = 1.0
    offboard_rate_hz: float = 20.0
    lost_after_s: float = 1.5
    command_timeout_s: float = 0.5
    # sped-up runs: never wait less than this much *wall* time for an ACK (a vehicle process that
    # falls behind its simulated clock on a busy machine must not turn into a timeout)
    command_timeout_min_wall_s: float = 0.25
    command_attempts: int = 3
    commands_in_flight: int = 32  # outstanding COMMAND_LONGs at once (a group verb queues the rest)
    in_progress_timeout_s: float = 5.0
    signing: SigningConfig | None = None
    tlog_dir: Path | None = None
    # requested on discovery with SET_MESSAGE_INTERVAL (message id -> Hz). HEARTBEAT faster than
    # PX4's 1 Hz so that one lost heartbeat under packet loss does not read as a lost vehicle
    message_rates_hz: tuple[tuple[int, float], ...] = ((int(MsgId.HEARTBEAT), 4.0),
                                                      (int(MsgId.LOCAL_POSITION_NED), 10.0))

    def __post_init__(self) -> None:
        if not 2.0 < self.offboard_rate_hz <= 200.0:
            raise ValueError(f"LinkConfig.offboard_rate_hz must be in (2, 200] (PX4 needs > 2 Hz), "
                             f"got {self.offboard_rate_hz!r}")
        if self.command_attempts < 1 or self.command_timeout_s <= 0:
            raise ValueError("LinkConfig.command_attempts must be >= 1 and command_timeout_s > 0")
        if self.lost_after_s <= 0 or self.heartbeat_hz <= 0:
            raise ValueError("LinkConfig.lost_after_s and heartbeat_hz must be > 0")

    def bind_ports(self) -> list[tuple[int, PortRole]]:
        ports = [(p + self.port_offset, PortRole.API) for p in self.api_ports]
        if self.gcs_port is not None:
            ports.append((self.gcs_port + self.port_offset, PortRole.GCS))
        return ports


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
log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class LinkEvent:
    t_s: float
    sysid: int
    kind: EventKind
    detail: str = ""


@dataclass(frozen=True, slots=True)
class CommandResult:
    sysid: int
    command: int
    outcome: CommandOutcome
    mav_result: MavResult | int | None = None
    attempts: int = 0
    elapsed_s: float = 0.0
    detail: str = ""

    @property
    def ok(self) -> bool:
        return self.outcome == CommandOutcome.ACCEPTED


class _Inbox:
    """Messages matching one expectation, queued until awaited."""

    __slots__ = ("predicate", "queue")

    def __init__(self, predicate: Callable[[MAVLinkMessage], bool] | None) -> None:
        self.predicate = predicate
        self.queue: asyncio.Queue[MAVLinkMessage] = asyncio.Queue()

    async def get(self) -> MAVLinkMessage:
        return await self.queue.get()


@dataclass(slots=True)
class _StateWaiter:
    predicate: Callable[[VehicleRecord], bool]
    future: asyncio.Future[None] = field(default_factory=lambda: asyncio.get_running_loop().create_future())


class Link:
    """All MAVLink vehicles on one event loop. Use as ``async with Link(...) as link``."""

    def __init__(self, config: LinkConfig = LinkConfig(), *, clock: Clock | None = None,
                 reference: GeoPoint | None = None, endpoint_factory: EndpointFactory = open_udp_endpoint) -> None:
        self.config = config
        self.clock: Clock = clock if clock is not None else RealClock()
        self.reference = reference
        self._factory = endpoint_factory
        self._endpoints: list[Endpoint] = []
        self._codecs: dict[tuple[int, Address], Codec] = {}
        self.strangers_forgotten = 0  # parsers dropped for addresses that never became a vehicle's peer
        self.strangers_rejected = 0  # frames those parsers had refused
        self._signing_streams: dict[tuple[int, int, int], int] = {}  # shared by every codec (replays)
        self._vehicles: dict[int, VehicleRecord] = {}
        self._expect: dict[tuple[int, int], list[_Inbox]] = {}
        self._state_waiters: dict[int, list[_StateWaiter]] = {}
        self._command_gate = asyncio.Semaphore(config.commands_in_flight)
        self._event_waiters: list[tuple[Callable[[LinkEvent], bool], asyncio.Future[LinkEvent]]] = []
        self._discovery_waiters: list[tuple[Callable[[], bool], asyncio.Future[None]]] = []
        self._tasks: set[asyncio.Task[object]] = set()
        self._events: deque[LinkEvent] = deque(maxlen=2000)
        self.events_total = 0
        self._tlog = TlogWriter(config.tlog_dir) if config.tlog_dir is not None else None
        self._running = False
        self._lost: set[int] = set()
        self.setpoints_sent = 0
        self.offboard_ticks = 0
        self.offboard_late = 0
        self.rx_datagrams = 0
        self.rx_skipped = 0
        self.task_errors: list[str] = []
        self.send_hook: Callable[[int, float], None] | None = None  # (sysid, perf_counter) per setpoint

    # ------------------------------------------------------------------ lifecycle
    async def __aenter__(self) -> Self:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    async def start(self) -> None:
        for port, role in self.config.bind_ports():
            try:
                ep = await self._factory(self.config.host, port, role, self._on_datagram)
            except OSError as exc:
                for e in self._endpoints:
                    e.close()
                self._endpoints.clear()
                raise OSError(f"cannot bind UDP {self.config.host}:{port} ({role}): {exc.strerror or exc}") from exc
            self._endpoints.append(ep)
        self._running = True
        for coro in (self._heartbeat_task(), self._housekeeping_task(), self._offboard_task()):
            self._spawn(coro)

    async def close(self) -> None:
        self._running = False
        tasks = list(self._tasks)
        for t in tasks:
            t.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        for ep in self._endpoints:
            ep.close()
        self._endpoints.clear()
        await asyncio.sleep(0)  # the transports release their sockets on the next loop iteration
        if self._tlog is not None:
            self._tlog.close()

    def _spawn(self, coro: object) -> asyncio.Task[object]:
        task = asyncio.ensure_future(coro)  # type: ignore[arg-type]
        self._tasks.add(task)
        task.add_done_callback(self._task_done)
        return task

    def _task_done(self, task: asyncio.Task[object]) -> None:
        self._tasks.discard(task)
        if not task.cancelled() and task.exception() is not None:
            self.task_errors.append(repr(task.exception()))
            self._event(0, EventKind.STATUSTEXT, f"link task failed: {task.exception()!r}")

    @property
    def ports(self) -> list[int]:
        return [ep.port for ep in self._endpoints]

    # ------------------------------------------------------------------ reading
    def fleet(self) -> Fleet:
        return build_fleet(list(self._vehicles.values()), self.clock.now(), self.config.lost_after_s)

    def sysids(self) -> list[int]:
        return sorted(self._vehicles)

    def record(self, sysid: int) -> VehicleRecord | None:
        """The live record (read it, do not keep it: it changes under you)."""
        return self._vehicles.get(sysid)

    def events(self, since: int = 0) -> tuple[list[LinkEvent], int]:
        """Events numbered ``since`` onwards (as far as the ring buffer holds), and the next number."""
        start = self.events_total - len(self._events)
        skip = max(0, since - start)
        return list(self._events)[skip:], self.events_total

    def _event(self, sysid: int, kind: EventKind, detail: str = "") -> None:
        event = LinkEvent(self.clock.now(), sysid, kind, detail)
        log.log(logging.WARNING if kind in WARN_EVENTS else logging.INFO, "vehicle %d: %s %s", sysid, kind, detail)
        self._events.append(event)
        self.events_total += 1
        for predicate, fut in self._event_waiters:
            if not fut.done() and predicate(event):
                fut.set_result(event)

    async def wait_for_event(self, predicate: Callable[[LinkEvent], bool], timeout_s: float, *,
                             since: int | None = None) -> LinkEvent:
        """The first event matching ``predicate`` (numbered ``since`` or later, if given: events
        already in the ring buffer count), waiting at most ``timeout_s``; TimeoutError otherwise."""
        if since is not None:
            for e in self.events(since)[0]:
                if predicate(e):
                    return e
        fut: asyncio.Future[LinkEvent] = asyncio.get_running_loop().create_future()
        entry = (predicate, fut)
        self._event_waiters.append(entry)
        try:
            return await clock_timeout(self.clock, asyncio.shield(fut), timeout_s)
        finally:
            self._event_waiters.remove(entry)

    async def wait_for_vehicles(self, count: int | None = None, sysids: Iterable[int] | None = None, *,
                                aligned: bool = False, timeout_s: float = 10.0) -> list[int]:
        """Wait (bounded) until ``count`` vehicles or all of ``sysids`` have been heard (and
        aligned, if asked). Returns the sysids seen; raises TimeoutError naming the missing."""
        wanted = set(sysids) if sysids is not None else None

        def ready() -> bool:
            seen = {s for s, r in self._vehicles.items() if not aligned or r.alignment is not None}
            if wanted is not None:
                return wanted <= seen
            return len(seen) >= (count or 1)

        fut: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        if ready():
            fut.set_result(None)
        entry = (ready, fut)
        self._discovery_waiters.append(entry)
        try:
            await clock_timeout(self.clock, asyncio.shield(fut), timeout_s)
        except TimeoutError:
            have = sorted(s for s, r in self._vehicles.items() if not aligned or r.alignment is not None)
            missing = sorted(wanted - set(have)) if wanted is not None else f"{(count or 1) - len(have)} more"
            raise TimeoutError(f"vehicles not {'aligned' if aligned else 'heard'} within {timeout_s} s: "
                               f"missing {missing}, have {have}") from None
        finally:
            self._discovery_waiters.remove(entry)
        return sorted(self._vehicles)

    async def wait_for_state(self, sysid: int, predicate: Callable[[VehicleRecord], bool], timeout_s: float) -> bool:
        """Wait (bounded) until ``predicate(record)`` holds after some message from ``sysid``."""
        rec = self._vehicles.get(sysid)
        if rec is not None and predicate(rec):
            return True
        waiter = _StateWaiter(predicate)
        self._state_waiters.setdefault(sysid, []).append(waiter)
        try:
            await clock_timeout(self.clock, asyncio.shield(waiter.future), timeout_s)
            return True
        except TimeoutError:
            return False
        finally:
            with contextlib.suppress(ValueError):
                self._state_waiters[sysid].remove(waiter)

    # ------------------------------------------------------------------ receiving
    def _on_datagram(self, data: bytes, addr: Address, ep: Endpoint) -> None:
        self.rx_datagrams += 1
        now = self.clock.now()
        key = (ep.port, addr)
        if ep.role == PortRole.GCS and self.config.signing is None:
            # the same vehicle also talks on its API link: count the GCS link as heard, skip parsing
            # (with signing every frame is verified, so that each signing stream stays known)
            hdr = frame_header(data)
            rec = self._vehicles.get(hdr[1]) if hdr is not None else None
            if rec is not None and key in rec.links:
                api_alive = any(p.role == PortRole.API and now - p.last_heard_s < self.config.lost_after_s
                                for p in rec.links.values())
                if api_alive:
                    rec.links[key].last_heard_s = now
                    self.rx_skipped += 1
                    return
        codec = self._codecs.get(key)
        if codec is None:
            if len(self._codecs) >= MAX_PARSERS:
                self._forget_strangers()
            codec = self._codecs[key] = Codec(self.config.system_id, self.config.component_id, self.config.signing,
                                              self._signing_streams)
        for msg in codec.decode(data):
            self._handle(msg, key, ep, addr, codec, now)

    def _forget_strangers(self) -> None:
        """Drop the parsers of addresses that are no vehicle's peer (junk from many source ports
        must not grow the table without bound); their drop counts are kept in ``strangers_rejected``."""
        in_use = {k for rec in self._vehicles.values() for k in rec.links}
        for k in [k for k in self._codecs if k not in in_use]:
            c = self._codecs.pop(k)
            self.strangers_rejected += c.bad_packets + c.signature_rejects
            self.strangers_forgotten += 1

    def _handle(self, msg: MAVLinkMessage, key: tuple[int, Address], ep: Endpoint, addr: Address, codec: Codec,
                now: float) -> None:
        sysid = msg.get_srcSystem()
        msgid = msg.get_msgId()
        if msg.get_srcComponent() != MavComponent.AUTOPILOT1 or sysid == self.config.system_id:
            return
        rec = self._vehicles.get(sysid)
        if rec is None:
            if msgid != MsgId.HEARTBEAT or msg.type == MavType.GCS or msg.autopilot == MavAutopilot.INVALID:
                return
            rec = self._vehicles[sysid] = VehicleRecord(sysid=sysid, first_heard_s=now)
            self._event(sysid, EventKind.DISCOVERED, f"{ep.role}:{ep.port} from {addr[0]}:{addr[1]}")
            self._spawn(self._on_discovered(sysid))
        peer = rec.links.get(key)
        new_peer = peer is None
        if peer is None:
            peer = rec.links[key] = PeerLink(ep, addr, codec)
        peer.stats.update(msg.get_seq(), now)
        rec.signed = msg.get_signed()
        peer.last_heard_s = now
        rec.last_heard_s = now
        if new_peer:
            rec.primary_peer = rec.primary(now, self.config.lost_after_s)
            self._check_duplicate_peers(rec, now)
        if self._tlog is not None:
            self._tlog.write(sysid, int((_UNIX_T0_S + now) * 1e6), bytes(msg.get_msgbuf()))
        handler = _HANDLERS.get(msgid)
        if handler is not None:
            try:
                handler(self, rec, msg, peer, now)
            except (ValueError, OverflowError, TypeError) as exc:  # a well-formed frame with absurd values
                rec.bad_messages += 1
                self._event(sysid, EventKind.STATUSTEXT, f"ignored {msg.get_type()}: {exc}")
                return
        inboxes = self._expect.get((sysid, msgid))
        if inboxes:
            for inbox in inboxes:
                if inbox.predicate is None or inbox.predicate(msg):
                    inbox.queue.put_nowait(msg)
        waiters = self._state_waiters.get(sysid)
        if waiters:
            for w in waiters:
                if not w.future.done() and w.predicate(rec):
                    w.future.set_result(None)

    def _check_duplicate_peers(self, rec: VehicleRecord, now: float) -> None:
        for role in (PortRole.API, PortRole.GCS):
            alive = [p for p in rec.links.values()
                     if p.role == role and now - p.last_heard_s < self.config.lost_after_s]
            if len(alive) >= 2 and not rec.duplicate:
                where = ", ".join(f"{p.addr[0]}:{p.addr[1]}->{p.endpoint.port}" for p in alive)
                self._mark_duplicate(rec, f"sysid {rec.sysid} heard from several addresses ({where})")

    def _mark_duplicate(self, rec: VehicleRecord, reason: str) -> None:
        rec.duplicate = True
        rec.duplicate_reason = reason
        rec.streaming = False
        self._event(rec.sysid, EventKind.DUPLICATE, reason)

    def _on_heartbeat(self, rec: VehicleRecord, msg: MAVLinkMessage, peer: PeerLink, now: float) -> None:
        old_mode, old_armed = rec.custom_mode, rec.armed
        rec.custom_mode = int(msg.custom_mode)
        rec.base_mode = int(msg.base_mode)
        rec.system_status = int(msg.system_status)
        rec.mav_type = int(msg.type)
        rec.autopilot = int(msg.autopilot)
        rec.armed = bool(msg.base_mode & MavModeFlag.SAFETY_ARMED)
        rec.last_heartbeat_s = now
        peer.last_heartbeat_s = now
        if rec.sysid in self._lost:
            self._lost.discard(rec.sysid)
            self._event(rec.sysid, EventKind.REGAINED)
        if rec.custom_mode != old_mode:
            self._event(rec.sysid, EventKind.MODE, rec.flight_mode.name if rec.flight_mode else hex(rec.custom_mode))
            if old_mode == FlightMode.OFFBOARD and rec.streaming:
                self._event(rec.sysid, EventKind.OFFBOARD_LOST, rec.flight_mode.name if rec.flight_mode else "")
        if rec.armed != old_armed:
            self._event(rec.sysid, EventKind.ARMED if rec.armed else EventKind.DISARMED)
        self._check_discovery_waiters()

    def _check_discovery_waiters(self) -> None:
        for ready, fut in self._discovery_waiters:
            if not fut.done() and ready():
                fut.set_result(None)

    def _on_local_position(self, rec: VehicleRecord, msg: MAVLinkMessage, peer: PeerLink, now: float) -> None:
        x, y, z, vx, vy, vz = msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz
        if not (abs(x) <= MAX_LOCAL_POS_M and abs(y) <= MAX_LOCAL_POS_M and abs(z) <= MAX_LOCAL_POS_M
                and abs(vx) <= MAX_SPEED_M_S and abs(vy) <= MAX_SPEED_M_S and abs(vz) <= MAX_SPEED_M_S):
            # NaN fails every comparison: non-finite and absurd values are refused alike. The last
            # believable position is kept (others still avoid it), the vehicle leaves the swarm until
            # its positions are believable again for TELEMETRY_OK_AFTER_S, and the episode is reported
            rec.bad_messages += 1
            fresh = now - rec.telemetry_bad_s >= TELEMETRY_OK_AFTER_S
            rec.telemetry_bad_s = now
            if fresh:
                self._event(rec.sysid, EventKind.STATUSTEXT,
                            f"bad telemetry refused: LOCAL_POSITION_NED pos ({x:.4g}, {y:.4g}, {z:.4g}) m, "
                            f"vel ({vx:.4g}, {vy:.4g}, {vz:.4g}) m/s")
            return
        p, v = rec.pos_local_ned, rec.vel_local_ned
        p[0], p[1], p[2] = x, y, z
        v[0], v[1], v[2] = vx, vy, vz
        rec.local_t_s = now

    def _on_global_position(self, rec: VehicleRecord, msg: MAVLinkMessage, peer: PeerLink, now: float) -> None:
        g = rec.global_deg_m
        g[0], g[1], g[2] = msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3
        rec.relative_alt_m = msg.relative_alt * 1e-3
        rec.heading_deg = msg.hdg * 0.01 if msg.hdg != 65535 else math.nan

    def _on_attitude(self, rec: VehicleRecord, msg: MAVLinkMessage, peer: PeerLink, now: float) -> None:
        a = rec.attitude_rpy_rad
        a[0], a[1], a[2] = msg.roll, msg.pitch, msg.yaw

    def _on_sys_status(self, rec: VehicleRecord, msg: MAVLinkMessage, peer: PeerLink, now: float) -> None:
        rec.battery_voltage_v = msg.voltage_battery * 1e-3 if msg.voltage_battery != 65535 else math.nan
        rec.battery_remaining_pct = float(msg.battery_remaining) if msg.battery_remaining >= 0 else math.nan
        rec.errors_comm = int(msg.errors_comm)

    def _on_extended_sys_state(self, rec: VehicleRecord, msg: MAVLinkMessage, peer: PeerLink, now: float) -> None:
        rec.landed_state = int(msg.landed_state)

    def _on_home_position(self, rec: VehicleRecord, msg: MAVLinkMessage, peer: PeerLink, now: float) -> None:
        rec.home = GeoPoint.from_int(msg.latitude, msg.longitude, msg.altitude)
        rec.home_local_ned = np.array([msg.x, msg.y, msg.z], dtype=float)
        if rec.origin_from != "GPS_GLOBAL_ORIGIN":
            # the origin is where the local frame's zero is: home sits at (x, y, z) in it
            lat, lon, alt = ned_to_geodetic(-rec.home_local_ned, rec.home)
            self._set_origin(rec, GeoPoint(float(lat), float(lon), float(alt)), "HOME_POSITION")

    def _on_gps_global_origin(self, rec: VehicleRecord, msg: MAVLinkMessage, peer: PeerLink, now: float) -> None:
        self._set_origin(rec, GeoPoint.from_int(msg.latitude, msg.longitude, msg.altitude), "GPS_GLOBAL_ORIGIN")

    def _set_origin(self, rec: VehicleRecord, origin: GeoPoint, source: str) -> None:
        if rec.origin == origin and rec.origin_from == source:
            return
        rec.origin = origin
        rec.origin_from = source
        reference = self.reference if self.reference is not None else origin
        if self.reference is None:
            self.reference = origin  # the first vehicle's origin becomes the world's
        rec.alignment = LocalFrameAlignment.between(origin, reference)
        rec.rot_flat = tuple(float(x) for x in rec.alignment.rotation.ravel())
        rec.yaw_offset_rad = rec.alignment.yaw_to_local_rad(0.0)
        off = rec.alignment.offset_ned
        self._event(rec.sysid, EventKind.ALIGNED, f"{source}: origin at N{off[0]:.2f} E{off[1]:.2f} D{off[2]:.2f} m")
        self._check_discovery_waiters()

    def _on_statustext(self, rec: VehicleRecord, msg: MAVLinkMessage, peer: PeerLink, now: float) -> None:
        text = msg.text if isinstance(msg.text, str) else bytes(msg.text).decode("utf-8", "replace")
        rec.statustext.append(text)
        self._event(rec.sysid, EventKind.STATUSTEXT, text)

    # ------------------------------------------------------------------ sending
    def _send(self, rec: VehicleRecord, msg: MAVLinkMessage, peer: PeerLink | None = None) -> bool:
        peer = peer or rec.primary_peer or rec.primary(self.clock.now(), self.config.lost_after_s)
        if peer is None:
            return False
        buf = peer.codec.encode(msg)  # type: ignore[attr-defined]
        peer.endpoint.sendto(buf, peer.addr)
        if self._tlog is not None:
            self._tlog.write(rec.sysid, int((_UNIX_T0_S + self.clock.now()) * 1e6), buf)
        return True

    def _commandable(self, sysid: int) -> tuple[VehicleRecord | None, str]:
        rec = self._vehicles.get(sysid)
        if rec is None:
            return None, f"sysid {sysid} never heard"
        if rec.duplicate:
            return None, f"sysid {sysid} is a duplicate: {rec.duplicate_reason}"
        if rec.primary(self.clock.now(), self.config.lost_after_s) is None:
            return None, f"sysid {sysid} has no link"
        return rec, ""

    @contextlib.contextmanager
    def expect(self, sysid: int, msgid: int, predicate: Callable[[MAVLinkMessage], bool] | None = None
               ) -> Iterator[_Inbox]:
        """Register interest in messages *before* sending the request that provokes them."""
        inbox = _Inbox(predicate)
        lst = self._expect.setdefault((sysid, int(msgid)), [])
        lst.append(inbox)
        try:
            yield inbox
        finally:
            lst.remove(inbox)
            if not lst:
                self._expect.pop((sysid, int(msgid)), None)

    async def command_long(self, sysid: int, command: int, params: Sequence[float] = (), *,
                           timeout_s: float | None = None, attempts: int | None = None) -> CommandResult:
        """Send COMMAND_LONG and wait for its final COMMAND_ACK, re-sending (with an increasing
        ``confirmation``) after each ``timeout_s`` without one, ``attempts`` times in all. At most
        ``commands_in_flight`` commands are outstanding; the rest wait their turn (their timeouts
        start when they are sent)."""
        async with self._command_gate:
            return await self._command_long(sysid, command, params, timeout_s, attempts)

    async def _command_long(self, sysid: int, command: int, params: Sequence[float], timeout_s: float | None,
                            attempts: int | None) -> CommandResult:
        t0 = self.clock.now()
        rec, why = self._commandable(sysid)
        if rec is None:
            return CommandResult(sysid, int(command), CommandOutcome.NOT_SENT, detail=why)
        timeout_s = self._ack_timeout(timeout_s)
        attempts = self.config.command_attempts if attempts is None else attempts
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        our = self.config.system_id

        def matches(m: MAVLinkMessage) -> bool:
            return m.command == command and m.target_system in (0, our)

        with self.expect(sysid, MsgId.COMMAND_ACK, matches) as inbox:
            for attempt in range(attempts):
                msg = mavlink.MAVLink_command_long_message(sysid, MavComponent.AUTOPILOT1, int(command), attempt, *p)
                if not self._send(rec, msg):
                    return CommandResult(sysid, int(command), CommandOutcome.NOT_SENT, attempts=attempt,
                                         detail="no link")
                deadline = self.clock.now() + timeout_s
                while (remaining := deadline - self.clock.now()) > 0:
                    try:
                        ack = await clock_timeout(self.clock, inbox.get(), remaining)
                    except TimeoutError:
                        break
                    try:
                        result: MavResult | int = MavResult(ack.result)
                    except ValueError:
                        result = int(ack.result)
                    if result == MavResult.IN_PROGRESS:
                        deadline = self.clock.now() + self.config.in_progress_timeout_s
                        continue
                    outcome = CommandOutcome.ACCEPTED if result == MavResult.ACCEPTED else CommandOutcome.REJECTED
                    return CommandResult(sysid, int(command), outcome, result, attempt + 1, self.clock.now() - t0)
        return CommandResult(sysid, int(command), CommandOutcome.TIMEOUT, None, attempts, self.clock.now() - t0,
                             f"no COMMAND_ACK after {attempts} x {timeout_s} s")

    def _ack_timeout(self, timeout_s: float | None) -> float:
        t = self.config.command_timeout_s if timeout_s is None else timeout_s
        k = self.clock.speed_factor
        return max(t, self.config.command_timeout_min_wall_s * k) if math.isfinite(k) else t

    async def set_mode(self, sysid: int, mode: FlightMode) -> CommandResult:
        return await self.command_long(sysid, MavCmd.DO_SET_MODE,
                                       (MavModeFlag.CUSTOM_MODE_ENABLED, mode.main, mode.sub))

    async def arm(self, sysid: int, *, force: bool = False) -> CommandResult:
        return await self.command_long(sysid, MavCmd.COMPONENT_ARM_DISARM, (1, ARM_FORCE_MAGIC if force else 0))

    async def disarm(self, sysid: int, *, force: bool = False) -> CommandResult:
        return await self.command_long(sysid, MavCmd.COMPONENT_ARM_DISARM, (0, ARM_FORCE_MAGIC if force else 0))

    async def takeoff(self, sysid: int, alt_amsl_m: float) -> CommandResult:
        """NAV_TAKEOFF to an altitude AMSL (PX4 reads param7 as AMSL; lat/lon NaN: here)."""
        nan = math.nan
        return await self.command_long(sysid, MavCmd.NAV_TAKEOFF, (nan, 0, 0, nan, nan, nan, alt_amsl_m))

    async def land(self, sysid: int) -> CommandResult:
        nan = math.nan
        return await self.command_long(sysid, MavCmd.NAV_LAND, (0, 0, 0, nan, nan, nan, nan))

    async def return_to_launch(self, sysid: int) -> CommandResult:
        return await self.command_long(sysid, MavCmd.NAV_RETURN_TO_LAUNCH)

    async def hold(self, sysid: int) -> CommandResult:
        return await self.set_mode(sysid, FlightMode.AUTO_LOITER)

    async def terminate(self, sysid: int) -> CommandResult:
        return await self.command_long(sysid, MavCmd.DO_FLIGHTTERMINATION, (1,))

    async def set_message_interval(self, sysid: int, msgid: int, rate_hz: float) -> CommandResult:
        """SET_MESSAGE_INTERVAL: ``rate_hz`` > 0 sets, 0 restores the default, < 0 disables."""
        interval_us = -1.0 if rate_hz < 0 else (0.0 if rate_hz == 0 else 1e6 / rate_hz)
        return await self.command_long(sysid, MavCmd.SET_MESSAGE_INTERVAL, (int(msgid), interval_us))

    async def request_message(self, sysid: int, msgid: int) -> CommandResult:
        return await self.command_long(sysid, MavCmd.REQUEST_MESSAGE, (int(msgid),))

    async def param_get(self, sysid: int, name: str, *, timeout_s: float | None = None) -> float | int:
        """The value of parameter ``name`` (decoded with PX4's bytewise encoding)."""
        rec, why = self._commandable(sysid)
        if rec is None:
            raise LookupError(why)
        timeout_s = self._ack_timeout(timeout_s)
        with self.expect(sysid, MsgId.PARAM_VALUE, lambda m: m.param_id == name) as inbox:
            for _ in range(self.config.command_attempts):
                self._send(rec, mavlink.MAVLink_param_request_read_message(
                    sysid, MavComponent.AUTOPILOT1, name.encode("ascii"), -1))
                try:
                    msg = await clock_timeout(self.clock, inbox.get(), timeout_s)
                except TimeoutError:
                    continue
                return _decode_param(msg.param_value, msg.param_type)
        raise TimeoutError(f"no PARAM_VALUE for {name} from sysid {sysid}")

    async def param_set(self, sysid: int, name: str, value: float, param_type: ParamType | None = None, *,
                        timeout_s: float | None = None) -> float | int:
        """Set a parameter; returns the value the vehicle echoes (which may differ if it clamps)."""
        rec, why = self._commandable(sysid)
        if rec is None:
            raise LookupError(why)
        if param_type is None:
            spec = PARAMS_BY_NAME.get(name)
            param_type = spec.type if spec is not None else ParamType.REAL32
        timeout_s = self._ack_timeout(timeout_s)
        wire = encode_param_value(value, param_type)
        with self.expect(sysid, MsgId.PARAM_VALUE, lambda m: m.param_id == name) as inbox:
            for _ in range(self.config.command_attempts):
                self._send(rec, mavlink.MAVLink_param_set_message(
                    sysid, MavComponent.AUTOPILOT1, name.encode("ascii"), wire, int(param_type)))
                try:
                    msg = await clock_timeout(self.clock, inbox.get(), timeout_s)
                except TimeoutError:
                    continue
                return _decode_param(msg.param_value, msg.param_type)
        raise TimeoutError(f"no PARAM_VALUE echo for {name} from sysid {sysid}")

    # ------------------------------------------------------------------ offboard
    def start_stream(self, sysid: int) -> bool:
        """Begin streaming setpoints to ``sysid`` (zero velocity, current heading until the loop
        sets one). Returns False for unknown or duplicate vehicles."""
        rec, _ = self._commandable(sysid)
        if rec is None:
            return False
        if not rec.streaming:
            rec.streaming = True
            rec.stream_started_s = self.clock.now()
            rec.setpoint_vel_ned = (0.0, 0.0, 0.0)
            yaw = float(rec.attitude_rpy_rad[2])
            rec.setpoint_yaw_rad = yaw if math.isfinite(yaw) else 0.0
            rec.setpoint_set_s = self.clock.now()
        return True

    def stop_stream(self, sysid: int) -> None:
        rec = self._vehicles.get(sysid)
        if rec is not None:
            rec.streaming = False

    def streaming_for_s(self, sysid: int) -> float:
        rec = self._vehicles.get(sysid)
        if rec is None or not rec.streaming:
            return 0.0
        return self.clock.now() - rec.stream_started_s

    def set_velocity_setpoints(self, sysids: Sequence[int], vel_ned: np.ndarray, yaw_rad: np.ndarray, *,
                               send_now: bool = False) -> None:
        """Latest world-frame velocity (m/s) and yaw (rad) for streaming vehicles. With
        ``send_now`` they also go out at once (the timer then skips them this period)."""
        now = self.clock.now()
        vel_rows = np.asarray(vel_ned, dtype=float).tolist()
        yaw_list = np.asarray(yaw_rad, dtype=float).tolist()
        batch: list[VehicleRecord] = []
        for k, sysid in enumerate(sysids):
            rec = self._vehicles.get(int(sysid))
            if rec is None or not rec.streaming:
                continue
            vx, vy, vz = vel_rows[k]
            rec.setpoint_vel_ned = (vx, vy, vz)
            rec.setpoint_yaw_rad = yaw_list[k]
            rec.setpoint_set_s = now
            batch.append(rec)
        if send_now:
            self._send_setpoints(batch, now)

    def _send_setpoints(self, recs: list[VehicleRecord], now: float) -> None:
        """Send the latest setpoint of each record: one by one through pymavlink, or for larger
        unsigned batches through the vectorised encoder (byte-identical frames)."""
        recs = [r for r in recs if not r.duplicate]
        if self.config.signing is not None or len(recs) < 8:
            for rec in recs:
                self._send_setpoint(rec, now)
            return
        peers = [rec.primary_peer or rec.primary(now, self.config.lost_after_s) for rec in recs]
        keep = [k for k, p in enumerate(peers) if p is not None]
        recs = [recs[k] for k in keep]
        peers = [peers[k] for k in keep]
        if not recs:
            return
        vel = np.array([r.setpoint_vel_ned for r in recs], dtype=float)
        rot = np.array([r.rot_flat for r in recs], dtype=float).reshape(-1, 3, 3)
        vel_local = np.einsum("nji,nj->ni", rot, vel)  # R^T v
        yaw = np.array([r.setpoint_yaw_rad + r.yaw_offset_rad for r in recs], dtype=float)
        yaw = np.where(np.isfinite(yaw), yaw, 0.0)
        codecs = [p.codec for p in peers]
        seqs = np.array([c.seq for c in codecs], dtype=np.int64)  # type: ignore[attr-defined]
        frames = encode_setpoints_v2(seqs, self.config.system_id, self.config.component_id, int(now * 1000),
                                     np.array([r.sysid for r in recs]), vel_local, yaw, int(VELOCITY_YAW_TYPEMASK),
                                     int(MavFrame.LOCAL_NED))
        t_us = int((_UNIX_T0_S + now) * 1e6)
        hook = self.send_hook
        for rec, peer, codec, frame in zip(recs, peers, codecs, frames, strict=True):
            codec.advance_seq()  # type: ignore[attr-defined]
            peer.endpoint.sendto(frame, peer.addr)
            if self._tlog is not None:
                self._tlog.write(rec.sysid, t_us, frame)
            rec.setpoint_sent_s = now
            rec.setpoints_sent += 1
            if hook is not None:
                hook(rec.sysid, time.perf_counter())
        self.setpoints_sent += len(recs)

    def _send_setpoint(self, rec: VehicleRecord, now: float) -> None:
        if rec.duplicate:
            return
        # world -> local: v_local = R^T v_world (R maps local to world), with plain floats
        wx, wy, wz = rec.setpoint_vel_ned
        r = rec.rot_flat
        vx = r[0] * wx + r[3] * wy + r[6] * wz
        vy = r[1] * wx + r[4] * wy + r[7] * wz
        vz = r[2] * wx + r[5] * wy + r[8] * wz
        yaw = rec.setpoint_yaw_rad + rec.yaw_offset_rad
        msg = mavlink.MAVLink_set_position_target_local_ned_message(
            int(now * 1000) & 0xFFFFFFFF, rec.sysid, MavComponent.AUTOPILOT1, MavFrame.LOCAL_NED,
            VELOCITY_YAW_TYPEMASK, 0.0, 0.0, 0.0, vx, vy, vz, 0.0, 0.0, 0.0,
            yaw if math.isfinite(yaw) else 0.0, 0.0)
        if self._send(rec, msg):
            rec.setpoint_sent_s = now
            rec.setpoints_sent += 1
            self.setpoints_sent += 1
            if self.send_hook is not None:
                self.send_hook(rec.sysid, time.perf_counter())

    async def _offboard_task(self) -> None:
        """Re-send each streaming vehicle's latest setpoint when it falls due.

        The timer wakes four times per period. A vehicle is due one period after its last send;
        while the loop itself is feeding it (``send_now`` within the last period) the timer waits
        a little longer (period + grain/2), so that the loop's sends replace the timer's instead
        of adding to them. Either way the wire rate stays at ``offboard_rate_hz`` (or the loop's
        rate if that is higher) and no gap exceeds 1.25 periods.
        """
        period = 1.0 / self.config.offboard_rate_hz
        grain = period / 4.0
        due_free = period - grain / 2.0
        due_fed = period + grain / 2.0
        next_t = self.clock.now()
        while self._running:
            now = self.clock.now()
            self.offboard_ticks += 1
            due: list[VehicleRecord] = []
            for rec in list(self._vehicles.values()):
                if not rec.streaming:
                    continue
                since = now - rec.setpoint_sent_s
                fed = rec.setpoint_sent_s == rec.setpoint_set_s and now - rec.setpoint_set_s < period
                if since >= (due_fed if fed else due_free):
                    due.append(rec)
            if due:
                self._send_setpoints(due, now)
            next_t += grain
            if next_t < self.clock.now():  # fell behind: do not burst to catch up
                self.offboard_late += 1
                next_t = self.clock.now() + grain
            await self.clock.sleep_until(next_t)

    # ------------------------------------------------------------------ periodic
    async def _heartbeat_task(self) -> None:
        period = 1.0 / self.config.heartbeat_hz
        while self._running:
            now = self.clock.now()
            hb = mavlink.MAVLink_heartbeat_message(MavType.GCS, MavAutopilot.INVALID, 0, 0, MavState.ACTIVE, 3)
            for rec in list(self._vehicles.values()):
                for peer in rec.links.values():
                    if now - peer.last_heard_s < self.config.lost_after_s:
                        self._send(rec, hb, peer)
            await self.clock.sleep(period)

    async def _housekeeping_task(self) -> None:
        """10 Hz: lost/regained, duplicates, alignment re-requests, tlog flush."""
        last_request: dict[int, float] = {}
        while self._running:
            now = self.clock.now()
            lost_after = self.config.lost_after_s
            for rec in list(self._vehicles.values()):
                rec.primary_peer = rec.primary(now, lost_after)
                if now - rec.last_heartbeat_s >= lost_after and rec.sysid not in self._lost:
                    self._lost.add(rec.sysid)
                    self._event(rec.sysid, EventKind.LOST, f"no HEARTBEAT for {now - rec.last_heartbeat_s:.2f} s")
                for peer in rec.links.values():
                    if not rec.duplicate and peer.stats.interleaving(now):
                        self._mark_duplicate(rec, f"sysid {rec.sysid}: sequence numbers interleave from "
                                             f"{peer.addr[0]}:{peer.addr[1]} (two senders)")
                if rec.duplicate:
                    alive = [p for p in rec.links.values() if now - p.last_heard_s < lost_after]
                    roles = [p.role for p in alive]
                    if (len(roles) == len(set(roles)) and not any(p.stats.interleaving(now) for p in alive)
                            and now - max((p.stats.backwards[-1] for p in alive if p.stats.backwards),
                                          default=-math.inf) > 5.0):
                        rec.duplicate = False
                        self._event(rec.sysid, EventKind.DUPLICATE_CLEARED, "one sender again")
                if rec.alignment is None and now - last_request.get(rec.sysid, -math.inf) > 2.0 and \
                        rec.sysid not in self._lost:
                    last_request[rec.sysid] = now
                    self._spawn(self._request_origin(rec.sysid))
            if self._tlog is not None:
                self._tlog.flush()
            await self.clock.sleep(0.1)

    async def _request_origin(self, sysid: int) -> None:
        for msgid in (MsgId.GPS_GLOBAL_ORIGIN, MsgId.HOME_POSITION):
            rec = self._vehicles.get(sysid)
            if rec is None or rec.alignment is not None and msgid == MsgId.GPS_GLOBAL_ORIGIN:
                return
            await self.request_message(sysid, msgid)

    async def _on_discovered(self, sysid: int) -> None:
        for msgid, rate in self.config.message_rates_hz:
            await self.set_message_interval(sysid, msgid, rate)
        await self._request_origin(sysid)


def _decode_param(wire: float, param_type: int) -> float | int:
    try:
        return decode_param_value(wire, ParamType(param_type))
    except ValueError:
        return float(wire)


_HANDLERS: dict[int, Callable[[Link, VehicleRecord, MAVLinkMessage, PeerLink, float], None]] = {
    MsgId.HEARTBEAT: Link._on_heartbeat,
    MsgId.LOCAL_POSITION_NED: Link._on_local_position,
    MsgId.GLOBAL_POSITION_INT: Link._on_global_position,
    MsgId.ATTITUDE: Link._on_attitude,
    MsgId.SYS_STATUS: Link._on_sys_status,
    MsgId.EXTENDED_SYS_STATE: Link._on_extended_sys_state,
    MsgId.HOME_POSITION: Link._on_home_position,
    MsgId.GPS_GLOBAL_ORIGIN: Link._on_gps_global_origin,
    MsgId.STATUSTEXT: Link._on_statustext,
}
