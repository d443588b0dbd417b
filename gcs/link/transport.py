"""Datagram endpoints: the only place that touches sockets.

An :class:`Endpoint` is one bound UDP socket with a role (the API/offboard ports 14540..14549 or
the GCS port 14550). It hands every datagram to a handler and sends to any address. Tests wrap
endpoints to inject faults (gcs/chaos/wire.py: loss, delay, duplicates, reordering); the link never knows.
"""

from __future__ import annotations

import asyncio
import enum
import select
import socket
from collections.abc import Awaitable, Callable
from typing import Protocol

__all__ = ["Address", "DatagramHandler", "Endpoint", "EndpointFactory", "PortRole",
           "UdpEndpoint", "drain_ready", "open_udp_endpoint"]

Address = tuple[str, int]
"""A remote (host, port)."""


class PortRole(enum.StrEnum):
    API = "api"  # PX4's offboard/API link (remote ports 14540..14549)
    GCS = "gcs"  # PX4's GCS link (remote port 14550)


class Endpoint(Protocol):
    port: int
    role: PortRole

    def sendto(self, data: bytes, addr: Address) -> None: ...

    def close(self) -> None: ...


DatagramHandler = Callable[[bytes, Address, "Endpoint"], None]
EndpointFactory = Callable[[str, int, PortRole, DatagramHandler], Awaitable[Endpoint]]


RECV_BUFFER_BYTES = 8 << 20  # one shared port (14549) carries every vehicle above the tenth
RECV_BATCH = 512  # datagrams drained per readiness callback
DRAIN_BATCHES = 64  # batches one poll may read (32 768 datagrams: 254 vehicles for seconds)


class UdpEndpoint:
    """A non-blocking UDP socket read with ``loop.add_reader``, draining every queued datagram
    per wake-up. (asyncio's datagram transport reads one datagram per loop iteration, which on a
    port shared by hundreds of vehicles lets the kernel queue grow into seconds of latency.)"""

    def __init__(self, sock: socket.socket, role: PortRole, handler: DatagramHandler) -> None:
        self._sock = sock
        self.port = int(sock.getsockname()[1])
        self.role = role
        self._handler = handler
        self._loop = asyncio.get_running_loop()
        self._closed = False
        self.send_errors = 0
        self.recv_errors = 0
        self._watched = True
        self.received = 0  # datagrams handed to the handler, on arrival or by drain()
        self._loop.add_reader(sock.fileno(), self._on_readable)

    def watch(self, on: bool) -> None:
        """Read on readiness (the default), or only when :meth:`drain` is called (a caller that
        drains at a fixed rate saves the event loop a wake-up per burst of datagrams)."""
        if on == self._watched or self._closed:
            return
        self._watched = on
        if on:
            self._loop.add_reader(self._sock.fileno(), self._on_readable)
        else:
            self._loop.remove_reader(self._sock.fileno())

    def fileno(self) -> int:
        return -1 if self._closed else self._sock.fileno()

    def drain(self) -> None:
        """Hand every queued datagram to the handler now: batches of ``RECV_BATCH`` until the
        socket is empty (at most ``DRAIN_BATCHES`` of them, so a sender faster than the handler
        cannot hold the caller forever)."""
        for _ in range(DRAIN_BATCHES):
            if self._closed or self._read(RECV_BATCH):
                return

    def _on_readable(self) -> None:
        self._read(RECV_BATCH)  # what is left makes the socket readable again

    def _read(self, limit: int) -> bool:
        """Up to ``limit`` datagrams to the handler; True once the socket is empty. An error
        reported on the socket (an ICMP port unreachable from a vehicle that went away) is
        counted and read past: the datagrams queued behind it are still there."""
        recv = self._sock.recvfrom
        for _ in range(limit):
            try:
                data, addr = recv(65535)
            except (BlockingIOError, InterruptedError):
                return True
            except OSError:
                if self._closed:
                    return True
                self.recv_errors += 1
                continue
            self.received += 1
            self._handler(data, (addr[0], addr[1]), self)
        return False

    def sendto(self, data: bytes, addr: Address) -> None:
        if self._closed:
            return
        try:
            self._sock.sendto(data, addr)
        except OSError:  # full send buffer or an unreachable peer: a lost datagram, as UDP allows
            self.send_errors += 1

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            if self._watched:
                self._loop.remove_reader(self._sock.fileno())
            self._sock.close()


def drain_ready(endpoints: list[UdpEndpoint]) -> None:
    """Drain those of ``endpoints`` that have datagrams queued: one ``select`` for all of them
    instead of a failing ``recvfrom`` on each idle socket."""
    fds = {ep.fileno(): ep for ep in endpoints}
    fds.pop(-1, None)
    if not fds:
        return
    try:
        ready, _, _ = select.select(list(fds), [], [], 0.0)
    except ValueError:  # a descriptor at or above FD_SETSIZE (1024): select cannot watch it
        ready = list(fds)  # drain them all; an idle socket costs one failing recvfrom
    for fd in ready:
        fds[fd].drain()


async def open_udp_endpoint(host: str, port: int, role: PortRole, handler: DatagramHandler) -> Endpoint:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        # a deep receive queue rides out bursts (hundreds of ACKs at once) while the loop is busy;
        # the kernel caps SO_RCVBUF at rmem_max, SO_RCVBUFFORCE (root only) goes beyond it
        for opt in (getattr(socket, "SO_RCVBUFFORCE", None), socket.SO_RCVBUF):
            if opt is None:
                continue
            try:
                sock.setsockopt(socket.SOL_SOCKET, opt, RECV_BUFFER_BYTES)
                break
            except OSError:
                continue
        sock.setblocking(False)
        sock.bind((host, port))
    except OSError:
        sock.close()
        raise
    return UdpEndpoint(sock, role, handler)
