"""gcs.link: ``Link.poll`` (what ``SwarmLoop.run`` does before each tick) reads the sockets in
one batch and stops reading them on arrival, unless something awaits a reply; an expectation
(a command's ACK) turns reading on arrival back on at once, and ``stop_polling`` for good."""

from __future__ import annotations

import asyncio

from test_link_scripted import FAST, REF, _wait_for, config, peer

from gcs.clock import RealClock
from gcs.link import Link
from gcs.link.enums import MsgId


async def test_poll_reads_in_one_batch_and_a_wait_for_a_reply_reads_on_arrival() -> None:
    async with Link(config(), clock=RealClock(FAST), reference=REF) as link:
        p = await peer(link, 1)
        try:
            await link.wait_for_vehicles(sysids=[1], aligned=True, timeout_s=8.0)
            await _wait_for(lambda: not link.core.expectations)  # its bring-up's requests are answered
            link.poll()  # nobody waits for anything: from now on the sockets are read by poll()
            rx = link.rx_datagrams
            sent = p.mav.seq
            await _wait_for(lambda: (p.mav.seq - sent) % 256 >= 6)  # six more frames are queued
            assert link.rx_datagrams == rx  # none read on arrival
            link.poll()
            assert link.rx_datagrams >= rx + 6  # all of them, in this call
            # a command's expectation: the HEARTBEAT arrives with no poll
            with link.core.expect(1, int(MsgId.HEARTBEAT)) as inbox:
                msg = await asyncio.wait_for(inbox.queue.get(), timeout=2.0)
            assert msg.get_srcSystem() == 1
            link.poll()  # the wait is over: back to batches
            rx = link.rx_datagrams
            sent = p.mav.seq
            await _wait_for(lambda: (p.mav.seq - sent) % 256 >= 2)
            assert link.rx_datagrams == rx
            link.stop_polling()
            await _wait_for(lambda: link.rx_datagrams >= rx + 2)  # on arrival again
        finally:
            p.close()


async def test_a_socket_busy_since_the_last_poll_stays_read_on_arrival() -> None:
    """A port many vehicles share carries hundreds of datagrams a period: left to the next poll
    it could overrun a default receive buffer, so it is read on arrival; a quiet one is polled."""
    import socket

    from gcs.link.sockets import POLLED_MAX_DATAGRAMS
    from gcs.link.transport import UdpEndpoint

    async with Link(config(), clock=RealClock(FAST), reference=REF) as link:
        (ep,) = [e for e in link.sockets.endpoints if isinstance(e, UdpEndpoint)]
        link.poll()
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for _ in range(POLLED_MAX_DATAGRAMS + 10):
                s.sendto(b"\x00", ("127.0.0.1", ep.port))  # not MAVLink: counted, then refused
            link.poll()
            assert ep._watched
            for _ in range(3):
                s.sendto(b"\x00", ("127.0.0.1", ep.port))
            await _wait_for(lambda: link.rx_datagrams >= POLLED_MAX_DATAGRAMS + 13)  # read on arrival
            link.poll()
            assert not ep._watched
