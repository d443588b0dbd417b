"""gcs.link.transport: a poll drains a socket completely (past the per-wake-up batch and past an
error reported on the socket), select's descriptor limit is no failure, and a socket shared by
many vehicles stays read on arrival between polls."""

from __future__ import annotations

import socket

import pytest

from gcs.link import transport
from gcs.link.transport import RECV_BATCH, PortRole, UdpEndpoint, drain_ready, open_udp_endpoint


async def _endpoint(got: list[bytes]) -> UdpEndpoint:
    ep = await open_udp_endpoint("127.0.0.1", 0, PortRole.API, lambda data, addr, e: got.append(data))
    assert isinstance(ep, UdpEndpoint)
    ep.watch(False)  # read by drain() only
    return ep


def _send(port: int, n: int) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for i in range(n):
            s.sendto(i.to_bytes(4, "little"), ("127.0.0.1", port))  # loopback: queued on return


async def test_drain_reads_more_than_one_batch() -> None:
    got: list[bytes] = []
    ep = await _endpoint(got)
    try:
        n = RECV_BATCH + 300
        _send(ep.port, n)
        ep.drain()
        assert len(got) == n and ep.received == n
        assert [int.from_bytes(d, "little") for d in got] == list(range(n))
    finally:
        ep.close()


class _ScriptedSocket:
    """recvfrom by script: bytes are datagrams, exceptions are raised (what a real socket does
    after an ICMP error with IP_RECVERR, or on other platforms); then empty."""

    def __init__(self, real: socket.socket, script: list[object]) -> None:
        self._real, self._script = real, list(script)

    def recvfrom(self, size: int) -> tuple[bytes, tuple[str, int]]:
        if not self._script:
            raise BlockingIOError
        item = self._script.pop(0)
        if isinstance(item, BaseException):
            raise item
        assert isinstance(item, bytes)
        return item, ("127.0.0.1", 9)

    def __getattr__(self, name: str) -> object:
        return getattr(self._real, name)


async def test_drain_reads_past_an_error_reported_on_the_socket() -> None:
    got: list[bytes] = []
    ep = await _endpoint(got)
    real = ep._sock
    try:
        ep._sock = _ScriptedSocket(real, [b"a", ConnectionRefusedError(), b"b", b"c"])  # type: ignore[assignment]
        ep.drain()
        assert got == [b"a", b"b", b"c"] and ep.recv_errors == 1
    finally:
        ep._sock = real
        ep.close()


async def test_select_limit_falls_back_to_draining_every_socket(monkeypatch: pytest.MonkeyPatch) -> None:
    got: list[bytes] = []
    a, b = await _endpoint(got), await _endpoint(got)

    def over_fd_setsize(*args: object) -> object:
        raise ValueError("filedescriptor out of range in select()")

    try:
        _send(a.port, 3)
        _send(b.port, 4)
        monkeypatch.setattr(transport.select, "select", over_fd_setsize)
        drain_ready([a, b])
        assert len(got) == 7
    finally:
        a.close()
        b.close()
