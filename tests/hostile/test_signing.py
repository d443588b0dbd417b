"""MAVLink-2 signing end to end: ``swarmgcs keys new``, signed vehicles and a signed GCS using the
same key file, and a rogue on the same ports (another socket on this host) that sends unsigned,
wrongly signed and replayed SET_POSITION_TARGET_LOCAL_NED / COMMAND_LONG frames.
"""

from __future__ import annotations

import asyncio
import os
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from gcs.chaos.rig import PARAMS, REF, TUNING, chaos_environment
from gcs.chaos.wire import _Factory
from gcs.link import LinkConfig, SigningConfig
from gcs.link.codec import frame_header, split_frames
from gcs.loop import Gcs, GcsConfig
from gcs.loop.preflight import PreflightPolicy
from px4_contract import GCS_REMOTE, FlightMode, sitl_ports
from vehicles.fleet import Fleet as VehicleFleet
from vehicles.fleet import FleetConfig

K = 4.0
MSG_COMMAND_LONG = 76
MSG_LOCAL_POSITION_NED = 32


def _keys(*args: str, cwd: Path | None = None, umask: int | None = None) -> subprocess.CompletedProcess:
    pre = (lambda: os.umask(umask)) if umask is not None else None
    return subprocess.run([sys.executable, "-m", "apps.cli", "keys", *args], capture_output=True, text=True,
                          timeout=60, cwd=cwd, preexec_fn=pre, check=False)


def test_keys_new_writes_32_bytes_0600_and_refuses_to_overwrite(tmp_path: Path) -> None:
    path = tmp_path / "swarm.key"
    r = _keys("new", str(path), umask=0)  # even a permissive umask gives 0600
    assert r.returncode == 0, r.stderr
    key = path.read_bytes()
    assert len(key) == 32 and stat.S_IMODE(path.stat().st_mode) == 0o600
    assert SigningConfig.from_key_file(path).secret_key == key
    r = _keys("new", str(path))
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and str(path) in r.stderr and "--force" in r.stderr
    assert path.read_bytes() == key  # untouched
    r = _keys("new", str(path), "--force")
    assert r.returncode == 0 and path.read_bytes() != key and stat.S_IMODE(path.stat().st_mode) == 0o600
    r = _keys("new", str(tmp_path / "no" / "such" / "dir.key"))
    assert r.returncode == 2 and r.stderr.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["swarm.key"]  # no temporary left behind
    # the vehicles take the same file (bad key files exit 2 there, tested in tests/vehicles)
    r = subprocess.run([sys.executable, "-m", "apps.cli", "vehicles", "--count", "1", "--signing-key",
                        str(tmp_path / "missing.key")], capture_output=True, text=True, timeout=60, check=False)
    assert r.returncode == 2 and "signing-key" in r.stderr


class Capture(_Factory):
    """Keeps every frame the link sends and receives (what a sniffer on the network would see)."""

    def __init__(self) -> None:
        super().__init__()
        self.tx_frames: list[bytes] = []
        self.rx_frames: list[bytes] = []

    def tx(self, data, addr, send):  # type: ignore[override]
        self.tx_frames.extend(split_frames(data))
        send(data, addr)

    def rx(self, data, addr, deliver):  # type: ignore[override]
        self.rx_frames.extend(split_frames(data))
        deliver(data, addr)


class Rogue(asyncio.DatagramProtocol):
    def __init__(self, key: bytes | None = None, sysid: int = 255, compid: int = 190) -> None:
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = 0
            from gcs.link.codec import signing_timestamp_now
            self.mav.signing.timestamp = signing_timestamp_now() + 100_000  # even "ahead" of the real GCS
        self.transport: asyncio.DatagramTransport | None = None

    def connection_made(self, transport) -> None:
        self.transport = transport

    def send(self, port: int, msg_or_bytes) -> None:
        data = msg_or_bytes if isinstance(msg_or_bytes, bytes) else msg_or_bytes.pack(self.mav)
        self.transport.sendto(data, ("127.0.0.1", port))  # type: ignore[union-attr]


async def _rogue(key: bytes | None = None, **kw) -> Rogue:
    loop = asyncio.get_running_loop()
    r = Rogue(key, **kw)
    await loop.create_datagram_endpoint(lambda: r, local_addr=("127.0.0.1", 0))
    return r


