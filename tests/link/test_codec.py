"""gcs.link.codec: frames split from datagrams, headers peeked, the batch setpoint encoder."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.link.codec import (
    Codec,
    encode_frames_v2,
    encode_setpoints_v2,
    frame_header,
    mavlink,
    split_frames,
)


def test_split_frames_and_header() -> None:
    tx = mavlink.MAVLink(None, srcSystem=7, srcComponent=1)
    a = mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3).pack(tx)
    tx.seq = 9
    b = mavlink.MAVLink_local_position_ned_message(1, 1.0, 2.0, 3.0, 0.0, 0.0, 0.0).pack(tx)
    frames = list(split_frames(a + b + b"\x00\x01"))
    assert frames == [a, b]
    assert frame_header(b) == (9, 7, 1, 32)
    rx = Codec()
    msgs = rx.decode(a + b)
    assert [m.get_type() for m in msgs] == ["HEARTBEAT", "LOCAL_POSITION_NED"]
    assert rx.decode(b"\xfd\x09garbage") == []  # partial or bad data: nothing, no exception


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 255), st.integers(1, 254), st.floats(-20, 20), st.floats(-20, 20),
                          st.floats(-5, 5), st.floats(-3.2, 3.2)), min_size=1, max_size=20),
       st.integers(0, 2**32 - 1))
def test_batch_setpoint_encoder_is_byte_identical_to_pymavlink(rows, t_ms) -> None:  # type: ignore[no-untyped-def]
    seqs = np.array([r[0] for r in rows])
    targets = np.array([r[1] for r in rows])
    vel = np.array([r[2:5] for r in rows], dtype=float)
    yaw = np.array([r[5] for r in rows], dtype=float)
    frames = encode_setpoints_v2(seqs, 255, 190, t_ms, targets, vel, yaw, 2503, 1)
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    for k, frame in enumerate(frames):
        mav.seq = int(seqs[k])
        ref = mavlink.MAVLink_set_position_target_local_ned_message(
            t_ms, int(targets[k]), 1, 1, 2503, 0, 0, 0, *vel[k], 0, 0, 0, yaw[k], 0).pack(mav)
        assert frame == ref
    decoded = Codec().decode(b"".join(frames))
    assert [m.target_system for m in decoded] == targets.tolist()


@settings(max_examples=30, deadline=None)
@given(st.lists(st.binary(min_size=9, max_size=9), min_size=1, max_size=12), st.integers(1, 255),
       st.integers(1, 255))
def test_batch_frame_encoder_checksums_any_payload_as_pymavlink_does(payloads, sysid, compid) -> None:  # type: ignore[no-untyped-def]
    # HEARTBEAT payloads of random bytes (9 bytes, crc_extra 50): the affine checksum table must
    # agree with pymavlink's byte-by-byte X.25 for every byte position and value
    rows = np.frombuffer(b"".join(payloads), dtype=np.uint8).reshape(len(payloads), 9)
    seqs = np.arange(len(payloads)) * 37 % 256
    frames = encode_frames_v2(0, 50, rows, seqs, sysid, compid)
    rx = mavlink.MAVLink(None)
    for k, frame in enumerate(frames):
        msg = rx.decode(bytearray(frame))  # raises on a bad checksum
        assert (msg.get_srcSystem(), msg.get_srcComponent(), msg.get_seq()) == (sysid, compid, int(seqs[k]))
        assert bytes(msg.get_payload()[4:]) == payloads[k]


def test_single_frame_fast_path_decodes_as_parse_buffer_does() -> None:
    tx = mavlink.MAVLink(None, srcSystem=3, srcComponent=1)
    frames = [
        mavlink.MAVLink_local_position_ned_message(123, 1.5, -2.0, -3.25, 0.5, 0.0, -0.1).pack(tx),
        mavlink.MAVLink_heartbeat_message(2, 12, 0x81, 0x60000, 4, 3).pack(tx),
        mavlink.MAVLink_statustext_message(4, b"hello").pack(tx),  # truncated payload, bytes field
        mavlink.MAVLink_command_ack_message(400, 0, 0, 0, 245, 190).pack(tx),
    ]
    fast, slow = Codec(), mavlink.MAVLink(None)
    slow.robust_parsing = True
    for frame in frames:
        (a,), (b,) = fast.decode(frame), slow.parse_buffer(frame)
        assert a.get_type() == b.get_type() and a.to_dict() == b.to_dict()
        assert (a.get_seq(), a.get_srcSystem(), a.get_msgbuf()) == (b.get_seq(), b.get_srcSystem(), b.get_msgbuf())
    bad = bytearray(frames[0])
    bad[12] ^= 0x40  # a flipped payload bit: the CRC fails, the general path counts it
    assert fast.decode(bytes(bad)) == [] and fast.bad_packets == 1
