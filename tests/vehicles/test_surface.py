"""The MAVLink surface over loopback UDP against an in-process point-model fleet (offset ports)."""

from __future__ import annotations

import asyncio
import math
import os
import random

import numpy as np

from pymavlink.dialects.v20 import common as mavlink

from px4_contract import PARAMS_BY_NAME, FlightMode, MainMode, ParamType, decode_param_value, encode_param_value
from px4_contract import sitl_ports
from vehicle_mavclient import Client
from vehicles import Fleet, FleetConfig
from vehicles.mav_enums import MavCmd, MavResult

SPEED = 5.0


def run(coro):
    return asyncio.run(coro)


async def start(port_offset: int, count: int = 1, key: bytes | None = None, **params):
    cfg = FleetConfig(count=count, model="point", speed_factor=SPEED, port_offset=port_offset,
                      signing_key=key, param_overrides=params)
    fleet = Fleet(cfg)
    client = await Client.bind(sitl_ports(0, offset=port_offset).api_remote, key=key)
    await fleet.start()
    await fleet.wait_ready(5.0)
    await client.heartbeat_from(1)
    client.send(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))     # as a GCS would
    await client.wait_for(lambda m: m.get_type() == "ATTITUDE")          # the vehicle locked onto us
    return fleet, client


async def stream_setpoints(client: Client, stop: asyncio.Event, vn: float = 0.0, vd: float = 0.0, hz: float = 40.0):
    while not stop.is_set():
        client.setpoint_velocity(1, vn, 0.0, vd)
        await asyncio.sleep(1.0 / hz)     # pacing a stream, not synchronisation


async def arm_and_takeoff(fleet: Fleet, client: Client) -> None:
    assert await client.command(1, MavCmd.COMPONENT_ARM_DISARM, 1) == MavResult.ACCEPTED
    assert await client.command(1, MavCmd.NAV_TAKEOFF, *[math.nan] * 7) == MavResult.ACCEPTED
    await client.wait_for(lambda m: m.get_type() == "HEARTBEAT" and
                          m.custom_mode == FlightMode.AUTO_LOITER and m.base_mode & 128, 10.0)


def test_heartbeat_identity_and_unknown_command(port_offset):
    async def body():
        fleet, client = await start(port_offset)
        try:
            hb = client.last[(1, "HEARTBEAT")]
            assert hb.type == 2 and hb.autopilot == 12 and hb.base_mode & 1
            assert hb.get_srcComponent() == 1
            assert await client.command(1, 31000) == MavResult.UNSUPPORTED
            assert await client.command(1, MavCmd.REQUEST_MESSAGE, 148) == MavResult.ACCEPTED
            ver = await client.wait_for(lambda m: m.get_type() == "AUTOPILOT_VERSION")
            assert ver.capabilities & 16 and ver.capabilities & 8192
            # SET_MESSAGE_INTERVAL: ALTITUDE at 20 Hz sim
            assert await client.command(1, MavCmd.SET_MESSAGE_INTERVAL, 141, 50_000) == MavResult.ACCEPTED
            t0 = fleet.sim_t
            for _ in range(10):
                await client.wait_for(lambda m: m.get_type() == "ALTITUDE")
            assert fleet.sim_t - t0 < 1.0
        finally:
            await fleet.stop()
            client.transport.close()
    run(body())


def test_takeoff_nan_uses_mis_takeoff_alt(port_offset):
    async def body():
        fleet, client = await start(port_offset, MIS_TAKEOFF_ALT=4.0)
        try:
            await arm_and_takeoff(fleet, client)
            z = fleet.vehicles[0].pos()[2]
            assert -4.4 < z < -3.6
        finally:
            await fleet.stop()
            client.transport.close()
    run(body())


