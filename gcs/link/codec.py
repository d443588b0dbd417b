"""pymavlink as a codec: one ``MAVLink`` object per peer, bytes in and out, nothing else.

No ``mavutil``, no files, no globals: the dialect module is imported once, explicitly, and each
:class:`Codec` owns its parser state, outgoing sequence number and signing state.
"""

from __future__ import annotations

import functools
import hashlib
import struct
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

__all__ = ["Codec", "MAVLinkMessage", "SignatureVerifier", "SigningConfig", "encode_frames_v2", "encode_setpoints_v2",
           "mavlink", "split_frames"]

MAVLinkMessage = mavlink.MAVLink_message
"""A decoded (or to-be-encoded) MAVLink message object of the common dialect."""

_STX_V1 = 0xFE
_STX_V2 = 0xFD
_SIGNING_EPOCH_UNIX_S = 1420070400  # 2015-01-01, the MAVLink-2 signing timestamp epoch


@dataclass(frozen=True, slots=True)
class SigningConfig:
    """MAVLink-2 signing: a 32-byte secret, our link id, and whether unsigned packets are let in."""

    secret_key: bytes
    link_id: int = 0
    accept_unsigned: bool = False

    def __post_init__(self) -> None:
        if len(self.secret_key) != 32:
            raise ValueError(f"SigningConfig.secret_key must be 32 bytes, got {len(self.secret_key)}")
        if not 0 <= self.link_id <= 255:
            raise ValueError(f"SigningConfig.link_id must be 0..255, got {self.link_id}")

    @staticmethod
    def from_key_file(path: Path, *, link_id: int = 0, accept_unsigned: bool = False) -> SigningConfig:
        """Read the vehicles' key file: exactly 32 raw bytes (what ``swarmgcs vehicles
        --signing-key`` takes), or 64 hex digits."""
        raw = Path(path).read_bytes()
        if len(raw) == 32:
            key = raw
        else:
            try:
                key = bytes.fromhex(raw.decode("ascii").strip())
            except (UnicodeDecodeError, ValueError):
                key = b""
            if len(key) != 32:
                raise ValueError(f"{path}: expected a 32-byte key (raw, or 64 hex digits), got {len(raw)} bytes")
        return SigningConfig(key, link_id, accept_unsigned)


def signing_timestamp_now() -> int:
    """The MAVLink-2 signing timestamp: 10 microsecond units since 2015-01-01."""
    return int((time.time() - _SIGNING_EPOCH_UNIX_S) * 100_000)


class SignatureVerifier:
    """MAVLink-2 signature check (mavlink.io "Message signing"): the signature first, then a
    timestamp that must grow on its (link id, system, component) stream; a new stream may start at
    most a minute behind our clock. ``stream_timestamps`` may be shared by every codec of a link,
    so that a frame replayed from another address is a replay; since only frames with a good
    signature ever touch it, a forged frame cannot move a stream ahead."""

    def __init__(self, secret_key: bytes, stream_timestamps: dict[tuple[int, int, int], int]) -> None:
        self._key = bytes(secret_key)
        self.streams = stream_timestamps

    def check(self, msgbuf: bytes, src_system: int, src_component: int) -> str | None:
        """None if the frame is good, else why not: "unsigned", "signature" or "replay"."""
        if len(msgbuf) < 12 + 13 or msgbuf[0] != _STX_V2 or not msgbuf[2] & 0x01:
            return "unsigned"
        if hashlib.sha256(self._key + bytes(msgbuf[:-6])).digest()[:6] != bytes(msgbuf[-6:]):
            return "signature"
        stamp = int.from_bytes(bytes(msgbuf[-12:-6]), "little")
        stream = (msgbuf[-13], src_system, src_component)
        last = self.streams.get(stream)
        if (last is not None and stamp <= last) or (last is None and stamp + 60 * 100_000 < signing_timestamp_now()):
            return "replay"
        self.streams[stream] = stamp
        return None


