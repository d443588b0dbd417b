"""Faults on the wire, as wrappers around the link's endpoint factory (composition, no ``if``s in
the link): delay with jitter, duplicated datagrams, reordered datagrams, and a spy that records
which commands went out, and seeded loss that does not depend on how datagrams interleave: the
one fault-injection stack of the project (the link ships none). Each wraps another
``EndpointFactory`` (default: the real UDP one), so they stack with each other.

Delays are in wall-clock seconds (the sockets know nothing of the simulation's speed factor):
the fault runner divides simulated delays by the speed factor before building these.
"""

from __future__ import annotations

import asyncio
import random
import struct
import zlib

from gcs.clock import Clock
from gcs.link.codec import frame_header, split_frames
from gcs.link.transport import (
    Address,
    DatagramHandler,
    Endpoint,
    EndpointFactory,
    PortRole,
    open_udp_endpoint,
)

__all__ = ["CommandSpyFactory", "DelayEndpointFactory", "DuplicateEndpointFactory", "ReorderEndpointFactory",
           "PositionTapFactory", "SeededLossEndpointFactory"]

_MSGID_COMMAND_LONG = 76


class _Wrapped:
    """An endpoint whose ``sendto`` goes through ``send`` (set by the factory)."""

    def __init__(self, inner: Endpoint) -> None:
        self._inner = inner

    @property
    def port(self) -> int:
        return self._inner.port

    @property
    def role(self) -> PortRole:
        return self._inner.role

    def raw_send(self, data: bytes, addr: Address) -> None:
        self._inner.sendto(data, addr)

    def sendto(self, data: bytes, addr: Address) -> None:  # overridden per wrapper
        self._inner.sendto(data, addr)

    def close(self) -> None:
        self._inner.close()


class _Factory:
    """Common shape: ``rx(data, addr, deliver)`` and ``tx(data, addr, send)`` decide what happens."""

    def __init__(self, inner: EndpointFactory = open_udp_endpoint) -> None:
        self._inner = inner
        self.endpoints: list[_Wrapped] = []

    def rx(self, data: bytes, addr: Address, deliver) -> None:
        deliver(data, addr)

    def tx(self, data: bytes, addr: Address, send) -> None:
        send(data, addr)

    async def __call__(self, host: str, port: int, role: PortRole, handler: DatagramHandler) -> Endpoint:
        outer: list[_Wrapped] = []

        def on_rx(data: bytes, addr: Address, _ep: Endpoint) -> None:
            self.rx(data, addr, lambda d, a: handler(d, a, outer[0]))

        inner = await self._inner(host, port, role, on_rx)
        wrapped = _Wrapped(inner)
        wrapped.sendto = lambda data, addr: self.tx(data, addr, wrapped.raw_send)  # type: ignore[method-assign]
        outer.append(wrapped)
        self.endpoints.append(wrapped)
        return wrapped