def test_offboard_refused_without_stream_and_offboard_loss_failsafe(port_offset):
    async def body():
        fleet, client = await start(port_offset, COM_OBL_RC_ACT=4)   # 4: land
        try:
            await arm_and_takeoff(fleet, client)
            result = await client.command(1, MavCmd.DO_SET_MODE, 1, MainMode.OFFBOARD, 0)
            assert result == MavResult.TEMPORARILY_REJECTED
            # setpoints addressed to another system are no proof of life
            for _ in range(10):
                client.setpoint_velocity(1, 0, 0, 0, target=7)
                await client.wait_for(lambda m: m.get_type() == "ATTITUDE")
            assert await client.command(1, MavCmd.DO_SET_MODE, 1, MainMode.OFFBOARD, 0) == MavResult.TEMPORARILY_REJECTED
            stop = asyncio.Event()
            streamer = asyncio.create_task(stream_setpoints(client, stop))
            await client.wait_for(lambda m: m.get_type() == "POSITION_TARGET_LOCAL_NED" and m.type_mask == 0b0000_1001_1100_0111)
            assert await client.command(1, MavCmd.DO_SET_MODE, 1, MainMode.OFFBOARD, 0) == MavResult.ACCEPTED
            await client.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == FlightMode.OFFBOARD)
            stop.set()
            await streamer
            last_sp = fleet.vehicles[0].commander._sp_times[-1]
            await client.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == FlightMode.AUTO_LAND, 5.0)
            assert fleet.sim_t - last_sp >= 1.0          # COM_OF_LOSS_T
            assert any("offboard loss" in e for e in fleet.vehicles[0].commander.events)
            text = client.last[(1, "STATUSTEXT")]
            assert "offboard loss" in text.text
            # ... and lands and auto-disarms
            await client.wait_for(lambda m: m.get_type() == "HEARTBEAT" and not m.base_mode & 128, 10.0)
        finally:
            await fleet.stop()
            client.transport.close()
    run(body())


def test_data_link_loss_runs_nav_dll_act(port_offset):
    async def body():
        fleet, client = await start(port_offset, NAV_DLL_ACT=2, COM_DL_LOSS_T=5, RTL_RETURN_ALT=5.0)
        try:
            client.send(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))    # a GCS heartbeat
            await arm_and_takeoff(fleet, client)
            t_last = fleet.vehicles[0].commander.gcs_last_hb
            await client.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == FlightMode.AUTO_RTL, 8.0)
            assert fleet.sim_t - t_last >= 5.0
            assert any("data link loss" in e for e in fleet.vehicles[0].commander.events)
        finally:
            await fleet.stop()
            client.transport.close()
    run(body())


def test_param_round_trip_bytewise(port_offset):
    async def body():
        fleet, client = await start(port_offset)
        try:
            for name, value in (("MPC_XY_VEL_MAX", 7.5), ("COM_OBL_RC_ACT", 3), ("GF_ACTION", 5)):
                spec = PARAMS_BY_NAME[name]
                fut = client.expect(lambda m, n=name: m.get_type() == "PARAM_VALUE" and m.param_id == n)
                client.send(mavlink.MAVLink_param_set_message(1, 1, name.encode(), encode_param_value(value, spec.type),
                                                               int(spec.type)))
                echo = await asyncio.wait_for(fut, 3.0)
                assert decode_param_value(echo.param_value, spec.type) == value
                fut = client.expect(lambda m, n=name: m.get_type() == "PARAM_VALUE" and m.param_id == n)
                client.send(mavlink.MAVLink_param_request_read_message(1, 1, name.encode(), -1))
                read = await asyncio.wait_for(fut, 3.0)
                assert decode_param_value(read.param_value, spec.type) == value
                assert read.param_type == spec.type
            fut = client.expect(lambda m: m.get_type() == "PARAM_VALUE" and m.param_index == m.param_count - 1)
            client.send(mavlink.MAVLink_param_request_list_message(1, 1))
            last = await asyncio.wait_for(fut, 3.0)
            assert last.param_count == len(PARAMS_BY_NAME)
            assert fleet.gains.xy_vel_max[0] == 7.5
            assert decode_param_value(encode_param_value(1, ParamType.INT32), ParamType.INT32) == 1
        finally:
            await fleet.stop()
            client.transport.close()
    run(body())