class _FastType:
    """What decoding one all-scalar message type takes: its class, payload struct, crc_extra
    and the wire-to-field order (as pymavlink's generated ``decode`` uses them)."""

    __slots__ = ("cls", "crc_extra", "extra", "orders", "size", "unpack")

    def __init__(self, cls: type) -> None:
        self.cls = cls
        self.unpack = cls.unpacker.unpack  # type: ignore[attr-defined]
        self.size = cls.unpacker.size  # type: ignore[attr-defined]
        self.crc_extra = cls.crc_extra  # type: ignore[attr-defined]
        self.extra = bytes([cls.crc_extra])  # type: ignore[attr-defined]
        self.orders = tuple(cls.orders)  # type: ignore[attr-defined]


_mcrf4xx = getattr(mavlink, "mcrf4xx", None)

# the telemetry every vehicle streams all the time: decoded here without pymavlink's generic
# decode (header struct, map lookups, per-field type checks); byte-identical messages (tested)
_FAST_TYPES: dict[int, _FastType] = {
    cls.id: _FastType(cls) for cls in (
        mavlink.MAVLink_heartbeat_message, mavlink.MAVLink_sys_status_message, mavlink.MAVLink_attitude_message,
        mavlink.MAVLink_local_position_ned_message, mavlink.MAVLink_global_position_int_message,
        mavlink.MAVLink_extended_sys_state_message)
    if all(n == 1 for n in cls.lengths) and "s" not in cls.unpacker.format  # type: ignore[attr-defined]
} if _mcrf4xx is not None else {}


def _decode_fast(data: bytes, n: int) -> MAVLinkMessage | None:
    """An unsigned single-frame MAVLink-2 datagram of a ``_FAST_TYPES`` message, or None (the
    general path then decodes, or refuses and counts, it)."""
    spec = _FAST_TYPES.get(data[7] | (data[8] << 8) | (data[9] << 16))
    if spec is None or data[2] != 0:
        return None
    crc = data[n - 2] | (data[n - 1] << 8)
    if _mcrf4xx(data[1:n - 2] + spec.extra, 0xFFFF) != crc:  # type: ignore[misc]
        return None
    mlen = data[1]
    payload = data[10:10 + mlen]
    if mlen < spec.size:
        payload += bytes(spec.size - mlen)
    elif mlen > spec.size:
        payload = payload[:spec.size]
    t = spec.unpack(payload)
    m = spec.cls(*[t[i] for i in spec.orders])
    buf = bytearray(data)
    m._msgbuf = buf
    m._payload = buf[6:n - 2]
    m._crc = crc
    m._header = mavlink.MAVLink_header(spec.cls.id, 0, data[3], mlen, data[4], data[5], data[6])  # type: ignore[attr-defined]
    return m


