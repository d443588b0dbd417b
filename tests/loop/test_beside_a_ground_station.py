"""swarmgcs beside a ground station: by default it takes only PX4's offboard-API links
(14540+i) and leaves the GCS port (14550) to QGroundControl. Here a pymavlink listener holds
14550 (+offset) and plays that second GCS, with QGroundControl's identity 255/190, while
swarmgcs flies 16 point-model vehicles sped up, in lockstep: both see every vehicle, nothing is lost."""

from __future__ import annotations

import asyncio
import contextlib
import socket

import pytest
from loop_helpers import ENV, MILLING, TUNING, Worker, gcs_config
from pymavlink.dialects.v20 import common as mavlink

from gcs.link import EventKind
from gcs.link.config import DEFAULT_COMPONENT_ID, DEFAULT_SYSTEM_ID, LinkConfig
from gcs.loop import Gcs
from gcs.loop.lockstep import LockstepClock
from px4_contract import GCS_REMOTE

pytestmark = pytest.mark.slow

N = 16
# the lockstep clock's ceiling: the vehicles step on the GCS's clock, so a busy box slows the
# flight rather than timing out the GCS's replies. On their own clocks at 2x, 64 parameter sets at
# once (the pre-flight of 16 vehicles) waited 0.25 s of wall time per try at load 6-8, went
# unconfirmed, and the pre-flight refused the swarm (run 23 of docs/reliability.md)
K = 4.0


def test_default_link_leaves_the_gcs_port_and_identity_to_a_ground_station() -> None:
    cfg = LinkConfig()
    assert cfg.gcs_port is None
    assert [role for _, role in cfg.bind_ports()] == ["api"] * 10
    assert (cfg.system_id, cfg.component_id) != (255, 190)  # QGroundControl's
    assert (DEFAULT_SYSTEM_ID, DEFAULT_COMPONENT_ID) == (cfg.system_id, cfg.component_id)
    assert LinkConfig(gcs_port=GCS_REMOTE).bind_ports()[-1] == (GCS_REMOTE, "gcs")


class SecondGcs(asyncio.DatagramProtocol):
    """A ground station on the GCS port: one parser per vehicle address, a HEARTBEAT (type GCS,
    as QGroundControl: sysid 255, compid 190) to every vehicle it has heard, per-vehicle counts
    of HEARTBEAT and position messages and of sequence gaps."""

    def __init__(self) -> None:
        self.transport: asyncio.DatagramTransport | None = None
        self._parsers: dict[tuple[str, int], mavlink.MAVLink] = {}
        self._out = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.heartbeats: dict[int, int] = {}
        self.positions: dict[int, int] = {}
        self.lost: dict[int, int] = {}
        self._seq: dict[int, int] = {}
        self.commands_seen = 0

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        parser = self._parsers.get(addr)
        if parser is None:
            parser = self._parsers[addr] = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
            parser.robust_parsing = True
        for msg in parser.parse_buffer(data) or []:
            sysid, mid = msg.get_srcSystem(), msg.get_msgId()
            if mid < 0 or msg.get_srcComponent() != 1:
                continue
            last = self._seq.get(sysid)
            if last is not None:
                self.lost[sysid] = self.lost.get(sysid, 0) + (msg.get_seq() - last - 1) % 256
            self._seq[sysid] = msg.get_seq()
            if mid == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
                self.heartbeats[sysid] = self.heartbeats.get(sysid, 0) + 1
            elif mid in (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT):
                self.positions[sysid] = self.positions.get(sysid, 0) + 1
            elif mid in (mavlink.MAVLINK_MSG_ID_COMMAND_LONG, mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED):
                self.commands_seen += 1

    def heartbeat(self) -> None:
        if self.transport is None:
            return
        hb = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                               mavlink.MAV_STATE_ACTIVE, 3).pack(self._out)
        self._out.seq = (self._out.seq + 1) % 256
        for addr in self._parsers:
            self.transport.sendto(hb, addr)

    def reset_counts(self) -> None:
        self.heartbeats.clear()
        self.positions.clear()
        self.lost.clear()


async def test_sixteen_vehicles_fly_while_a_second_gcs_holds_the_gcs_port(port_offset: int) -> None:
    offset = port_offset
    loop = asyncio.get_running_loop()
    transport, qgc = await loop.create_datagram_endpoint(
        SecondGcs, local_addr=("127.0.0.1", GCS_REMOTE + offset))  # before swarmgcs: it must not want it
    sock = transport.get_extra_info("socket")
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)

    async def beat() -> None:
        while True:
            qgc.heartbeat()
            await asyncio.sleep(0.5 / K)  # pacing a sender: 2 Hz of simulated time at the ceiling, more when slower

    beating = asyncio.create_task(beat())
    try:
        async with LockstepClock(K) as clock:
            worker = Worker(N, list(range(N)), offset=offset, speed_factor=K, lockstep=clock.address)
            try:
                await worker.start()
                async with Gcs.open(gcs_config(offset, K), params=MILLING, environment=ENV, tuning=TUNING,
                                    clock=clock) as gcs:
                    assert GCS_REMOTE + offset not in gcs.link.ports
                    sysids = await gcs.wait_for_vehicles(N, timeout_s=30.0)
                    assert sysids == list(range(1, N + 1))
                    for step in (gcs.arm_all, lambda: gcs.takeoff_all(8.0, separation_m=1.0), gcs.start_swarm):
                        result = await step()
                        assert result.ok, result.describe()
                    since = gcs.link.events_total
                    qgc.reset_counts()
                    members: list[int] = []
                    gcs.loop.tick_listeners.append(lambda snap, out: members.append(int(snap.members.sum())))
                    fly_s = 15.0
                    await gcs.clock.sleep(fly_s)
                    # swarmgcs: every vehicle in the swarm all along, none lost, no sequence gaps
                    snap = gcs.snapshot()
                    assert snap is not None
                    assert min(members) == N, (min(members), gcs.events(since)[0])
                    lost = [e for e in gcs.events(since)[0] if e.kind in (EventKind.LOST, EventKind.OFFBOARD_LOST)]
                    assert not lost, lost
                    assert snap.fleet.link_ok.all() and float(snap.fleet.packet_loss.max()) == 0.0, snap.fleet.packet_loss
                    # the second GCS: every vehicle's heartbeat and position, at the GCS link's rates
                    # (HEARTBEAT 1 Hz, positions 4 + 4 Hz of simulated time), no sequence gap
                    assert sorted(qgc.heartbeats) == sysids, qgc.heartbeats
                    assert sorted(qgc.positions) == sysids, qgc.positions
                    assert min(qgc.heartbeats.values()) >= 0.5 * fly_s, qgc.heartbeats
                    assert min(qgc.positions.values()) >= 0.5 * 8 * fly_s, qgc.positions
                    assert sum(qgc.lost.values()) == 0, qgc.lost
                    assert qgc.commands_seen == 0  # swarmgcs talks on the API links only
                    assert len(clock.members) == 1  # the worker steps on the clock
                    result = await gcs.land_all(sysids, wait=True, timeout_s=120.0)
                    assert result.ok, result.describe()
            finally:
                await worker.stop()
    finally:
        beating.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await beating
        transport.close()
