"""MAVSDK-Python (4.x) as an independent client against our vehicles on PX4 SITL's real ports."""

from __future__ import annotations

import asyncio

import pytest

from mavsdk.asyncio import Configuration, ComponentType, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync, VelocityNedYaw
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from vehicles import Fleet, FleetConfig

SPEED = 4.0
MODEL_16, SPEED_16 = "f450", 2.0     # 16 F450 in this process, beside the MAVSDK client
pytestmark = pytest.mark.slow


async def first(gen, pred, timeout_s: float):
    """The first item of the stream ``pred`` accepts; a stream that ends first is a failure, not None."""
    async with asyncio.timeout(timeout_s):
        async for item in gen:
            if pred(item):
                return item
    raise AssertionError(f"the stream ended before an item matched ({getattr(pred, '__name__', pred)})")


async def test_first_fails_when_the_stream_ends_without_a_match() -> None:
    async def three():
        for k in range(3):
            yield k
    assert await first(three(), lambda k: k == 2, 1.0) == 2
    with pytest.raises(AssertionError, match="stream ended"):
        await first(three(), lambda k: k > 5, 1.0)


async def system_with_id(mavsdk: Mavsdk, sysid: int, timeout_s: float):
    async with asyncio.timeout(timeout_s):
        while True:
            for system in await mavsdk.get_systems():
                if await system.get_system_id() == sysid and await system.has_autopilot():
                    return system
            await asyncio.sleep(0.1)    # polling MAVSDK's discovery list, bounded by the timeout


async def fly_north(fleet: Fleet, system, sysid: int) -> float:
    """Arm, take off, 2 m/s north for 3 s (sim), land; returns metres flown north in offboard."""
    action, offboard, telemetry = ActionAsync(system), OffboardAsync(system), TelemetryAsync(system)
    v = fleet.vehicle(sysid)
    await action.arm()
    await action.takeoff()
    await first(telemetry.subscribe_position(), lambda p: p.relative_altitude_m > 2.0, 20.0)
    await offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
    await offboard.start()
    await offboard.set_velocity_ned(VelocityNedYaw(2.0, 0.0, 0.0, 0.0))
    north0, t0 = float(v.pos()[0]), fleet.sim_t
    await first(telemetry.subscribe_position(), lambda p: fleet.sim_t - t0 >= 3.0, 20.0)
    flown = float(v.pos()[0]) - north0
    await offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
    await offboard.stop()
    await action.land()
    await first(telemetry.subscribe_armed(), lambda armed: not armed, 60.0)
    return flown


def test_mavsdk_flies_one_f450_on_14540(sitl_ports_lock):
    async def body():
        async with Fleet(FleetConfig(count=1, model="f450", speed_factor=SPEED)) as fleet:
            config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
            async with Mavsdk(config) as mavsdk:
                await mavsdk.add_any_connection("udpin://0.0.0.0:14540")
                system = await mavsdk.first_autopilot(timeout_s=10.0)
                assert system is not None
                # parameters through MAVSDK: a float and a bytewise-encoded int
                param = ParamAsync(system)
                await param.set_param_float("MIS_TAKEOFF_ALT", 3.0)
                assert abs(await param.get_param_float("MIS_TAKEOFF_ALT") - 3.0) < 1e-6
                await param.set_param_int("COM_OBL_RC_ACT", 4)
                assert await param.get_param_int("COM_OBL_RC_ACT") == 4
                assert fleet.vehicle(1).params["COM_OBL_RC_ACT"] == 4
                flown = await fly_north(fleet, system, 1)
            assert 4.0 < flown < 7.0, flown       # ≈ 6 m: 2 m/s for 3 s, less the ~1 s rise
            v = fleet.vehicle(1)
            assert not v.commander.armed and v.commander.landed
            assert any("auto-disarm after landing" in e for e in v.commander.events)
    asyncio.run(body())


def test_mavsdk_on_shared_port_flies_only_sysid_12(sitl_ports_lock):
    async def body():
        async with Fleet(FleetConfig(count=16, model=MODEL_16, speed_factor=SPEED_16)) as fleet:
            start = fleet.backend.state.pos_ned.copy()
            config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
            async with Mavsdk(config) as mavsdk:
                await mavsdk.add_any_connection("udpin://0.0.0.0:14549")
                system = await system_with_id(mavsdk, 12, 15.0)
                flown = await fly_north(fleet, system, 12)
            assert 4.0 < flown < 7.0, flown
            moved = [v.sysid for v in fleet.vehicles
                     if abs(fleet.backend.state.pos_ned[v.slot] - start[v.slot]).max() > 0.5 or v.commander.took_off]
            assert moved == [12]
    asyncio.run(body())