class Codec:
    """Encoder and decoder for one peer (one remote address on one socket)."""

    def __init__(self, src_system: int = 255, src_component: int = 190, signing: SigningConfig | None = None,
                 stream_timestamps: dict[tuple[int, int, int], int] | None = None) -> None:
        """``stream_timestamps``: the signing replay table (link id, sysid, compid) -> newest
        timestamp; pass one dict to every codec of a link so that a frame replayed from another
        address is an old timestamp of a known stream, not a new stream."""
        self._mav = mavlink.MAVLink(None, srcSystem=src_system, srcComponent=src_component)
        self._mav.robust_parsing = True
        self._rx = self._mav
        self._verifier: SignatureVerifier | None = None
        self._accept_unsigned = False
        if signing is not None:
            self._mav.signing.secret_key = signing.secret_key
            self._mav.signing.link_id = signing.link_id
            self._mav.signing.sign_outgoing = True
            self._mav.signing.timestamp = signing_timestamp_now()
            # incoming frames are parsed without pymavlink's check (it stores a frame's timestamp
            # before it checks the signature, so a forged frame could move a shared stream ahead)
            # and verified by ours: signature first, then the replay table
            self._rx = mavlink.MAVLink(None, srcSystem=src_system, srcComponent=src_component)
            self._rx.robust_parsing = True
            self._verifier = SignatureVerifier(signing.secret_key,
                                               stream_timestamps if stream_timestamps is not None else {})
            self._accept_unsigned = signing.accept_unsigned
        self.bad_packets = 0
        self.rejected = {"unsigned": 0, "signature": 0, "replay": 0}
        self.refused = 0  # bad_packets + signature_rejects, kept as one number for the Fleet table

    @property
    def mav(self) -> mavlink.MAVLink:
        """The pymavlink object, for its ``*_encode`` message constructors only."""
        return self._mav

    @property
    def seq(self) -> int:
        """Sequence number the next outgoing packet will carry."""
        return self._mav.seq

    def advance_seq(self) -> None:
        """Count one packet sent by another encoder (``encode_setpoints_v2``) under our sequence."""
        self._mav.seq = (self._mav.seq + 1) % 256

    def encode(self, msg: MAVLinkMessage) -> bytes:
        buf = msg.pack(self._mav)
        self._mav.seq = (self._mav.seq + 1) % 256
        return buf

    def decode(self, data: bytes) -> list[MAVLinkMessage]:
        msgs = None
        n = len(data)
        if n >= 12 and data[0] == _STX_V2 and 12 + data[1] + (13 if data[2] & 0x01 else 0) == n:
            # the usual datagram: exactly one MAVLink-2 frame. Decode it whole, without pymavlink's
            # byte-by-byte framing state machine (a third of its cost); anything it refuses (CRC,
            # unknown id, bad length) goes the general way below, which counts it as before
            fast = _decode_fast(data, n)
            if fast is not None:
                if self._verifier is None:
                    return [fast]  # the hot path: no BAD_DATA to filter, nothing to verify
                msgs = [fast]
            else:
                try:
                    msgs = [self._rx.decode(bytearray(data))]
                except (mavlink.MAVError, struct.error):
                    msgs = None
        if msgs is None:
            try:
                msgs = self._rx.parse_buffer(data)
            except mavlink.MAVError:
                self.bad_packets += 1
                self.refused += 1
                return []
            if not msgs:
                return []
        good = [m for m in msgs if m.get_msgId() >= 0]  # robust parsing yields BAD_DATA (-1)
        self.bad_packets += len(msgs) - len(good)
        self.refused += len(msgs) - len(good)
        if self._verifier is None:
            return good
        kept = []
        for m in good:
            buf = m.get_msgbuf()
            why = self._verifier.check(buf, m.get_srcSystem(), m.get_srcComponent())
            if why is None:
                m._signed = True  # what pymavlink's own check would have set
                m._link_id = buf[-13]
                kept.append(m)
            elif why == "unsigned" and self._accept_unsigned:
                kept.append(m)
            else:
                self.rejected[why] += 1
                self.refused += 1
        return kept

    @property
    def signature_rejects(self) -> int:
        """Frames dropped for signing: unsigned, badly signed or replayed."""
        return sum(self.rejected.values())


_SPT = mavlink.MAVLink_set_position_target_local_ned_message
_SPT_PAYLOAD = np.dtype([("time_boot_ms", "<u4"), ("f", "<f4", (11,)), ("type_mask", "<u2"),
                         ("target_system", "u1"), ("target_component", "u1"), ("coordinate_frame", "u1")])
assert _SPT_PAYLOAD.itemsize == 53


