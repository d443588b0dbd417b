"""Port offsets that no two processes on one machine hold at once.

A *block* is an offset of the SITL port table (:func:`px4_contract.ports.sitl_ports`) whose ports
for up to :data:`BLOCK_VEHICLES` vehicles overlap neither another block's, nor PX4's own ports
(offset 0), nor the kernel's ephemeral range (32768..). A process holds a block by holding an
exclusive ``flock`` on ``/tmp/swarmgcs-port-block-<k>.lock``; the kernel drops the lock when the
process dies, so a crashed test run never leaks its block. A block whose ports are bound by
someone who does not take the locks (a developer's vehicles started by hand with
``--port-offset``) is skipped: every UDP port of the block is probed by binding it first.

Used by the test suite (one block per test, ``port_offset`` fixture) and by ``swarmgcs chaos``.
"""

from __future__ import annotations

import fcntl
import os
import socket
import time
from dataclasses import dataclass, field
from typing import IO

from px4_contract.ports import API_LOCAL_BASE, API_REMOTE_BASE, GCS_LOCAL_BASE

__all__ = ["BLOCKS", "BLOCK_VEHICLES", "PortBlock", "PortBlockTimeout", "acquire_port_block", "block_ports"]

BLOCK_VEHICLES = 50  # vehicles per block (instances 0..49, unique ports or not)
LOCK_PATTERN = "/tmp/swarmgcs-port-block-{index}.lock"
_FIRST_OFFSET = 1000
_STRIDE = 100  # > (API_LOCAL_BASE - API_REMOTE_BASE) + BLOCK_VEHICLES: API spans never meet
_EPHEMERAL_LOW = 32768


def block_ports(offset: int, vehicles: int = BLOCK_VEHICLES) -> set[int]:
    """Every UDP port a fleet of ``vehicles`` and its GCS may bind at ``offset`` (the API remote
    ports 14540.. with or without unique ports, 14549 and 14550 included; the API and GCS
    local ports 14580.. and 18570..)."""
    api = range(API_REMOTE_BASE + offset, API_REMOTE_BASE + offset + max(vehicles, 11))
    local = range(API_LOCAL_BASE + offset, API_LOCAL_BASE + offset + vehicles)
    gcs_local = range(GCS_LOCAL_BASE + offset, GCS_LOCAL_BASE + offset + vehicles)
    return {*api, *local, *gcs_local}


def _blocks() -> tuple[int, ...]:
    """Offsets whose port sets are pairwise disjoint and clear of offset 0 (PX4's ports)."""
    taken = block_ports(0)
    out = []
    offset = _FIRST_OFFSET
    while max(block_ports(offset)) < _EPHEMERAL_LOW:
        ports = block_ports(offset)
        if not ports & taken:
            out.append(offset)
            taken |= ports
        offset += _STRIDE
    return tuple(out)


BLOCKS: tuple[int, ...] = _blocks()


class PortBlockTimeout(TimeoutError):
    pass


@dataclass
class PortBlock:
    """A held block: ``offset`` is the port offset to fly on. Release it (or use ``with``)."""

    index: int
    offset: int
    _fh: IO[str] | None = field(default=None, repr=False)

    def release(self) -> None:
        if self._fh is not None:
            fcntl.flock(self._fh, fcntl.LOCK_UN)
            self._fh.close()
            self._fh = None

    def __enter__(self) -> PortBlock:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.release()


def _ports_free(offset: int) -> bool:
    for port in sorted(block_ports(offset)):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            s.bind(("0.0.0.0", port))  # on Linux this conflicts with 127.0.0.1:port too
        except OSError:
            return False
        finally:
            s.close()
    return True


def _try(index: int) -> PortBlock | None:
    fh = open(LOCK_PATTERN.format(index=index), "a")  # noqa: SIM115 (held for the block's lifetime)
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.close()
        return None
    if not _ports_free(BLOCKS[index]):
        fcntl.flock(fh, fcntl.LOCK_UN)
        fh.close()
        return None
    return PortBlock(index, BLOCKS[index], fh)


def acquire_port_block(timeout_s: float = 600.0) -> PortBlock:
    """Hold the first free block (scanning from a pid-dependent start, so concurrent processes
    rarely race for the same lock); wait, polling, up to ``timeout_s`` wall seconds if none is
    free. Raises :class:`PortBlockTimeout` when none became free."""
    deadline = time.monotonic() + timeout_s
    start = os.getpid() % len(BLOCKS)
    while True:
        for k in range(len(BLOCKS)):
            block = _try((start + k) % len(BLOCKS))
            if block is not None:
                return block
        if time.monotonic() >= deadline:
            raise PortBlockTimeout(f"no free port block of {len(BLOCKS)} within {timeout_s:.0f} s "
                                   f"(locks {LOCK_PATTERN.format(index='*')})")
        time.sleep(0.2)