def test_mavsdk_goto_location_uses_do_reposition(sitl_ports_lock):
    async def body():
        async with Fleet(FleetConfig(count=1, model="point", speed_factor=SPEED)) as fleet:
            config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
            async with Mavsdk(config) as mavsdk:
                await mavsdk.add_any_connection("udpin://0.0.0.0:14540")
                system = await mavsdk.first_autopilot(timeout_s=10.0)
                action, telemetry = ActionAsync(system), TelemetryAsync(system)
                await action.arm()
                await action.takeoff()
                await first(telemetry.subscribe_position(), lambda p: p.relative_altitude_m > 2.0, 20.0)
                home = fleet.backend.state
                lat = home.origin_lat_deg[0] + 10.0 / 111_195.0          # 10 m north
                await action.goto_location(lat, home.origin_lon_deg[0], 488.0 + 6.0, 90.0)
                v = fleet.vehicle(1)
                await first(telemetry.subscribe_position(),
                            lambda p: abs(v.pos()[0] - 10.0) < 0.3 and abs(v.pos()[2] + 6.0) < 0.3, 30.0)
                assert abs(v.pos()[1]) < 0.3
    asyncio.run(body())


# ---- mission_raw, geofence and do_orbit: MAVSDK's own mission-protocol client against ours --------
async def _connect_offset(mavsdk: Mavsdk, port_offset: int):
    from px4_contract import sitl_ports
    await mavsdk.add_any_connection(f"udpin://127.0.0.1:{sitl_ports(0, offset=port_offset).api_remote}")
    system = await mavsdk.first_autopilot(timeout_s=10.0)
    assert system is not None
    return system


def _deg(fleet: Fleet, north_m: float, east_m: float) -> tuple[float, float]:
    import math
    s = fleet.backend.state
    lat0, lon0 = float(s.origin_lat_deg[0]), float(s.origin_lon_deg[0])
    return (lat0 + math.degrees(north_m / 6_378_137.0),
            lon0 + math.degrees(east_m / (6_378_137.0 * math.cos(math.radians(lat0)))))


def test_mavsdk_mission_raw_uploads_downloads_and_flies_a_mission(port_offset):
    from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
    from mavsdk.plugins.mission_raw import MissionItem

    async def body():
        async with Fleet(FleetConfig(count=1, model="point", speed_factor=SPEED, port_offset=port_offset)) as fleet:
            config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
            async with Mavsdk(config) as mavsdk:
                system = await _connect_offset(mavsdk, port_offset)
                lat, lon = _deg(fleet, 10.0, 5.0)
                nan = float("nan")
                items = [MissionItem(0, 6, 22, 1, 1, 0, 0, 0, nan, 0, 0, 5.0, 0),          # take off to 5 m
                         MissionItem(1, 6, 16, 0, 1, 0, 1.0, 0, nan, int(lat * 1e7), int(lon * 1e7), 5.0, 0),
                         MissionItem(2, 6, 21, 0, 1, 0, 0, 0, nan, int(lat * 1e7), int(lon * 1e7), 0.0, 0)]
                mission = MissionRawAsync(system)
                await mission.upload_mission(items)
                back = await mission.download_mission()
                assert [(i.seq, i.command, i.x, i.y, i.z) for i in back] == [
                    (i.seq, i.command, i.x, i.y, i.z) for i in items]
                await ActionAsync(system).arm()
                await mission.start_mission()
                v = fleet.vehicle(1)
                progress = await first(mission.subscribe_mission_progress(), lambda p: p.current == p.total == 3, 60.0)
                assert progress is not None
                await first(TelemetryAsync(system).subscribe_armed(), lambda armed: not armed, 30.0)
            assert abs(v.pos()[0] - 10.0) < 1.0 and abs(v.pos()[1] - 5.0) < 1.0, v.pos()
            assert v.commander.took_off and v.commander.landed
    asyncio.run(body())