def test_signing_accepts_signed_rejects_unsigned_and_replay(port_offset):
    key = os.urandom(32)

    async def body():
        fleet, client = await start(port_offset, key=key)
        try:
            hb = client.last[(1, "HEARTBEAT")]
            assert hb.get_msgbuf()[2] & 0x01          # outgoing frames are signed
            assert await client.command(1, MavCmd.COMPONENT_ARM_DISARM, 1) == MavResult.ACCEPTED
            counters = fleet.counters[0]
            # unsigned command: dropped, never acknowledged
            plain = Client(sysid=246)
            plain.transport = client.transport
            plain.peers = client.peers
            before = counters.bad_signature
            plain.send(mavlink.MAVLink_command_long_message(1, 1, MavCmd.COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0))
            assert await client.command(1, MavCmd.REQUEST_MESSAGE, 148) == MavResult.ACCEPTED
            assert counters.bad_signature == before + 1
            assert fleet.vehicles[0].commander.armed
            # wrong key: dropped
            wrong = Client(sysid=247, key=os.urandom(32))
            wrong.transport = client.transport
            wrong.peers = client.peers
            wrong.send(mavlink.MAVLink_command_long_message(1, 1, MavCmd.COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0))
            assert await client.command(1, MavCmd.REQUEST_MESSAGE, 148) == MavResult.ACCEPTED
            assert counters.bad_signature == before + 2
            # replay of a correctly signed frame: dropped
            captured = []
            client.mav.file = type("Cap", (), {"write": lambda self, b: (captured.append(b), client.send_raw(b))})()
            await client.command(1, MavCmd.REQUEST_MESSAGE, 148)
            client.send_raw(captured[-1])
            assert await client.command(1, MavCmd.REQUEST_MESSAGE, 148) == MavResult.ACCEPTED
            assert counters.replay >= 1
        finally:
            await fleet.stop()
            client.transport.close()
    run(body())


def test_fuzzed_and_hostile_input_is_dropped_and_counted(port_offset):
    async def body():
        fleet, client = await start(port_offset)
        rng = random.Random(1234)
        try:
            counters = fleet.counters[0]
            good = mavlink.MAVLink_command_long_message(1, 1, MavCmd.REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0).pack(client.mav)
            for _ in range(300):
                kind = rng.randrange(4)
                if kind == 0:
                    data = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300)))
                elif kind == 1:
                    data = good[: rng.randrange(1, len(good))]
                elif kind == 2:
                    b = bytearray(good)
                    b[rng.randrange(10, len(b))] ^= 1 + rng.randrange(255)
                    data = bytes(b)
                else:
                    data = b"\xfd" + bytes(rng.randrange(256) for _ in range(rng.randrange(0, 40)))
                client.send_raw(data, 1)
                if _ % 25 == 24:   # barrier: a valid command after the junk is still answered
                    assert await client.command(1, MavCmd.REQUEST_MESSAGE, 148) == MavResult.ACCEPTED
            for bad in (math.nan, math.inf, 1e9):
                client.setpoint_velocity(1, bad, 0, 0)
            assert await client.command(1, MavCmd.REQUEST_MESSAGE, 148) == MavResult.ACCEPTED
            assert counters.bad_frame > 50
            status = await client.wait_for(lambda m: m.get_type() == "SYS_STATUS")
            assert status.errors_comm >= 50                  # drops are reported as comm errors
            assert counters.bad_setpoint == 3
            assert fleet.vehicles[0].commander.setpoint is None
            # still alive and answering
            assert await client.command(1, MavCmd.COMPONENT_ARM_DISARM, 1) == MavResult.ACCEPTED
            assert not any(math.isnan(x) for x in fleet.backend.state.pos_ned[0])
        finally:
            await fleet.stop()
            client.transport.close()
    run(body())


