"""``LockstepClock``: the GCS's clock, shared with the vehicle processes, never late.

A ``DrivenClock`` (gcs/clock.py) whose time is moved by its own driver task. Its pace is honest:
``speed_factor`` is the ceiling (time never runs faster than that many times the wall clock),
``to_wall_s(dt)`` the least wall time ``dt`` takes (``dt / speed_factor``; it may take longer,
when the box is slow), and it is not ``paced_by_wall``, so waits on it are on its own time. The driver
takes the earliest deadline any task sleeps until (the loop tick, the offboard timer, a command
timeout; at most ``max_step_s`` ahead), grants it to every vehicle process whose next physics
step falls before it (``px4_contract.lockstep``: GRANT, then wait for DONE), lets the telemetry
they sent on the way in be read, and only then moves time to the deadline and wakes the
sleepers, one deadline at a time. So:

- in simulated time every tick runs exactly on its period and every setpoint the GCS sends
  before a deadline is in force in the vehicles from that deadline on (they read their sockets
  before stepping into a grant): rates are exact and ``late_ticks`` is 0 however slow the box;
- time never runs faster than ``speed_factor`` times the wall clock, and slower when the GCS
  or the vehicles need longer (the achieved factor is what the CPUs allow);
- every wait is bounded: a vehicle process that does not answer a grant within
  ``wait_wall_s`` is dropped from the barrier (it rejoins by answering); with no vehicle
  process attached, time runs at ``speed_factor``. Vehicles that hear no grant go back to
  their own clock (``VEHICLE_WAIT_WALL_S``), so a dead GCS leaves them flying their failsafes.

Deterministic in what the vehicles see (setpoints take effect at the deadline after they were
sent); the GCS reads what arrived before the vehicles' DONE, which on loopback is everything
they sent up to the grant.
"""

from __future__ import annotations

import asyncio
import contextlib
import heapq
import math
import socket
from dataclasses import dataclass

from gcs.clock import DrivenClock
from px4_contract.lockstep import CLOCK_WAIT_WALL_S, Kind, decode, encode

__all__ = ["LockstepClock"]

Address = tuple[str, int]
_WAKE_YIELDS = 5  # loop iterations a woken task gets to reach its next await (as ManualClock.advance)
_BEHIND_WALL_S = 0.2  # more than this behind the pace: re-anchor instead of bursting to catch up


@dataclass
class _Member:
    addr: Address
    token: int
    next_step_s: float = -math.inf  # clock time of its next physics step (-inf: must be granted)
    pending: int | None = None  # seq of the grant it has not answered yet


