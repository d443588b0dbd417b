"""The fault wrappers themselves, over loopback UDP between two plain sockets (no vehicles)."""

from __future__ import annotations

import asyncio
import itertools
import socket

from pymavlink.dialects.v20 import common as mavlink

from gcs.chaos.wire import (
    CommandSpyFactory,
    DelayEndpointFactory,
    DuplicateEndpointFactory,
    ReorderEndpointFactory,
    SeededLossEndpointFactory,
)
from gcs.link.transport import PortRole


class _Sink(asyncio.DatagramProtocol):
    def __init__(self) -> None:
        self.got: list[bytes] = []
        self.more = asyncio.Event()

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        self.got.append(data)
        self.more.set()

    async def wait_for(self, n: int, timeout_s: float = 5.0) -> None:
        async with asyncio.timeout(timeout_s):
            while len(self.got) < n:
                self.more.clear()
                await self.more.wait()


async def _pair(factory):
    loop = asyncio.get_running_loop()
    sink = _Sink()
    transport, _ = await loop.create_datagram_endpoint(lambda: sink, local_addr=("127.0.0.1", 0))
    # a burst of hundreds of datagrams must not overflow the receiving socket (that would be a
    # loss the wrappers did not cause)
    transport.get_extra_info("socket").setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
    received: list[bytes] = []
    ep = await factory("127.0.0.1", 0, PortRole.API, lambda d, a, e: received.append(d))
    return ep, sink, transport.get_extra_info("sockname"), transport, received


async def test_delay_holds_every_datagram_and_jitter_reorders() -> None:
    f = DelayEndpointFactory(0.05, 0.04, seed=1)
    ep, sink, addr, tr, _ = await _pair(f)
    loop = asyncio.get_running_loop()
    t0 = loop.time()
    for k in range(200):
        ep.sendto(k.to_bytes(2, "big"), addr)
    assert not sink.got  # nothing leaves before its delay
    await sink.wait_for(200)
    order = [int.from_bytes(b, "big") for b in sink.got]
    assert sorted(order) == list(range(200))  # none lost, none duplicated
    assert order != list(range(200))  # +-40 ms jitter on a burst reorders it
    assert loop.time() - t0 >= 0.01
    ep.close()
    tr.close()


async def test_duplicates_and_reordering_compose() -> None:
    dup = DuplicateEndpointFactory(0.3, seed=2)
    f = ReorderEndpointFactory(0.3, seed=3, inner=dup)
    ep, sink, addr, tr, _ = await _pair(f)
    for k in range(200):
        ep.sendto(k.to_bytes(2, "big"), addr)
        if k % 20 == 19:
            await asyncio.sleep(0)  # let the receiver drain
    # (the last held datagram is released after max_hold_s, 50 ms: a bounded wait for it)
    await sink.wait_for(200 + dup.duplicated)
    order = [int.from_bytes(b, "big") for b in sink.got]
    assert set(order) == set(range(200))
    assert dup.duplicated > 30 and len(order) == 200 + dup.duplicated
    assert f.reordered > 20
    swaps = sum(1 for a, b in itertools.pairwise(order) if b < a)
    assert swaps >= f.reordered // 2
    ep.close()
    tr.close()


async def test_spy_decodes_command_long_ids_and_targets() -> None:
    spy = CommandSpyFactory()
    ep, sink, addr, tr, _ = await _pair(spy)
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    ep.sendto(mavlink.MAVLink_command_long_message(7, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(mav), addr)
    ep.sendto(mavlink.MAVLink_command_long_message(3, 1, 176, 0, 1, 6, 0, 0, 0, 0, 0).pack(mav), addr)
    ep.sendto(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(mav), addr)
    await sink.wait_for(3)
    assert spy.commands == [(7, 400), (3, 176)]
    assert spy.sent(400) == 1 and spy.sent(22) == 0
    ep.close()
    tr.close()


async def test_seeded_loss_gives_each_peer_the_same_fate_however_datagrams_interleave(port_offset: int) -> None:
    """Two peers' datagrams interleaved two different ways: the k-th datagram of each peer is lost
    in both runs or in neither, the loss rate is the one asked for, and p = 0 loses nothing."""
    async def run(order: list[int], p: float, shift: int) -> dict[int, list[int]]:
        f = SeededLossEndpointFactory(p, p, seed=7)
        loop = asyncio.get_running_loop()
        sinks, peers = [], []
        for i in range(2):  # two vehicles' API ports (14580+i) and the GCS's (14540), offset
            sink = _Sink()
            tr, _ = await loop.create_datagram_endpoint(lambda s=sink: s, local_addr=("127.0.0.1",
                                                                                   14580 + i + port_offset + shift))
            tr.get_extra_info("socket").setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
            sinks.append(sink)
            peers.append(tr)
        ep = await f("127.0.0.1", 14540 + port_offset + shift, PortRole.API, lambda d, a, e: None)
        count = [0, 0]
        for who in order:
            ep.sendto(count[who].to_bytes(2, "big"), peers[who].get_extra_info("sockname"))
            count[who] += 1
            if sum(count) % 50 == 0:
                await asyncio.sleep(0)
        assert f.dropped_tx + f.passed == len(order)
        async with asyncio.timeout(5.0):  # every datagram that passed arrives (loopback loses none)
            while sum(len(k.got) for k in sinks) < f.passed:
                await asyncio.sleep(0.01)
        got = {who: sorted(int.from_bytes(b, "big") for b in sinks[who].got) for who in (0, 1)}
        ep.close()
        for tr in peers:
            tr.close()
        return got

    interleaved = [0, 1] * 300
    grouped = [0] * 300 + [1] * 300
    # (the second run shifted by 3 ports: the fates follow relative ports, not the offset)
    a, b = await run(interleaved, 0.3, 0), await run(grouped, 0.3, 3)
    assert a == b
    for who in (0, 1):
        assert 0.2 < 1 - len(a[who]) / 300 < 0.4
    clean = await run(interleaved, 0.0, 6)
    assert clean == {0: list(range(300)), 1: list(range(300))}