def _attacks(rogue: Rogue, port: int) -> int:
    land = FlightMode.AUTO_LAND
    msgs = [
        mavlink.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, 0b0000_1001_1100_0111, 0, 0, 0, 15.0, 0, 0,
                                                              0, 0, 0, 0, 0),
        mavlink.MAVLink_command_long_message(1, 1, 176, 0, 1, land.main, land.sub, 0, 0, 0, 0),
        mavlink.MAVLink_command_long_message(1, 1, 400, 0, 0, 21196, 0, 0, 0, 0, 0),  # force disarm
        mavlink.MAVLink_command_long_message(1, 1, 185, 0, 1, 0, 0, 0, 0, 0, 0),  # flight termination
    ]
    for m in msgs:
        rogue.send(port, m)
    return len(msgs)


async def _until(cond, timeout_s: float = 30.0) -> None:
    # wall seconds: "it happens at all" (a few datagrams or a mode change); wide for a loaded box
    async with asyncio.timeout(timeout_s):
        while not cond():
            await asyncio.sleep(0.01)  # bounded poll of an in-process counter


async def _signed_flight(tmp_path: Path, offset: int):
    key_file = tmp_path / "swarm.key"
    assert _keys("new", str(key_file)).returncode == 0
    key = key_file.read_bytes()
    # COM_OF_LOSS_T 5 s (simulated): these flights are about signing; at 4x PX4's 1 s is 0.25 s of
    # wall time, which a loaded box's scheduler can take from this process (vehicles and GCS alike),
    # and the vehicles would leave OFFBOARD. Offboard loss itself: tests/vehicles, tests/loop.
    cfg = FleetConfig(count=2, model="point", speed_factor=K, port_offset=offset, bind_host="127.0.0.1",
                      signing_key=key, param_overrides={"COM_OF_LOSS_T": 5.0})
    capture = Capture()
    # both links (--gcs-link): the GCS link's frames are verified too, and replays across links are attacks
    link = LinkConfig(host="127.0.0.1", port_offset=offset, signing=SigningConfig.from_key_file(key_file),
                      gcs_port=GCS_REMOTE)
    # (the pre-flight check sets the failsafe parameters: COM_OF_LOSS_T 5 s there too)
    policy = PreflightPolicy(values={**PreflightPolicy().values, "COM_OF_LOSS_T": 5.0}, max_offboard_loss_s=5.0)
    gcs = Gcs.open(GcsConfig(link=link, reference=REF, speed_factor=K, preflight=policy), params=PARAMS,
                   environment=chaos_environment(), tuning=TUNING, endpoint_factory=capture)
    return key, offset, cfg, capture, gcs


async def _up(gcs: Gcs) -> None:
    await gcs.wait_for_vehicles(2, timeout_s=15.0)
    for step in (gcs.arm_all, lambda: gcs.takeoff_all(6.0), gcs.start_swarm):
        r = await step()
        assert r.ok, r.describe()