class DelayEndpointFactory(_Factory):
    """Each datagram, both ways, is held for ``delay_s`` plus a uniform jitter in
    [-jitter_s, +jitter_s] (never below zero). Jitter larger than the spacing of datagrams
    reorders them, as a congested network does. Without ``clock`` the times are wall seconds;
    with one (the fault's lockstep clock) they are that clock's, so a datagram is delivered when
    simulated time reaches its due time however fast the box lets time run."""

    def __init__(self, delay_s: float, jitter_s: float = 0.0, *, seed: int = 0,
                 inner: EndpointFactory = open_udp_endpoint, clock: Clock | None = None) -> None:
        super().__init__(inner)
        if delay_s < 0 or jitter_s < 0:
            raise ValueError("delay_s and jitter_s must be >= 0")
        self.delay_s, self.jitter_s = delay_s, jitter_s
        self.clock = clock
        self._rng = random.Random(seed)
        self._held: set[asyncio.Task[None]] = set()
        self.delayed = 0
        self.delivered = 0  # on the clock: datagrams delivered, and their delays summed (clock seconds)
        self.delay_sum_s = 0.0

    def _later(self, fn, data: bytes, addr: Address) -> None:
        wait = max(0.0, self.delay_s + self._rng.uniform(-self.jitter_s, self.jitter_s))
        self.delayed += 1
        if self.clock is None:
            asyncio.get_running_loop().call_later(wait, fn, data, addr)
            return
        task = asyncio.ensure_future(self._at(self.clock.now(), wait, fn, data, addr))
        self._held.add(task)
        task.add_done_callback(self._held.discard)

    async def _at(self, sent_s: float, wait_s: float, fn, data: bytes, addr: Address) -> None:
        assert self.clock is not None
        await self.clock.sleep_until(sent_s + wait_s)  # a deadline the lockstep clock moves time to
        self.delivered += 1
        self.delay_sum_s += self.clock.now() - sent_s
        fn(data, addr)

    def mean_delay_ms(self) -> float | None:
        """The mean delay the datagrams had on the clock (None without one)."""
        return round(1e3 * self.delay_sum_s / self.delivered, 1) if self.delivered else None

    def rx(self, data: bytes, addr: Address, deliver) -> None:
        self._later(deliver, data, addr)

    def tx(self, data: bytes, addr: Address, send) -> None:
        self._later(send, data, addr)


class DuplicateEndpointFactory(_Factory):
    """Each datagram, both ways, is delivered twice with probability ``p``."""

    def __init__(self, p: float, *, seed: int = 0, inner: EndpointFactory = open_udp_endpoint) -> None:
        super().__init__(inner)
        self.p = p
        self._rng = random.Random(seed)
        self.duplicated = 0

    def rx(self, data: bytes, addr: Address, deliver) -> None:
        deliver(data, addr)
        if self._rng.random() < self.p:
            self.duplicated += 1
            deliver(data, addr)

    def tx(self, data: bytes, addr: Address, send) -> None:
        send(data, addr)
        if self._rng.random() < self.p:
            self.duplicated += 1
            send(data, addr)


class ReorderEndpointFactory(_Factory):
    """With probability ``p`` a datagram is held back and delivered right after the next one
    to the same address (or after ``max_hold_s`` wall seconds if none follows): adjacent swaps."""

    def __init__(self, p: float, *, max_hold_s: float = 0.05, seed: int = 0,
                 inner: EndpointFactory = open_udp_endpoint) -> None:
        super().__init__(inner)
        self.p, self.max_hold_s = p, max_hold_s
        self._rng = random.Random(seed)
        self._held: dict[tuple[str, Address], tuple[bytes, asyncio.TimerHandle]] = {}
        self.reordered = 0

    def _pass(self, way: str, data: bytes, addr: Address, out) -> None:
        key = (way, addr)
        held = self._held.pop(key, None)
        if held is None and self._rng.random() < self.p:
            handle = asyncio.get_running_loop().call_later(self.max_hold_s, self._flush, key, out)
            self._held[key] = (data, handle)
            return
        out(data, addr)
        if held is not None:
            held[1].cancel()
            self.reordered += 1
            out(held[0], addr)

    def _flush(self, key: tuple[str, Address], out) -> None:
        held = self._held.pop(key, None)
        if held is not None:
            out(held[0], key[1])

    def rx(self, data: bytes, addr: Address, deliver) -> None:
        self._pass("rx", data, addr, deliver)

    def tx(self, data: bytes, addr: Address, send) -> None:
        self._pass("tx", data, addr, send)


class CommandSpyFactory(_Factory):
    """Records (target sysid, MAV_CMD) of every COMMAND_LONG the link sends: lets a test prove
    that a GCS re-attaching to a flying fleet never sent ARM or TAKEOFF."""

    def __init__(self, inner: EndpointFactory = open_udp_endpoint) -> None:
        super().__init__(inner)
        self.commands: list[tuple[int, int]] = []

    def tx(self, data: bytes, addr: Address, send) -> None:
        for frame in split_frames(data):
            hdr = frame_header(frame)
            if hdr is not None and hdr[3] == _MSGID_COMMAND_LONG and frame[0] == 0xFD:
                payload = frame[10:10 + frame[1]] + bytes(33)  # MAVLink 2 trims trailing zeros
                command = struct.unpack_from("<H", payload, 28)[0]
                self.commands.append((payload[30], command))
        send(data, addr)

    def sent(self, command: int) -> int:
        return sum(1 for _, c in self.commands if c == int(command))


