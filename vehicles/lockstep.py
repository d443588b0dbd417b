"""The vehicle side of the lockstep link (``px4_contract.lockstep``): one per vehicle process.

``LockstepClient`` keeps the latest GRANT of the clock and the offset between this process's
simulated time and the clock's (each process boots and free-runs on its own before the clock
takes it over, so their times differ by a constant). The ``Fleet`` steps, the client only talks.
"""

from __future__ import annotations

import asyncio
import os
import time

from px4_contract.lockstep import HELLO_EVERY_WALL_S, Kind, decode, encode


class LockstepClient(asyncio.DatagramProtocol):
    def __init__(self, clock_addr: tuple[str, int]) -> None:
        self.clock_addr = clock_addr
        self.token = os.getpid()
        self.transport: asyncio.DatagramTransport | None = None
        self.attached = False
        self.offset_s = 0.0            # our simulated time minus the clock's
        self._grant: tuple[int, float, float] | None = None
        self._granted = asyncio.Event()
        self._last_hello = -1e9
        self.grants = 0
        self.detaches = 0

    # ---- asyncio.DatagramProtocol ------------------------------------------------------
    def connection_made(self, transport) -> None:
        self.transport = transport

    def error_received(self, exc) -> None:     # nobody listens on the clock port (yet)
        pass

    def datagram_received(self, data: bytes, addr) -> None:
        msg = decode(data)
        if msg is None or msg[0] != Kind.GRANT:
            return
        _, seq, _, now_s, until_s = msg
        self._grant = (seq, now_s, until_s)
        self._granted.set()

    # ---- used by the Fleet -------------------------------------------------------------
    @property
    def has_grant(self) -> bool:
        return self._grant is not None

    def take_grant(self) -> tuple[int, float, float] | None:
        grant, self._grant = self._grant, None
        self._granted.clear()
        return grant

    async def wait_grant(self, timeout_wall_s: float) -> None:
        async with asyncio.timeout(timeout_wall_s):
            await self._granted.wait()

    def hello(self, sim_t: float, dt_s: float) -> None:
        """Announce this process to the clock, at most every HELLO_EVERY_WALL_S."""
        now = time.monotonic()
        if now - self._last_hello >= HELLO_EVERY_WALL_S:
            self._last_hello = now
            self._send(Kind.HELLO, 0, sim_t, dt_s)

    def attach(self, sim_t: float, clock_now_s: float) -> None:
        self.attached = True
        self.offset_s = sim_t - clock_now_s

    def detach(self) -> None:
        self.attached = False
        self.detaches += 1
        self._last_hello = -1e9

    def done(self, seq: int, reached_s: float, next_step_s: float) -> None:
        self.grants += 1
        self._send(Kind.DONE, seq, reached_s, next_step_s)

    def _send(self, kind: Kind, seq: int, a: float, b: float) -> None:
        if self.transport is not None:
            self.transport.sendto(encode(kind, seq, self.token, a, b))   # connected to clock_addr

    def close(self) -> None:
        if self.transport is not None:
            self.transport.close()
