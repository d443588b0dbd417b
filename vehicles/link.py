"""One UDP MAVLink endpoint of a vehicle: socket, codec per peer, signing, drop counters.

pymavlink is only the codec: one ``MAVLink`` object packs what we send (its sequence numbers
and, with a key, its signatures), and one parser per remote address decodes what arrives. Like
PX4 over UDP the endpoint sends to a default remote port until it hears someone, then locks
onto that first partner. Anything that fails to decode, fails the signature check or replays a
timestamp is dropped and counted.
"""

from __future__ import annotations

import asyncio
import errno
import hashlib
import struct
import time
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

SIGNED_FLAG = 0x01
# what PX4 accepts unsigned while signing is active (docs.px4.io "MAVLink Message Signing",
# "Unsigned Message Allowlist")
UNSIGNED_ALLOWED = {mavlink.MAVLINK_MSG_ID_HEARTBEAT, mavlink.MAVLINK_MSG_ID_RADIO_STATUS,
                    mavlink.MAVLINK_MSG_ID_ADSB_VEHICLE, mavlink.MAVLINK_MSG_ID_COLLISION}
MAX_PEERS = 16
SIGNING_EPOCH_UNIX_S = 1_420_070_400   # 2015-01-01, MAVLink signing timestamps count from here


def signing_timestamp_now() -> int:
    """MAVLink signing timestamp: 10 µs units since 2015-01-01 UTC."""
    return int((time.time() - SIGNING_EPOCH_UNIX_S) * 100_000)


@dataclass
class DropCounters:
    bad_frame: int = 0        # bad CRC, bad length, garbage, truncated
    bad_signature: int = 0    # unsigned (when signing) or wrong signature
    replay: int = 0           # signed with an old timestamp
    bad_setpoint: int = 0     # NaN / out of range / meaningless setpoint
    not_for_us: int = 0       # addressed to another system
    unknown: int = 0          # message ids we do not know or handle
    # socket errors on send or receive (ICMP port unreachable while no GCS listens, ENOBUFS, ...):
    # nothing is lost to the decoder, but a vehicle that cannot reach its GCS must be able to say so
    socket_errors: int = 0
    by_kind: dict = field(default_factory=dict)

    def total(self) -> int:
        return self.bad_frame + self.bad_signature + self.replay + self.bad_setpoint + self.unknown


class Verifier:
    """MAVLink 2 signature check: signature first, then a strictly increasing timestamp per
    (link id, system, component) stream; new streams may be at most a minute behind us."""

    def __init__(self, key: bytes) -> None:
        self.key = key
        self.streams: dict[tuple[int, int, int], int] = {}

    def check(self, msgbuf: bytes, src_system: int, src_component: int) -> str | None:
        """None if accepted, else "signature" or "replay"."""
        if len(msgbuf) < 13 + 12 or not msgbuf[2] & SIGNED_FLAG:
            return "signature"
        digest = hashlib.sha256(self.key + bytes(msgbuf[:-6])).digest()[:6]
        if digest != bytes(msgbuf[-6:]):
            return "signature"
        link_id = msgbuf[-13]
        tlow, thigh = struct.unpack("<IH", bytes(msgbuf[-12:-6]))
        stamp = tlow | (thigh << 32)
        key = (link_id, src_system, src_component)
        last = self.streams.get(key)
        if last is not None and stamp <= last:
            return "replay"
        if last is None and stamp + 60 * 100_000 < signing_timestamp_now():
            return "replay"
        self.streams[key] = stamp
        return None


class _Sink:
    def __init__(self, link: MavLink) -> None:
        self.link = link

    def write(self, buf: bytes) -> None:
        self.link.send_bytes(buf)