async def test_rogue_unsigned_forged_and_replayed_frames_are_ignored_and_counted(tmp_path: Path, port_offset: int) -> None:
    _key, offset, cfg, capture, gcs = await _signed_flight(tmp_path, port_offset)
    port = sitl_ports(0, offset=offset).api_local
    async with VehicleFleet(cfg) as vehicles:
        await vehicles.wait_ready(timeout_s=60.0)
        async with gcs:
            await _up(gcs)
            v1 = vehicles.vehicle(1).commander
            c = vehicles.counters[0]
            sig0, rep0 = c.bad_signature, c.replay
            unsigned = await _rogue(None)
            forged = await _rogue(os.urandom(32))
            n = _attacks(unsigned, port) + _attacks(forged, port)
            await _until(lambda: c.bad_signature >= sig0 + n)
            await gcs.clock.sleep(1.0)
            assert c.bad_signature == sig0 + n  # each one counted, none accepted
            assert v1.armed and v1.mode == FlightMode.OFFBOARD
            assert v1.setpoint is not None and abs(float(np.nan_to_num(v1.setpoint.vel_ned[0]))) < 10.0
            # replay: the GCS's own signed DO_SET_MODE(OFFBOARD) to sysid 1, sent again after a hold
            offboard = [f for f in capture.tx_frames if frame_header(f) and frame_header(f)[3] == MSG_COMMAND_LONG
                        and f[2] & 0x01 and f[10 + 30] == 1 and mavlink.MAVLink(None).decode(bytearray(f)).command
                        == 176 and mavlink.MAVLink(None).decode(bytearray(f)).param2 == FlightMode.OFFBOARD.main]
            assert offboard, "no signed OFFBOARD command captured"
            r = await gcs.hold_all([1])
            assert r.ok, r.describe()
            await _until(lambda: v1.mode == FlightMode.AUTO_LOITER)
            unsigned.send(port, offboard[-1])
            await _until(lambda: c.replay >= rep0 + 1)
            await gcs.clock.sleep(0.5)
            assert v1.mode == FlightMode.AUTO_LOITER and c.replay == rep0 + 1
            # the other vehicle flew on untouched
            assert vehicles.vehicle(2).commander.mode == FlightMode.OFFBOARD and vehicles.counters[1].bad_signature == 0
            # GCS side: an unsigned "vehicle 2" claiming to be 500 m away is not believed
            spoof = await _rogue(None, sysid=2, compid=1)
            for _ in range(10):
                spoof.send(14540 + offset, mavlink.MAVLink_heartbeat_message(2, 12, 129, int(FlightMode.OFFBOARD), 4, 3))
                spoof.send(14540 + offset, mavlink.MAVLink_local_position_ned_message(0, 500.0, 0.0, -10.0, 0, 0, 0))
            # pymavlink raises "Invalid signature" for an unsigned frame: the codec counts it as a bad packet
            rejects = lambda: sum(cd.signature_rejects + cd.bad_packets
                                  for cd in gcs.link.codecs.values())
            await _until(lambda: rejects() >= 20)
            f = gcs.fleet()
            k = f.slot_of(2)
            assert abs(f.pos_ned[k, 0]) < 100 and not f.duplicate[k]
            print(f"signing: vehicle 1 dropped {c.bad_signature - sig0} unsigned/forged, {c.replay - rep0} replayed; "
                  f"GCS dropped {rejects()} unsigned")
            for r_ in (unsigned, forged, spoof):
                r_.transport.close()  # type: ignore[union-attr]
            r = await gcs.land_all(wait=True, timeout_s=60.0)
            assert r.ok, r.describe()


async def test_a_vehicle_frame_replayed_from_another_address_is_rejected(tmp_path: Path, port_offset: int) -> None:
    _key, offset, cfg, capture, gcs = await _signed_flight(tmp_path, port_offset)
    async with VehicleFleet(cfg) as vehicles:
        await vehicles.wait_ready(timeout_s=60.0)
        async with gcs:
            await gcs.wait_for_vehicles(2, timeout_s=15.0)
            await gcs.clock.sleep(1.0)
            # frames of its API-link stream (link id 0), which the GCS decodes and verifies
            frames = [f for f in capture.rx_frames if frame_header(f) and frame_header(f)[1] == 2
                      and frame_header(f)[3] == MSG_LOCAL_POSITION_NED and f[2] & 0x01 and f[-13] == 0]
            assert frames and frames[-1][2] & 0x01
            rogue = await _rogue(None)
            for f in frames[-5:]:
                rogue.send(14540 + offset, f)
            await gcs.clock.sleep(1.0)
            k = gcs.fleet().slot_of(2)
            assert not gcs.fleet().duplicate[k], gcs.link.record(2).duplicate_reason
            rec = gcs.link.record(2)
            assert rec is not None and len(rec.links) <= 2  # its API and GCS peers, not the rogue
            rogue.transport.close()  # type: ignore[union-attr]


async def test_a_gcs_link_frame_replayed_from_another_address_is_rejected(tmp_path: Path, port_offset: int) -> None:
    _key, offset, cfg, capture, gcs = await _signed_flight(tmp_path, port_offset)
    async with VehicleFleet(cfg) as vehicles:
        await vehicles.wait_ready(timeout_s=60.0)
        async with gcs:
            await gcs.wait_for_vehicles(2, timeout_s=15.0)
            await gcs.clock.sleep(1.0)
            frames = [f for f in capture.rx_frames if frame_header(f) and frame_header(f)[1] == 2
                      and f[2] & 0x01 and f[-13] == 1]
            assert frames
            rogue = await _rogue(None)
            for f in frames[-5:]:
                rogue.send(14540 + offset, f)
            await gcs.clock.sleep(1.0)
            assert not gcs.fleet().duplicate[gcs.fleet().slot_of(2)], gcs.link.record(2).duplicate_reason
            rogue.transport.close()  # type: ignore[union-attr]


