"""What the same MAVLink traffic costs pymavlink alone: the floor a pymavlink-based GCS starts
from, printed beside the GCS's own CPU by ``swarmgcs bench loop``.

``parse`` feeds the datagrams the GCS received (a sample of them, cycled) to one pymavlink
``MAVLink`` parser per source address, as many messages as the GCS decoded. ``pack`` packs as
many SET_POSITION_TARGET_LOCAL_NED messages, one pymavlink object each, as the GCS sent
frames. Both are CPU time (``time.process_time``) of this process.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

__all__ = ["DatagramSample", "ReferenceCost", "reference_cost"]


class DatagramSample:
    """The first ``limit`` datagrams handed to an endpoint handler, with their source address."""

    def __init__(self, limit: int = 5000) -> None:
        self.limit = limit
        self.datagrams: list[tuple[bytes, tuple[str, int]]] = []
        self.on = False

    def wrap(self, handler):  # type: ignore[no-untyped-def]
        def sampling(data: bytes, addr: tuple[str, int], ep: object) -> None:
            if self.on and len(self.datagrams) < self.limit:
                self.datagrams.append((bytes(data), addr))
            handler(data, addr, ep)
        return sampling


@dataclass(frozen=True, slots=True)
class ReferenceCost:
    parse_cpu_s: float
    pack_cpu_s: float
    messages_parsed: int
    messages_packed: int

    @property
    def cpu_s(self) -> float:
        return self.parse_cpu_s + self.pack_cpu_s


def reference_cost(sample: list[tuple[bytes, tuple[str, int]]], rx_messages: int, tx_messages: int,
                   src_system: int = 245, src_component: int = 190) -> ReferenceCost:
    parsers: dict[tuple[str, int], mavlink.MAVLink] = {}
    parsed = 0
    t0 = time.process_time()
    while sample and parsed < rx_messages:
        for data, addr in sample:
            parser = parsers.get(addr)
            if parser is None:
                parser = parsers[addr] = mavlink.MAVLink(None, srcSystem=src_system, srcComponent=src_component)
                parser.robust_parsing = True
            parsed += len(parser.parse_buffer(data) or ())
            if parsed >= rx_messages:
                break
    t1 = time.process_time()
    mav = mavlink.MAVLink(None, srcSystem=src_system, srcComponent=src_component)
    for k in range(tx_messages):
        mavlink.MAVLink_set_position_target_local_ned_message(
            k & 0xFFFFFFFF, 1 + k % 254, 1, 1, 2503, 0.0, 0.0, 0.0, 0.5, -0.25, 0.1, 0.0, 0.0, 0.0, 1.0, 0.0).pack(mav)
    t2 = time.process_time()
    return ReferenceCost(t1 - t0, t2 - t1, parsed, tx_messages)
