"""Fuzz the ground station's MAVLink side in-process: datagrams go straight into ``Link``'s
receive handler through a socket-free endpoint factory; the loop's tick then runs over what the
link made of them, and every setpoint the link would put on the wire is decoded and checked.
"""

from __future__ import annotations

import asyncio
import math
import random
import traceback
from pathlib import Path

import numpy as np
from fuzz_frames import KINDS, corrupt, hostile_float, hostile_int, several_frames
from pymavlink.dialects.v20 import common as mavlink

from gcs.frames import GeoPoint
from gcs.link import Link, LinkConfig
from gcs.link.transport import PortRole
from gcs.loop.runner import LoopConfig, SwarmLoop
from gcs.types import CouzinParams, Environment, Tuning
from px4_contract import DEFAULT_HOME, FlightMode

REF = GeoPoint(DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg, DEFAULT_HOME.alt_amsl_m)
VEHICLE = ("127.0.0.1", 14580)
DATAGRAMS = 12_000


class FakeEndpoint:
    def __init__(self, port: int, role: PortRole) -> None:
        self.port, self.role = port, role
        self.sent: list[bytes] = []

    def sendto(self, data: bytes, addr: tuple[str, int]) -> None:
        self.sent.append(data)

    def close(self) -> None:
        pass


class FakeNet:
    """An ``EndpointFactory`` without sockets: keeps each port's handler so a test can deliver."""

    def __init__(self) -> None:
        self.ports: dict[int, tuple[object, FakeEndpoint]] = {}

    async def __call__(self, host: str, port: int, role: PortRole, handler) -> FakeEndpoint:
        ep = FakeEndpoint(port, role)
        self.ports[port] = (handler, ep)
        return ep

    def deliver(self, port: int, data: bytes, addr: tuple[str, int] = VEHICLE) -> None:
        handler, ep = self.ports[port]
        handler(data, addr, ep)


def _pack(mav: mavlink.MAVLink, msg: mavlink.MAVLink_message) -> bytes:
    buf = msg.pack(mav)
    mav.seq = (mav.seq + 1) % 256  # pack() leaves the sequence number alone
    return buf


def _vehicle_frames(mav: mavlink.MAVLink, *, mode: int = int(FlightMode.OFFBOARD)) -> list[bytes]:
    lat, lon, alt = int(REF.lat_deg * 1e7), int(REF.lon_deg * 1e7), int(REF.alt_m * 1e3)
    return [_pack(mav, m) for m in (
        mavlink.MAVLink_heartbeat_message(2, 12, 1 | 128, mode, 4, 3),
        mavlink.MAVLink_gps_global_origin_message(lat, lon, alt, 0),
        mavlink.MAVLink_local_position_ned_message(0, 1.0, 2.0, -8.0, 0.5, 0.0, 0.0),
        mavlink.MAVLink_attitude_message(0, 0.0, 0.0, 0.3, 0.0, 0.0, 0.0),
        mavlink.MAVLink_global_position_int_message(0, lat, lon, alt + 8000, 8000, 0, 0, 0, 0),
    )]


def _hostile_telemetry(rng: random.Random, mav: mavlink.MAVLink, sysid: int) -> bytes:
    f = lambda: hostile_float(rng)
    i32 = lambda: hostile_int(rng, 32, True)
    pick = rng.randrange(9)
    if pick == 0:
        msg = mavlink.MAVLink_local_position_ned_message(hostile_int(rng, 32, False), *(f() for _ in range(6)))
    elif pick == 1:
        msg = mavlink.MAVLink_attitude_message(0, *(f() for _ in range(6)))
    elif pick == 2:
        msg = mavlink.MAVLink_global_position_int_message(0, i32(), i32(), i32(), i32(), hostile_int(rng, 16, True),
                                                          hostile_int(rng, 16, True), hostile_int(rng, 16, True),
                                                          hostile_int(rng, 16, False))
    elif pick == 3:
        msg = mavlink.MAVLink_home_position_message(i32(), i32(), i32(), f(), f(), f(), [f(), f(), f(), f()],
                                                    f(), f(), f())
    elif pick == 4:
        msg = mavlink.MAVLink_gps_global_origin_message(i32(), i32(), i32(), 0)
    elif pick == 5:
        msg = mavlink.MAVLink_sys_status_message(*(hostile_int(rng, 32, False) for _ in range(3)),
                                                 hostile_int(rng, 16, False), hostile_int(rng, 16, False),
                                                 hostile_int(rng, 16, True), hostile_int(rng, 8, True),
                                                 *(hostile_int(rng, 16, False) for _ in range(6)))
    elif pick == 6:
        msg = mavlink.MAVLink_statustext_message(hostile_int(rng, 8, False), bytes(rng.randrange(256) for _ in range(50)))
    elif pick == 7:
        msg = mavlink.MAVLink_heartbeat_message(rng.randrange(40), rng.randrange(20), hostile_int(rng, 8, False),
                                                hostile_int(rng, 32, False), hostile_int(rng, 8, False), 3)
    else:
        msg = mavlink.MAVLink_command_ack_message(rng.randrange(600), hostile_int(rng, 8, False),
                                                  hostile_int(rng, 8, False), i32(), 255, 190)
    return _pack(mav, msg)


def _decoded_setpoints(eps: list[FakeEndpoint]) -> list[mavlink.MAVLink_message]:
    parser = mavlink.MAVLink(None)
    out = []
    for ep in eps:
        for data in ep.sent:
            for m in parser.parse_buffer(data) or []:
                if m.get_msgId() == mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED:
                    out.append(m)
    return out