async def test_rogue_frames_and_signing_state_are_visible_per_vehicle(tmp_path: Path, port_offset: int) -> None:
    _key, offset, cfg, _capture, gcs = await _signed_flight(tmp_path, port_offset)
    async with VehicleFleet(cfg) as vehicles:
        await vehicles.wait_ready(timeout_s=60.0)
        async with gcs:
            await gcs.wait_for_vehicles(2, timeout_s=15.0)
            rogue = await _rogue(None)
            n = _attacks(rogue, sitl_ports(0, offset=offset).api_local)
            await _until(lambda: vehicles.counters[0].bad_signature >= n)
            await gcs.clock.sleep(2.5)  # SYS_STATUS comes at 1 Hz
            f = gcs.fleet()
            assert f.signed.all()
            assert f.vehicle_rx_rejected[f.slot_of(1)] >= n and f.vehicle_rx_rejected[f.slot_of(2)] == 0
            rogue.transport.close()  # type: ignore[union-attr]


async def test_a_forged_frame_with_a_future_timestamp_does_not_blind_the_gcs(tmp_path: Path, port_offset: int) -> None:
    _key, offset, cfg, _capture, gcs = await _signed_flight(tmp_path, port_offset)
    async with VehicleFleet(cfg) as vehicles:
        await vehicles.wait_ready(timeout_s=60.0)
        async with gcs:
            await gcs.wait_for_vehicles(2, timeout_s=15.0)
            forger = await _rogue(os.urandom(32), sysid=2, compid=1)
            forger.mav.signing.timestamp = (1 << 48) - 1000  # far in the future
            for link_id in (0, 1):  # the vehicle's API and GCS link streams
                forger.mav.signing.link_id = link_id
                forger.send(14540 + offset, mavlink.MAVLink_heartbeat_message(2, 12, 129, 0, 4, 3))
            since = gcs.link.events_total
            await gcs.clock.sleep(3.0)
            lost = [e for e in gcs.events(since)[0] if e.sysid == 2 and str(e.kind) == "lost"]
            f = gcs.fleet()
            assert not lost and f.link_ok[f.slot_of(2)], lost
            forger.transport.close()  # type: ignore[union-attr]


async def test_a_command_replayed_to_the_vehicles_other_link_is_rejected(tmp_path: Path, port_offset: int) -> None:
    """The GCS's signed command, captured on the vehicle's API link, sent again to its GCS link."""
    _key, offset, cfg, capture, gcs = await _signed_flight(tmp_path, port_offset)
    ports = sitl_ports(0, offset=offset)
    async with VehicleFleet(cfg) as vehicles:
        await vehicles.wait_ready(timeout_s=60.0)
        async with gcs:
            await _up(gcs)
            v1 = vehicles.vehicle(1).commander
            c = vehicles.counters[0]
            offboard = [f for f in capture.tx_frames if frame_header(f) and frame_header(f)[3] == MSG_COMMAND_LONG
                        and f[2] & 0x01 and f[10 + 30] == 1 and mavlink.MAVLink(None).decode(bytearray(f)).command
                        == 176 and mavlink.MAVLink(None).decode(bytearray(f)).param2 == FlightMode.OFFBOARD.main]
            assert offboard
            r = await gcs.hold_all([1])
            assert r.ok, r.describe()
            await _until(lambda: v1.mode == FlightMode.AUTO_LOITER)
            rep0 = c.replay
            rogue = await _rogue(None)
            rogue.send(ports.gcs_local, offboard[-1])
            await _until(lambda: c.replay >= rep0 + 1 or v1.mode != FlightMode.AUTO_LOITER)
            await gcs.clock.sleep(0.5)
            assert v1.mode == FlightMode.AUTO_LOITER and c.replay == rep0 + 1
            rogue.transport.close()  # type: ignore[union-attr]