class MavLink(asyncio.DatagramProtocol):
    """A vehicle's UDP MAVLink endpoint. ``on_message(link, msg)`` gets every accepted message."""

    def __init__(self, name: str, sysid: int, remote: tuple[str, int], on_message,
                 counters: DropCounters, key: bytes | None = None, link_id: int = 0,
                 verifier: Verifier | None = None) -> None:
        """``verifier``: share one between a vehicle's links, so that a frame captured on one
        and replayed to the other is a replay there too."""
        self.name = name
        self.sysid = sysid
        self.default_remote = remote
        self.partner: tuple[str, int] | None = None
        self.on_message = on_message
        self.counters = counters
        self.transport: asyncio.DatagramTransport | None = None
        self.encoder = mavlink.MAVLink(_Sink(self), srcSystem=sysid, srcComponent=1)
        self.link_id = link_id
        self.verifier: Verifier | None = None
        self.set_key(key, verifier if verifier is not None else (Verifier(key) if key else None))
        self._parsers: dict[tuple[str, int], mavlink.MAVLink] = {}
        self.sock = None         # the bound socket, when the fleet made it (for ``drain``)
        self.sent = 0
        self.received = 0

    def set_key(self, key: bytes | None, verifier: Verifier | None, timestamp: int = 0) -> None:
        """Sign with ``key`` from now on and check incoming frames with ``verifier`` (None, None:
        signing off). Outgoing timestamps continue from the larger of ours, ``timestamp`` (a
        SETUP_SIGNING's initial_timestamp) and the clock, so they never go back."""
        self.verifier = verifier
        signing = self.encoder.signing
        if key:
            signing.secret_key = key
            signing.sign_outgoing = True
            signing.link_id = self.link_id
            signing.timestamp = max(int(signing.timestamp or 0), int(timestamp), signing_timestamp_now())
        else:
            signing.secret_key = None
            signing.sign_outgoing = False

    # ---- asyncio.DatagramProtocol ------------------------------------------------------
    def connection_made(self, transport) -> None:
        self.transport = transport

    def error_received(self, exc) -> None:   # ICMP port unreachable while nobody listens, a failed send
        self.counters.socket_errors += 1
        name = getattr(exc, "errno", None)
        key = f"socket_errno_{name}" if name is not None else "socket_error"
        self.counters.by_kind[key] = self.counters.by_kind.get(key, 0) + 1

    def datagram_received(self, data: bytes, addr) -> None:
        parser = self._parsers.get(addr)
        if parser is None:
            if len(self._parsers) >= MAX_PEERS:
                self._parsers.pop(next(iter(self._parsers)))
            parser = mavlink.MAVLink(None, srcSystem=self.sysid, srcComponent=1)
            parser.robust_parsing = True
            self._parsers[addr] = parser
        try:
            msgs = parser.parse_buffer(data) or []
        except Exception:   # the codec must never take the vehicle down
            msgs = []
            self.counters.bad_frame += 1
        if parser.buf_len():       # a datagram is a unit: drop a truncated tail
            self.counters.bad_frame += 1
            parser.buf = bytearray()
            parser.buf_index = 0
            parser.expected_length = mavlink.HEADER_LEN_V1 + 2
        for msg in msgs:
            if isinstance(msg, mavlink.MAVLink_bad_data):
                self.counters.bad_frame += 1
                continue
            if isinstance(msg, mavlink.MAVLink_unknown):
                self.counters.unknown += 1
                continue
            if self.verifier is not None and msg.get_msgId() not in UNSIGNED_ALLOWED:
                verdict = self.verifier.check(msg.get_msgbuf(), msg.get_srcSystem(), msg.get_srcComponent())
                if verdict == "replay":
                    self.counters.replay += 1
                    continue
                if verdict is not None:
                    self.counters.bad_signature += 1
                    continue
            if self.partner is None:
                self.partner = addr
            self.received += 1
            try:
                self.on_message(self, msg)
            except Exception:   # a handler bug must not kill the socket; count it
                self.counters.by_kind["handler_error"] = self.counters.by_kind.get("handler_error", 0) + 1

    def drain(self, limit: int = 4096) -> None:
        """Handle every datagram already queued on the socket, now (lockstep: what the GCS sent
        before a grant must be read before the vehicles step into it)."""
        if self.sock is None:
            return
        for _ in range(limit):
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:      # ICMP port unreachable reported on the socket
                self.error_received(exc)
                if exc.errno in (errno.EBADF, errno.ENOTSOCK):  # closed under us: nothing more to read
                    return
                continue  # the error is consumed; what is queued behind it is still there
            self.datagram_received(data, addr)

    # ---- sending -----------------------------------------------------------------------
    def send(self, msg) -> None:
        self.encoder.send(msg)

    def send_bytes(self, buf: bytes) -> None:
        if self.transport is None:
            return
        self.transport.sendto(buf, self.partner or self.default_remote)
        self.sent += 1

    def close(self) -> None:
        if self.transport is not None:
            self.transport.close()