def test_mavsdk_geofence_upload_download_and_the_vehicle_enforces_it(port_offset):
    from mavsdk.asyncio.plugins.geofence import GeofenceAsync
    from mavsdk.plugins.geofence import Circle, FenceType, GeofenceData, Point, Polygon

    async def body():
        async with Fleet(FleetConfig(count=1, model="point", speed_factor=SPEED, port_offset=port_offset,
                                     param_overrides={"GF_ACTION": 3})) as fleet:
            config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
            async with Mavsdk(config) as mavsdk:
                system = await _connect_offset(mavsdk, port_offset)
                corners = [Point(*_deg(fleet, n, e)) for n, e in ((-12, -12), (12, -12), (12, 12), (-12, 12))]
                keep_out = Circle(Point(*_deg(fleet, -8.0, 0.0)), 2.0, FenceType.EXCLUSION)
                fence = GeofenceAsync(system)
                await fence.upload_geofence(GeofenceData([Polygon(corners, FenceType.INCLUSION)], [keep_out]))
                back = await fence.download_geofence()
                assert len(back.polygons) == 1 and len(back.polygons[0].points) == 4 and len(back.circles) == 1
                assert abs(back.circles[0].radius - 2.0) < 1e-6
                assert back.polygons[0].fence_type == FenceType.INCLUSION
                v = fleet.vehicle(1)
                assert v.commander.fence is not None
                action, telemetry = ActionAsync(system), TelemetryAsync(system)
                await action.arm()
                await action.takeoff()
                await first(telemetry.subscribe_position(), lambda p: p.relative_altitude_m > 2.0, 20.0)
                lat, lon = _deg(fleet, 25.0, 0.0)  # a goto beyond the north edge: PX4 holds where it is
                await action.goto_location(lat, lon, 488.0 + 3.0, 0.0)
                await first(telemetry.subscribe_position(),
                            lambda p: "Reposition is outside geofence" in v.commander.events, 10.0)
                assert v.pos()[0] < 2.0 and v.commander.mode.name == "AUTO_LOITER", v.pos()
                offboard = OffboardAsync(system)  # flown across the edge instead: GF_ACTION = return
                await offboard.set_velocity_ned(VelocityNedYaw(2.0, 0.0, 0.0, 0.0))
                await offboard.start()
                await first(telemetry.subscribe_flight_mode(), lambda m: m.name == "RETURN_TO_LAUNCH", 30.0)
                assert 12.0 < v.pos()[0] < 18.0, v.pos()               # turned back at the fence
                await fence.clear_geofence()
                assert v.commander.fence is None
    asyncio.run(body())


def test_mavsdk_do_orbit_flies_pxs_orbit_mode(port_offset):
    import math

    from mavsdk.plugins.action import OrbitYawBehavior

    from px4_contract import FlightMode

    async def body():
        async with Fleet(FleetConfig(count=1, model="point", speed_factor=SPEED, port_offset=port_offset)) as fleet:
            config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
            async with Mavsdk(config) as mavsdk:
                system = await _connect_offset(mavsdk, port_offset)
                action, telemetry = ActionAsync(system), TelemetryAsync(system)
                await action.arm()
                await action.takeoff()
                await first(telemetry.subscribe_position(), lambda p: p.relative_altitude_m > 2.0, 20.0)
                lat, lon = _deg(fleet, 8.0, 0.0)
                await action.do_orbit(5.0, 2.0, OrbitYawBehavior.HOLD_FRONT_TO_CIRCLE_CENTER, lat, lon, 488.0 + 5.0)
                v = fleet.vehicle(1)   # MAVSDK's telemetry has no Orbit flight mode: read the vehicle's
                await first(telemetry.subscribe_position(), lambda p: v.commander.mode == FlightMode.POSCTL_ORBIT, 5.0)
                t0 = fleet.sim_t
                await first(telemetry.subscribe_position(), lambda p: fleet.sim_t - t0 > 12.0, 30.0)
                radii = []
                t1 = fleet.sim_t
                async for _ in telemetry.subscribe_position():
                    p = v.pos()
                    radii.append(math.hypot(p[0] - 8.0, p[1]))
                    if fleet.sim_t - t1 > 6.0:
                        break
                assert abs(sorted(radii)[len(radii) // 2] - 5.0) < 0.8, radii
                assert abs(v.pos()[2] + 5.0) < 0.5
    asyncio.run(body())