async def test_gcs_link_survives_hostile_datagrams_and_never_sends_a_non_finite_setpoint() -> None:
    rng = random.Random(777)
    net = FakeNet()
    link = Link(LinkConfig(host="127.0.0.1"), reference=REF, endpoint_factory=net)
    env = Environment(ground=True, ceiling_d_m=-80.0, min_separation_m=0.5)
    loop = SwarmLoop(link, params=CouzinParams(r_r=1.0, dr_o=1.0, dr_a=14.0, speed_m_s=3.0), environment=env,
                     tuning=Tuning(0.0, 1.0, 0.5), config=LoopConfig())
    await link.start()
    try:
        api = 14540
        vehicles = {s: mavlink.MAVLink(None, srcSystem=s, srcComponent=1) for s in (1, 2, 3)}
        good = {s: _vehicle_frames(m) for s, m in vehicles.items()}
        for s, frames in good.items():
            for f in frames:
                net.deliver(api, f, ("127.0.0.1", 14579 + s))
        assert link.fleet().aligned.all() and link.fleet().n == 3
        for s in (1, 2, 3):
            assert link.start_stream(s)
        loop.add_to_swarm([1, 2, 3])
        sent = dict.fromkeys(KINDS + ("several",), 0)
        raised: dict[str, list[str]] = {}
        nonfinite_ticks = 0
        for k in range(DATAGRAMS):
            s = rng.choice((1, 2, 3))
            kind = rng.choice(KINDS + ("several",))
            # valid frames with fresh sequence numbers (old ones replayed would rightly read as a second
            # sender, and a duplicate sysid is never commanded: no setpoints left to check)
            good[s] = _vehicle_frames(vehicles[s])
            if kind == "hostile_values":
                data = _hostile_telemetry(rng, vehicles[s], s)
            elif kind == "several":
                data = several_frames(rng, good[s])
            else:
                data = corrupt(rng, rng.choice(good[s]), kind)
            sent[kind] += 1
            try:
                net.deliver(api, data, ("127.0.0.1", 14579 + s))  # must not raise
            except Exception as exc:  # noqa: BLE001 - collected, asserted below
                tb = traceback.extract_tb(exc.__traceback__)
                where = next((f"{Path(fr.filename).name}:{fr.lineno} {fr.name}" for fr in reversed(tb)
                              if "/gcs/link/" in fr.filename), "?")
                raised.setdefault(f"{type(exc).__name__} at {where}", []).append(str(exc)[:80])
            if k % 50 == 49:
                for f in good[s][:1]:  # keep it heard
                    net.deliver(api, f, ("127.0.0.1", 14579 + s))
                snap = loop.tick_once()
                nonfinite_ticks += int(not np.isfinite(snap.vel_sp_ned).all())
                link.fleet()  # always builds
            if k % 500 == 499:
                await asyncio.sleep(0.12)  # lets the link's 20 Hz offboard timer send (held vehicles too)
        print(f"gcs fuzz: {sum(sent.values())} datagrams {sent}; raised "
              f"{ {k: len(v) for k, v in raised.items()} }; non-finite ticks {nonfinite_ticks}")
        assert nonfinite_ticks == 0
        sps = _decoded_setpoints([ep for _, ep in net.ports.values()])
        assert len(sps) > 50, f"only {len(sps)} setpoints were sent"
        bad = [m for m in sps if not all(math.isfinite(x) for x in (m.vx, m.vy, m.vz, m.yaw))]
        assert not bad, f"{len(bad)} of {len(sps)} setpoints not finite, e.g. {bad[0]}"
        assert max(math.hypot(m.vx, m.vy) for m in sps) <= 8.0 + 1e-6
        print(f"gcs fuzz: {sum(sent.values())} datagrams {sent}; {len(sps)} setpoints checked; "
              f"task errors {link.task_errors}")
        assert not link.task_errors
        assert not raised, {k: v[:2] for k, v in raised.items()}
    finally:
        await link.close()


async def test_rejected_frames_are_visible_in_the_fleet_table() -> None:
    rng = random.Random(5)
    net = FakeNet()
    link = Link(LinkConfig(host="127.0.0.1"), reference=REF, endpoint_factory=net)
    await link.start()
    try:
        mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        frames = _vehicle_frames(mav)
        for f in frames:
            net.deliver(14540, f)
        for _ in range(200):
            net.deliver(14540, corrupt(rng, rng.choice(frames), "bad_crc"))
        status = mavlink.MAVLink_sys_status_message(0, 0, 0, 0, 12000, -1, -1, 0, 37, 0, 0, 0, 0)
        net.deliver(14540, status.pack(mav))
        fleet = link.fleet()
        assert fleet.rx_rejected[0] >= 150  # our parser's drops for this vehicle's peers
        assert fleet.vehicle_rx_rejected[0] == 37  # the vehicle's own (SYS_STATUS.errors_comm)
    finally:
        await link.close()


async def test_junk_from_many_addresses_does_not_grow_the_parser_table_without_bound() -> None:
    net = FakeNet()
    link = Link(LinkConfig(host="127.0.0.1"), reference=REF, endpoint_factory=net)
    await link.start()
    try:
        mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        for f in _vehicle_frames(mav):
            net.deliver(14540, f)
        for port in range(20_000, 40_000):
            net.deliver(14540, b"\xfd\x09junk", ("127.0.0.1", port))
        assert link.fleet().n == 1
        assert len(link.codecs) <= 1024, len(link.codecs)
    finally:
        await link.close()