class SeededLossEndpointFactory(_Factory):
    """Drops each datagram with probability ``loss_rx`` (in) or ``loss_tx`` (out), with one random
    stream per direction and peer, the peer named by its port relative to the endpoint's (14580+i against 14540 on the API
    link: ``40 + i`` whatever the port offset). The k-th datagram between the GCS and vehicle i
    therefore has the same fate in every run with the same ``seed``, however the datagrams of
    different vehicles interleave in time and whichever port block the run got. The rates are
    read per datagram, so they may be changed at any time (0 during bring-up, say)."""

    def __init__(self, loss_rx: float, loss_tx: float, *, seed: int = 0,
                 inner: EndpointFactory = open_udp_endpoint) -> None:
        super().__init__(inner)
        self.loss_rx, self.loss_tx, self.seed = loss_rx, loss_tx, seed
        self._streams: dict[tuple[str, int], random.Random] = {}
        self.dropped_rx = 0
        self.dropped_tx = 0
        self.passed = 0

    def _lost(self, way: str, local_port: int, addr: Address, p: float) -> bool:
        key = (way, int(addr[1]) - local_port)  # 40+i on the API link, 4020+i on the GCS link
        rng = self._streams.get(key)
        if rng is None:
            rng = self._streams[key] = random.Random(zlib.crc32(repr((self.seed, *key)).encode()))
        return rng.random() < p  # drawn even at p = 0: a stream's k-th draw is its k-th datagram

    async def __call__(self, host: str, port: int, role: PortRole, handler: DatagramHandler) -> Endpoint:
        outer: list[_Wrapped] = []

        def on_rx(data: bytes, addr: Address, _ep: Endpoint) -> None:
            if self._lost("rx", outer[0].port, addr, self.loss_rx):
                self.dropped_rx += 1
                return
            self.passed += 1
            handler(data, addr, outer[0])

        def on_tx(data: bytes, addr: Address) -> None:
            if self._lost("tx", outer[0].port, addr, self.loss_tx):
                self.dropped_tx += 1
                return
            self.passed += 1
            outer[0].raw_send(data, addr)

        inner = await self._inner(host, port, role, on_rx)
        wrapped = _Wrapped(inner)
        wrapped.sendto = on_tx  # type: ignore[method-assign]
        outer.append(wrapped)
        self.endpoints.append(wrapped)
        return wrapped


_MSGID_LOCAL_POSITION_NED = 32


class PositionTapFactory(_Factory):
    """Records every LOCAL_POSITION_NED that reaches the socket, before any fault wrapped
    around this factory drops it: per sysid, the latest (arrival time, local position,
    velocity). The chaos runner measures the pairs' *true* separation from it (what the
    vehicles reported, every report), beside the GCS's own view (what got through).
    ``now`` gives the arrival time on the GCS's clock (set it once the clock exists; nothing is
    recorded before)."""

    def __init__(self, now=None, inner: EndpointFactory = open_udp_endpoint) -> None:
        super().__init__(inner)
        self.now = now
        self.latest: dict[int, tuple[float, tuple[float, float, float], tuple[float, float, float]]] = {}

    def rx(self, data: bytes, addr: Address, deliver) -> None:
        for frame in split_frames(data) if self.now is not None else ():
            hdr = frame_header(frame)
            if hdr is not None and hdr[3] == _MSGID_LOCAL_POSITION_NED and frame[0] == 0xFD:
                payload = frame[10:10 + frame[1]] + bytes(28)  # MAVLink 2 trims trailing zeros
                _t_ms, x, y, z, vx, vy, vz = struct.unpack_from("<I6f", payload, 0)
                self.latest[hdr[1]] = (self.now(), (x, y, z), (vx, vy, vz))
        deliver(data, addr)
