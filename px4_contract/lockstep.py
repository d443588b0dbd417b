"""The lockstep link between the GCS's simulated clock and the vehicle processes (ours, not PX4's).

PX4 SITL's lockstep has the simulator wait for the autopilot: PX4 only advances its clock to
the timestamp of the simulator's next sensor message, and the simulator only steps again once
PX4's actuator outputs for that step are in. Here the controller that must not fall behind is
the GCS, so the roles are: the GCS's clock grants simulated time, the vehicle processes step up
to the grant and say so, and the clock moves on once every vehicle process is there. Setpoints
the GCS sent before a grant are read by the vehicles before they step into it, so in simulated
time nothing is ever late, however slow the machine.

One UDP datagram per message, little-endian ``<4sBIIdd``: magic, kind, seq, token, a, b.

====== ================= ==========================================================================
kind   direction         fields
====== ================= ==========================================================================
HELLO  vehicles -> clock token = the process's id; a = its simulated time; b = its step (s). Sent
                         a few times a second while the process runs on its own (free) clock.
GRANT  clock -> vehicles seq; a = the clock's time now; b = step up to this time (clock seconds).
DONE   vehicles -> clock seq of the grant done; a = time reached; b = the time of its next step
                         (both in clock seconds): until then nothing of it changes.
====== ================= ==========================================================================

Both sides bound every wait in wall time (``CLOCK_WAIT_WALL_S``, ``VEHICLE_WAIT_WALL_S``): a
vehicle process that stops answering is dropped from the barrier (and rejoins by answering), and
vehicles that hear no grant go back to their own clock at the speed factor, so a dead GCS leaves
the vehicles flying their failsafes. Neither side can wait for the other for ever.
"""

from __future__ import annotations

import enum
import struct

__all__ = ["CLOCK_WAIT_WALL_S", "HELLO_EVERY_WALL_S", "VEHICLE_WAIT_WALL_S", "Kind", "Message", "decode",
           "encode", "parse_address"]

MAGIC = b"SWLS"
_FORMAT = struct.Struct("<4sBIIdd")
CLOCK_WAIT_WALL_S = 2.0      # the clock waits at most this long for a vehicle process per grant
VEHICLE_WAIT_WALL_S = 3.0    # a vehicle process waits at most this long for the next grant
HELLO_EVERY_WALL_S = 0.2     # a free-running vehicle process announces itself this often


class Kind(enum.IntEnum):
    HELLO = 1
    GRANT = 2
    DONE = 3


Message = tuple[Kind, int, int, float, float]
"""(kind, seq, token, a, b) as in the table above."""


def encode(kind: Kind, seq: int, token: int, a: float, b: float) -> bytes:
    return _FORMAT.pack(MAGIC, int(kind), seq & 0xFFFFFFFF, token & 0xFFFFFFFF, a, b)


def decode(data: bytes) -> Message | None:
    """The message, or None for anything that is not one (wrong size, magic or kind)."""
    if len(data) != _FORMAT.size:
        return None
    magic, kind, seq, token, a, b = _FORMAT.unpack(data)
    if magic != MAGIC or kind not in (1, 2, 3):
        return None
    return Kind(kind), seq, token, a, b


def parse_address(text: str) -> tuple[str, int]:
    """``HOST:PORT`` (or a bare port, on 127.0.0.1); ValueError naming what is wrong."""
    host, sep, port = text.rpartition(":")
    if not sep:
        host, port = "127.0.0.1", text
    try:
        number = int(port)
    except ValueError:
        raise ValueError(f"expected HOST:PORT, got {text!r}") from None
    if not 1 <= number <= 65535:
        raise ValueError(f"port must be 1..65535, got {number}")
    return host or "127.0.0.1", number