def test_gcs_link_command_int_body_frame_and_force_disarm(port_offset):
    async def body():
        fleet, client = await start(port_offset)
        gcs = await Client.bind(sitl_ports(0, offset=port_offset).gcs_remote)
        try:
            hb = await gcs.heartbeat_from(1)                  # the GCS link sends to 14550 (+offset)
            assert hb.autopilot == 12
            cmd = mavlink.MAVLink_command_int_message(1, 1, 0, MavCmd.COMPONENT_ARM_DISARM, 0, 0, 1, 0, 0, 0, 0, 0, 0)
            fut = client.expect(lambda m: m.get_type() == "COMMAND_ACK" and m.command == MavCmd.COMPONENT_ARM_DISARM)
            client.send(cmd)
            assert (await asyncio.wait_for(fut, 3)).result == MavResult.ACCEPTED
            assert await client.command(1, MavCmd.NAV_TAKEOFF, *[math.nan] * 7) == MavResult.ACCEPTED
            await client.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == FlightMode.AUTO_LOITER, 10)
            # BODY_NED velocity is rotated by the current yaw
            v = fleet.vehicles[0]
            mask = 0b0000_1001_1100_0111
            client.send(mavlink.MAVLink_set_position_target_local_ned_message(
                0, 1, 1, 8, mask, 0, 0, 0, 1.0, 0, 0, 0, 0, 0, 0, 0))
            await client.wait_for(lambda m: m.get_type() == "POSITION_TARGET_LOCAL_NED" and m.type_mask == mask)
            sp = v.commander.setpoint
            yaw = v.yaw()
            assert np.allclose(sp.vel_ned[:2], [math.cos(yaw), math.sin(yaw)], atol=1e-6)
            # in the air: plain disarm denied, forced disarm accepted
            assert await client.command(1, MavCmd.COMPONENT_ARM_DISARM, 0) == MavResult.DENIED
            assert await client.command(1, MavCmd.COMPONENT_ARM_DISARM, 0, 21196) == MavResult.ACCEPTED
            assert not v.commander.armed
        finally:
            await fleet.stop()
            client.transport.close()
            gcs.transport.close()
    run(body())


def test_px4_telemetry_profile_streams_at_px4_rates(port_offset):
    async def body():
        cfg = FleetConfig(count=1, model="point", speed_factor=2.0, port_offset=port_offset, telemetry="px4")
        client = await Client.bind(sitl_ports(0, offset=port_offset).api_remote)
        async with Fleet(cfg) as fleet:
            await fleet.wait_ready(5.0)
            await client.heartbeat_from(1)
            client.send(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
            await client.wait_for(lambda m: m.get_type() == "ATTITUDE")
            counts = {"ATTITUDE": 0, "LOCAL_POSITION_NED": 0}
            client.waiters.append((lambda m: m.get_type() in counts and counts.__setitem__(m.get_type(), counts[m.get_type()] + 1) and False,
                                   asyncio.get_running_loop().create_future()))
            t0 = fleet.sim_t
            await client.wait_for(lambda m: m.get_type() == "HEARTBEAT" and fleet.sim_t - t0 >= 2.0, 5.0)
            sim = fleet.sim_t - t0
            assert 40 <= counts["ATTITUDE"] / sim <= 55              # PX4: 100 Hz, capped at the 50 Hz state update
            assert 20 <= counts["LOCAL_POSITION_NED"] / sim <= 35    # PX4 onboard: 30 Hz
        client.transport.close()
    run(body())


def test_socket_errors_are_counted_and_reported(port_offset):
    """A datagram the socket refuses (here one too big for UDP: EMSGSIZE) is counted, not dropped
    silently, and SYS_STATUS reports the count (errors_count1)."""
    async def body():
        fleet, client = await start(port_offset)
        try:
            link = next(iter(fleet.vehicle(1).links()))
            before = link.counters.socket_errors
            link.send_bytes(b"\0" * 70_000)
            assert link.counters.socket_errors == before + 1
            assert any(k.startswith("socket_errno_") for k in link.counters.by_kind), link.counters.by_kind
            status = await client.wait_for(lambda m: m.get_type() == "SYS_STATUS" and m.errors_count1 > before, 10.0)
            assert status.errors_count1 == before + 1
        finally:
            await fleet.stop()
            client.transport.close()
    run(body())