class LockstepClock(DrivenClock):
    def __init__(self, speed_factor: float, *, host: str = "127.0.0.1", port: int = 0,
                 max_step_s: float = 0.05, wait_wall_s: float = CLOCK_WAIT_WALL_S) -> None:
        if not (math.isfinite(speed_factor) and speed_factor > 0):
            raise ValueError(f"LockstepClock.speed_factor must be a finite number > 0, got {speed_factor!r}")
        super().__init__(0.0)
        self.max_speed_factor = float(speed_factor)
        self.max_step_s = max_step_s
        self.wait_wall_s = wait_wall_s
        self._bind = (host, port)
        self._sock: socket.socket | None = None
        self._task: asyncio.Task[None] | None = None
        self.members: dict[Address, _Member] = {}
        self._seq = 0
        self._waiting: set[Address] = set()
        self._answered = asyncio.Event()
        self.grants = 0  # grants sent (one per member per round)
        self.rounds = 0  # barrier rounds
        self.dropped = 0  # members dropped for not answering in time
        self.wait_wall_s_total = 0.0  # wall time spent waiting for the vehicles
        self.wall_start_s = math.nan
        self.errors = 0

    @property
    def speed_factor(self) -> float:
        """The ceiling: simulated time never runs faster than this many times the wall clock."""
        return self.max_speed_factor

    def to_wall_s(self, dt_s: float) -> float:
        """The least wall time ``dt_s`` of this clock can take (more when the CPUs are short)."""
        return max(0.0, dt_s) / self.max_speed_factor

    # ---------------------------------------------------------------- life cycle
    async def start(self) -> None:
        """Bind the clock's UDP port and start moving time."""
        loop = asyncio.get_running_loop()
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.setblocking(False)
            sock.bind(self._bind)
        except OSError:
            sock.close()
            raise
        self._sock = sock
        loop.add_reader(sock.fileno(), self._on_readable)
        self.wall_start_s = loop.time()
        self._task = asyncio.ensure_future(self._drive())

    async def close(self) -> None:
        if self._task is not None:
            self._task.cancel()
            await asyncio.gather(self._task, return_exceptions=True)
            self._task = None
        if self._sock is not None:
            asyncio.get_running_loop().remove_reader(self._sock.fileno())
            self._sock.close()
            self._sock = None

    async def __aenter__(self) -> LockstepClock:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    @property
    def address(self) -> Address:
        """Where the vehicles send HELLO/DONE (``swarmgcs vehicles --lockstep HOST:PORT``)."""
        assert self._sock is not None, "start() first"
        host, port = self._sock.getsockname()[:2]
        return ("127.0.0.1" if host == "0.0.0.0" else host), int(port)

    def achieved_speed_factor(self) -> float:
        wall = asyncio.get_running_loop().time() - self.wall_start_s
        return self.now() / wall if wall > 0 else math.nan

    # ---------------------------------------------------------------- the lockstep link
    def _on_readable(self) -> None:
        assert self._sock is not None
        for _ in range(256):
            try:
                data, addr = self._sock.recvfrom(64)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            msg = decode(data)
            if msg is not None:
                self._on_message(msg, (addr[0], int(addr[1])))

    def _on_message(self, msg: tuple, addr: Address) -> None:
        kind, seq, token, _a, b = msg
        member = self.members.get(addr)
        if kind == Kind.HELLO:  # a new process, or one back on its own clock: grant it to attach
            if member is None:
                self.members[addr] = _Member(addr, token)
            elif member.pending is None:
                member.next_step_s = -math.inf
        elif kind == Kind.DONE:
            if member is None:  # dropped earlier and answering again: back in the barrier
                self.members[addr] = _Member(addr, token, next_step_s=b)
            elif member.pending == seq:
                member.pending = None
                member.next_step_s = b
                self._waiting.discard(addr)
                if not self._waiting:
                    self._answered.set()

    async def _barrier(self, target_s: float) -> None:
        """Grant ``target_s`` to every member that would step before it; wait (bounded) for all."""
        need = [m for m in self.members.values() if m.next_step_s <= target_s + 1e-9]
        if not need or self._sock is None:
            return
        self._seq += 1
        self.rounds += 1
        data = encode(Kind.GRANT, self._seq, 0, self.now(), target_s)
        self._waiting = {m.addr for m in need}
        self._answered.clear()
        for m in need:
            m.pending = self._seq
            with contextlib.suppress(OSError):
                self._sock.sendto(data, m.addr)
            self.grants += 1
        loop = asyncio.get_running_loop()
        t0 = loop.time()
        try:
            async with asyncio.timeout(self.wait_wall_s):
                await self._answered.wait()
        except TimeoutError:
            for addr in self._waiting:  # not answering: out of the barrier until it answers again
                self.members.pop(addr, None)
                self.dropped += 1
            self._waiting = set()
        self.wait_wall_s_total += loop.time() - t0
        for _ in range(2):  # let the GCS's sockets hand over what the vehicles sent before DONE
            await asyncio.sleep(0)

    # ---------------------------------------------------------------- moving time
    async def _drive(self) -> None:
        loop = asyncio.get_running_loop()
        k = self.max_speed_factor
        wall0, t0 = loop.time(), self.now()
        while True:
            try:
                deadline = self.next_deadline()
                target = self.now() + self.max_step_s
                if deadline is not None and deadline < target:
                    target = max(deadline, self.now())
                wall_due = wall0 + (target - t0) / k
                ahead = wall_due - loop.time()
                if ahead > 0:  # never faster than the speed factor
                    await asyncio.sleep(ahead)
                    continue  # a task may have asked for an earlier deadline meanwhile
                if -ahead > _BEHIND_WALL_S:  # slower than the pace: do not burst to catch up
                    wall0, t0 = loop.time(), target
                await self._barrier(target)
                await self._wake_until(target)
            except asyncio.CancelledError:
                raise
            except Exception:  # noqa: BLE001 - the clock must keep moving, or every sleeper hangs
                self.errors += 1
                await asyncio.sleep(0.01)

    async def _wake_until(self, target_s: float) -> None:
        """Move time to ``target_s``, one deadline at a time, each sleeper in deadline order,
        letting the woken tasks run to their next await before time moves on."""
        sleepers = self._sleepers
        while sleepers and sleepers[0][0] <= target_s:
            t_s = sleepers[0][0]
            self._t = max(self._t, t_s)
            while sleepers and sleepers[0][0] <= t_s:
                _, _, fut = heapq.heappop(sleepers)
                if not fut.done():
                    fut.set_result(None)
            for _ in range(_WAKE_YIELDS):
                await asyncio.sleep(0)
        self._t = max(self._t, target_s)
        await asyncio.sleep(0)