def _x25(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16/MCRF4XX (X.25) as MAVLink accumulates it, in plain Python (tables only)."""
    for b in data:
        tmp = b ^ (crc & 0xFF)
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        crc = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
    return crc


@functools.lru_cache(maxsize=16)
def _crc_table(length: int, crc_extra: int) -> tuple[int, np.ndarray]:
    """The X.25 checksum of a ``length``-byte frame body (the bytes after STX) followed by
    ``crc_extra`` is an affine function of the body over GF(2): crc(x) = c0 ^ XOR_p T[p, x[p]],
    with c0 the checksum of an all-zero body. Returns (c0, T) with T of shape (length, 256)."""
    c0 = _x25(bytes(length) + bytes([crc_extra]))
    bit_rows = np.zeros((length, 8), dtype=np.uint16)
    for p in range(length):
        for b in range(8):
            body = bytearray(length)
            body[p] = 1 << b
            bit_rows[p, b] = _x25(bytes(body) + bytes([crc_extra])) ^ c0
    values = np.arange(256)
    table = np.zeros((length, 256), dtype=np.uint16)
    for b in range(8):
        table ^= np.where((values >> b) & 1, bit_rows[:, b:b + 1], 0).astype(np.uint16)
    table.setflags(write=False)
    return c0, table


def encode_frames_v2(msgid: int, crc_extra: int, payloads: np.ndarray, seqs: np.ndarray, src_system: int,
                     src_component: int) -> list[bytes]:
    """Unsigned MAVLink-2 frames of one message type for many recipients at once: ``payloads``
    (n, L) uint8, already truncated as MAVLink 2 wants (trailing zero bytes dropped, at least
    one byte kept) or full length. The checksums come from ``_crc_table`` (one gather and one XOR
    reduction for the whole batch, no per-byte loop)."""
    n, length = payloads.shape
    if n == 0:
        return []
    buf = np.empty((n, 10 + length + 2), dtype=np.uint8)
    buf[:, 0] = _STX_V2
    buf[:, 1] = length
    buf[:, 2] = 0
    buf[:, 3] = 0
    buf[:, 4] = np.asarray(seqs) & 0xFF
    buf[:, 5] = src_system
    buf[:, 6] = src_component
    buf[:, 7] = msgid & 0xFF
    buf[:, 8] = (msgid >> 8) & 0xFF
    buf[:, 9] = (msgid >> 16) & 0xFF
    buf[:, 10:10 + length] = payloads
    c0, table = _crc_table(9 + length, crc_extra)
    crc = c0 ^ np.bitwise_xor.reduce(table[_POSITIONS[:9 + length], buf[:, 1:10 + length]], axis=1)
    buf[:, 10 + length] = crc & 0xFF
    buf[:, 11 + length] = crc >> 8
    raw = buf.tobytes()
    width = buf.shape[1]
    return [raw[k * width:(k + 1) * width] for k in range(n)]


_POSITIONS = np.arange(300)


def encode_setpoints_v2(seqs: np.ndarray, src_system: int, src_component: int, time_boot_ms: int,
                        target_systems: np.ndarray, vel_ned: np.ndarray, yaw_rad: np.ndarray, type_mask: int,
                        frame: int) -> list[bytes]:
    """Unsigned MAVLink-2 SET_POSITION_TARGET_LOCAL_NED frames (velocity + yaw) for many vehicles
    at once: the payloads are packed as one structured array and checksummed together
    (``encode_frames_v2``). Byte-identical to pymavlink's ``pack`` (tested); used for the
    offboard stream, where per-message packing dominated the tick."""
    n = len(seqs)
    if n == 0:
        return []
    payload = np.zeros(n, dtype=_SPT_PAYLOAD)
    payload["time_boot_ms"] = time_boot_ms & 0xFFFFFFFF
    payload["f"][:, 3:6] = vel_ned
    payload["f"][:, 9] = yaw_rad
    payload["type_mask"] = type_mask
    payload["target_system"] = target_systems
    payload["target_component"] = 1
    payload["coordinate_frame"] = frame
    return encode_frames_v2(_SPT.id, _SPT.crc_extra, payload.view(np.uint8).reshape(n, 53), seqs, src_system,
                            src_component)


def split_frames(data: bytes) -> Iterator[bytes]:
    """The MAVLink frames in a datagram, each as its own bytes (for the tlog, which stores one
    frame per timestamp). Trailing garbage is dropped."""
    i = 0
    n = len(data)
    while i + 2 <= n:
        stx = data[i]
        if stx == _STX_V2 and i + 3 <= n:
            length = 12 + data[i + 1] + (13 if data[i + 2] & 0x01 else 0)
        elif stx == _STX_V1:
            length = 8 + data[i + 1]
        else:
            i += 1
            continue
        if i + length > n:
            return
        yield data[i:i + length]
        i += length


def frame_header(frame: bytes) -> tuple[int, int, int, int] | None:
    """(seq, sysid, compid, msgid) of a raw frame without decoding its payload."""
    if len(frame) >= 10 and frame[0] == _STX_V2:
        return frame[4], frame[5], frame[6], frame[7] | (frame[8] << 8) | (frame[9] << 16)
    if len(frame) >= 6 and frame[0] == _STX_V1:
        return frame[2], frame[3], frame[4], frame[5]
    return None
