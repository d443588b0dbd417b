"""Mission protocol, fences, AUTO.MISSION and Orbit over loopback UDP against an in-process
point-model fleet (offset ports), with a plain pymavlink client. Flight checks on simulated time."""

from __future__ import annotations

import asyncio
import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink
from test_surface import arm_and_takeoff, start, stream_setpoints
from vehicle_mavclient import Client

from px4_contract import FlightMode
from px4_contract.mavlink_enums import MavCmd, MavFrame, MavMissionResult, MavMissionType
from vehicles import Fleet
from vehicles.geo import EARTH_RADIUS_M
from vehicles.mission_protocol import PROTOCOL_TIMEOUT_S

M = mavlink
FENCE = MavMissionType.FENCE


def run(coro):
    return asyncio.run(coro)


def geo(fleet: Fleet, north_m: float, east_m: float) -> tuple[int, int]:
    s = fleet.backend.state
    lat0, lon0 = s.origin_lat_deg[0], s.origin_lon_deg[0]
    lat = lat0 + math.degrees(north_m / EARTH_RADIUS_M)
    lon = lon0 + math.degrees(east_m / (EARTH_RADIUS_M * math.cos(math.radians(lat0))))
    return int(round(lat * 1e7)), int(round(lon * 1e7))


def item(fleet: Fleet, seq: int, command: int, north: float = 0.0, east: float = 0.0, z: float = 0.0, *,
         p1: float = 0.0, p2: float = 0.0, mtype: int = MavMissionType.MISSION, here: bool = False,
         frame: int = MavFrame.GLOBAL_RELATIVE_ALT_INT):
    x, y = (0, 0) if here else geo(fleet, north, east)
    return M.MAVLink_mission_item_int_message(1, 1, seq, frame, command, 0, 1, p1, p2, 0, 0, x, y, z, mtype)


def is_(kind: str, **fields):
    def pred(m) -> bool:
        return m.get_type() == kind and all(getattr(m, k) == v for k, v in fields.items())
    return pred


async def upload(client: Client, items: list, mtype: int = MavMissionType.MISSION, attempts: int = 3) -> int:
    """Answer each MISSION_REQUEST_INT with its item; returns the MISSION_ACK type. Tried again
    from MISSION_COUNT when no ACK comes within 10 s, as a ground station does: the vehicle gives
    a transfer up after PROTOCOL_TIMEOUT_S of *its* time, 0.6 s of wall time at 8x, which a
    starved event loop on a loaded box can miss (make test with a CPU hog, 2026-12-25)."""
    for attempt in range(1, attempts + 1):
        ack = client.expect(is_("MISSION_ACK", mission_type=mtype))

        def on_request(m) -> bool:
            if m.get_type() == "MISSION_REQUEST_INT" and m.mission_type == mtype and m.seq < len(items):
                client.send(items[m.seq], 1)
            return False
        entry = (on_request, asyncio.get_running_loop().create_future())
        client.waiters.append(entry)
        try:
            client.send(M.MAVLink_mission_count_message(1, 1, len(items), mtype), 1)
            async with asyncio.timeout(10.0):
                return (await ack).type
        except TimeoutError:
            if attempt == attempts:
                raise
        finally:
            client.waiters.remove(entry)
    raise AssertionError("unreachable")


async def download(client: Client, mtype: int) -> list:
    count = client.expect(is_("MISSION_COUNT", mission_type=mtype))
    client.send(M.MAVLink_mission_request_list_message(1, 1, mtype), 1)
    async with asyncio.timeout(3.0):
        n = (await count).count
    out = []
    for seq in range(n):
        got = client.expect(is_("MISSION_ITEM_INT", seq=seq, mission_type=mtype))
        client.send(M.MAVLink_mission_request_int_message(1, 1, seq, mtype), 1)
        async with asyncio.timeout(3.0):
            out.append(await got)
    client.send(M.MAVLink_mission_ack_message(1, 1, 0, mtype), 1)
    return out


def square_fence(fleet: Fleet, half_m: float) -> list:
    corners = [(-half_m, -half_m), (half_m, -half_m), (half_m, half_m), (-half_m, half_m)]
    return [item(fleet, k, MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION, n, e, p1=4, mtype=FENCE,
                 frame=MavFrame.GLOBAL_INT) for k, (n, e) in enumerate(corners)]


def test_upload_download_and_clear_of_all_three_plans(port_offset) -> None:
    async def body():
        fleet, client = await start(port_offset)
        try:
            mission = [item(fleet, 0, MavCmd.NAV_TAKEOFF, z=5.0, here=True),
                       item(fleet, 1, MavCmd.NAV_WAYPOINT, 10.0, 0.0, 5.0)]
            fence = square_fence(fleet, 20.0) + [item(fleet, 4, MavCmd.NAV_FENCE_CIRCLE_EXCLUSION, 5.0, 5.0, p1=2.0,
                                                      mtype=FENCE)]
            rally = [item(fleet, 0, MavCmd.NAV_RALLY_POINT, -5.0, 0.0, 10.0, mtype=MavMissionType.RALLY)]
            assert await upload(client, mission) == MavMissionResult.ACCEPTED
            assert await upload(client, fence, FENCE) == MavMissionResult.ACCEPTED
            assert await upload(client, rally, MavMissionType.RALLY) == MavMissionResult.ACCEPTED
            got = await download(client, MavMissionType.MISSION)
            assert [(m.command, m.x, m.y, m.z) for m in got] == [(m.command, m.x, m.y, m.z) for m in mission]
            assert got[0].current == 1 and got[1].current == 0
            assert [m.command for m in await download(client, FENCE)] == [5001] * 4 + [5004]
            assert [m.x for m in await download(client, MavMissionType.RALLY)] == [rally[0].x]
            v = fleet.vehicle(1)
            assert v.commander.fence is not None and len(v.commander.fence.polygons) == 1
            assert len(v.commander.mission_legs) == 2
            ack = client.expect(is_("MISSION_ACK", mission_type=FENCE))
            client.send(M.MAVLink_mission_clear_all_message(1, 1, FENCE), 1)
            async with asyncio.timeout(3.0):
                assert (await ack).type == MavMissionResult.ACCEPTED
            assert v.commander.fence is None and await download(client, FENCE) == []
            assert len(await download(client, MavMissionType.MISSION)) == 2  # the others stay
        finally:
            await fleet.stop()
    run(body())


def test_bad_items_are_refused_with_px4s_results_and_leave_the_old_plan(port_offset) -> None:
    async def body():
        fleet, client = await start(port_offset)
        try:
            assert await upload(client, square_fence(fleet, 20.0), FENCE) == MavMissionResult.ACCEPTED
            polygon_cut_short = square_fence(fleet, 30.0)[:3]
            assert await upload(client, polygon_cut_short, FENCE) == MavMissionResult.INVALID
            two_vertices = [item(fleet, k, MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION, k, 0, p1=2, mtype=FENCE)
                            for k in range(2)]
            assert await upload(client, two_vertices, FENCE) == MavMissionResult.INVALID_PARAM1
            assert await upload(client, [item(fleet, 0, 31000)]) == MavMissionResult.UNSUPPORTED
            local = [item(fleet, 0, MavCmd.NAV_WAYPOINT, frame=MavFrame.LOCAL_NED)]
            assert await upload(client, local) == MavMissionResult.UNSUPPORTED_FRAME
            assert len(await download(client, FENCE)) == 4  # the accepted fence is still there
            # a payload item is accepted in MAV_FRAME_MISSION only, as PX4's mavlink_mission.cpp parses it
            speed_global = [item(fleet, 0, MavCmd.DO_CHANGE_SPEED, p1=1, p2=3.0)]
            assert await upload(client, speed_global) == MavMissionResult.UNSUPPORTED_FRAME
            photo = [item(fleet, 0, MavCmd.IMAGE_START_CAPTURE, frame=MavFrame.MISSION)]
            assert await upload(client, photo) == MavMissionResult.ACCEPTED
            # PX4 stores a circle's radius unchecked: the zero-radius inclusion circle MAVSDK-Python's
            # geofence example adds to a polygon is accepted, and the polygon alone fences the vehicle
            zero_circle = square_fence(fleet, 20.0) + [item(fleet, 4, MavCmd.NAV_FENCE_CIRCLE_INCLUSION, p1=0.0,
                                                            mtype=FENCE, here=True, frame=MavFrame.GLOBAL_INT)]
            assert await upload(client, zero_circle, FENCE) == MavMissionResult.ACCEPTED
            fence = fleet.vehicle(1).commander.fence
            assert fence is not None and len(fence.circles) == 1 and not fleet.vehicle(1).commander.fence_breached(
                fleet.vehicle(1).pos())
        finally:
            await fleet.stop()
    run(body())


def test_an_abandoned_upload_is_re_requested_then_given_up_after_the_protocol_timeout(port_offset) -> None:
    async def body():
        fleet, client = await start(port_offset)
        try:
            requests: list[float] = []

            def count_requests(m) -> bool:
                if m.get_type() == "MISSION_REQUEST_INT":
                    requests.append(fleet.sim_t)
                return False
            client.waiters.append((count_requests, asyncio.get_running_loop().create_future()))
            t0 = fleet.sim_t
            client.send(M.MAVLink_mission_count_message(1, 1, 3, 0), 1)
            text = await client.wait_for(lambda m: m.get_type() == "STATUSTEXT" and "timeout" in m.text, 10.0)
            assert text is not None and fleet.sim_t - t0 >= PROTOCOL_TIMEOUT_S
            gaps = np.diff(requests)
            assert len(requests) >= 10 and np.median(gaps) < 0.5  # re-requested every ~250 ms (sim)
            assert await upload(client, [item(fleet, 0, MavCmd.NAV_WAYPOINT, 1, 1, 5)]) == 0  # idle again
        finally:
            await fleet.stop()
    run(body())


def test_auto_mission_takes_off_flies_the_waypoints_and_lands_reporting_progress(port_offset) -> None:
    async def body():
        fleet, client = await start(port_offset)
        try:
            mission = [item(fleet, 0, MavCmd.NAV_TAKEOFF, z=4.0, here=True),
                       item(fleet, 1, MavCmd.NAV_WAYPOINT, 12.0, 0.0, 4.0, p2=1.0),
                       item(fleet, 2, MavCmd.NAV_WAYPOINT, 12.0, 8.0, 6.0, p1=1.0, p2=1.0),
                       item(fleet, 3, MavCmd.NAV_LAND, 12.0, 8.0)]
            assert await upload(client, mission) == MavMissionResult.ACCEPTED
            reached: list[tuple[int, np.ndarray]] = []
            v = fleet.vehicle(1)

            def on_reached(m) -> bool:
                if m.get_type() == "MISSION_ITEM_REACHED":
                    reached.append((m.seq, v.pos().copy()))
                return False
            client.waiters.append((on_reached, asyncio.get_running_loop().create_future()))
            assert await client.command(1, MavCmd.COMPONENT_ARM_DISARM, 1) == 0
            assert await client.command(1, MavCmd.MISSION_START, 0, 3) == 0
            await client.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == FlightMode.AUTO_MISSION)
            await client.wait_for(is_("MISSION_CURRENT", seq=2), 30.0)
            await client.wait_for(lambda m: m.get_type() == "HEARTBEAT" and not m.base_mode & 128, 60.0)
            assert [s for s, _ in reached] == [0, 1, 2, 3]
            np.testing.assert_allclose(reached[1][1][:2], [12.0, 0.0], atol=1.0)
            np.testing.assert_allclose(reached[2][1], [12.0, 8.0, -6.0], atol=1.0)
            np.testing.assert_allclose(v.pos()[:2], [12.0, 8.0], atol=1.0)
            assert v.commander.landed and v.commander.took_off
            done = client.last[(1, "MISSION_CURRENT")]
            assert done.seq == 4 and done.total == 4  # seq == total: the mission is over
        finally:
            await fleet.stop()
    run(body())


def test_a_mission_rtl_item_hands_over_to_return_mode(port_offset) -> None:
    async def body():
        fleet, client = await start(port_offset)
        try:
            # param2: a 1 m acceptance radius (0 would be NAV_ACC_RAD, 10 m: accepted where it stands)
            mission = [item(fleet, 0, MavCmd.NAV_WAYPOINT, 6.0, 0.0, 4.0, p2=1.0),
                       item(fleet, 1, MavCmd.NAV_RETURN_TO_LAUNCH, frame=MavFrame.MISSION)]
            assert await upload(client, mission) == MavMissionResult.ACCEPTED
            await arm_and_takeoff(fleet, client)
            mode = FlightMode.AUTO_MISSION
            reached = client.expect(is_("MISSION_ITEM_REACHED", seq=1))
            assert await client.command(1, MavCmd.DO_SET_MODE, 1, mode.main, mode.sub) == 0
            await client.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == FlightMode.AUTO_RTL, 30.0)
            async with asyncio.timeout(5.0):
                await reached
            np.testing.assert_allclose(fleet.vehicle(1).pos()[:2], [6.0, 0.0], atol=2.5)  # RTL began at the waypoint
        finally:
            await fleet.stop()
    run(body())


def test_mission_mode_is_refused_without_a_mission(port_offset) -> None:
    async def body():
        fleet, client = await start(port_offset)
        try:
            mode = FlightMode.AUTO_MISSION
            assert await client.command(1, MavCmd.DO_SET_MODE, 1, mode.main, mode.sub) == 2  # DENIED
            assert await client.command(1, MavCmd.MISSION_START, 0, 0) == 2
        finally:
            await fleet.stop()
    run(body())


@pytest.mark.parametrize(("gf_action", "mode_after"), [
    (0, FlightMode.OFFBOARD), (1, FlightMode.OFFBOARD), (2, FlightMode.AUTO_LOITER), (3, FlightMode.AUTO_RTL),
    (4, FlightMode.TERMINATION), (5, FlightMode.AUTO_LAND)])
def test_an_uploaded_fence_is_enforced_with_gf_action(port_offset, gf_action, mode_after) -> None:
    """Flown north in OFFBOARD at 3 m/s through the north edge of a 15 m fence: the vehicle acts
    on GF_ACTION by itself (0 none and 1 warning only keep flying).

    COM_OF_LOSS_T 5 s, not 1 s: the setpoints come from a client paced on wall time beside
    vehicles at 5x (test_surface.SPEED), and a 0.2-s stall of this process was a second without setpoints for the
    vehicle, which then held for offboard loss instead of meeting the fence (runs 23 and 27 of
    docs/reliability.md). The offboard-loss failsafe has tests of its own."""
    async def body():
        fleet, client = await start(port_offset, GF_ACTION=gf_action, COM_OF_LOSS_T=5.0)
        stop = asyncio.Event()
        streamer = None
        try:
            assert await upload(client, square_fence(fleet, 15.0), FENCE) == MavMissionResult.ACCEPTED
            await arm_and_takeoff(fleet, client)
            streamer = asyncio.ensure_future(stream_setpoints(client, stop, vn=3.0))
            await client.wait_for(lambda m: m.get_type() == "ATTITUDE", 2.0)
            mode = FlightMode.OFFBOARD
            assert await client.command(1, MavCmd.DO_SET_MODE, 1, mode.main, mode.sub) == 0
            v = fleet.vehicle(1)
            await client.wait_for(lambda m: v.pos()[0] > 20.0 or v.commander.mode != FlightMode.OFFBOARD, 30.0)
            await client.wait_for(lambda m: m.get_type() == "HEARTBEAT", 3.0)
            assert v.commander.mode == mode_after, v.commander.events
            if gf_action >= 2:
                assert 15.0 < v.pos()[0] < 17.5, v.pos()  # acted at the edge (checked at 10 Hz)
                assert any(e.startswith("geofence") and "hold" in e or "rtl" in e or "land" in e or "terminate" in e
                           for e in v.commander.events), v.commander.events
            if gf_action == 1:
                assert "geofence violated" in v.commander.events
            if gf_action == 0:
                assert not any("geofence v" in e for e in v.commander.events)
        finally:
            stop.set()
            if streamer is not None:
                await streamer
            await fleet.stop()
    run(body())


def test_do_orbit_flies_a_clockwise_circle_facing_the_centre(port_offset) -> None:
    async def body():
        fleet, client = await start(port_offset)
        try:
            await arm_and_takeoff(fleet, client)
            lat, lon = geo(fleet, 10.0, 0.0)
            v = fleet.vehicle(1)
            alt = float(fleet.backend.state.origin_alt_m[0]) + 6.0
            assert await client.command(1, MavCmd.DO_ORBIT, 6.0, 2.0, 0, 0, lat * 1e-7, lon * 1e-7, alt) == 0
            await client.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == FlightMode.POSCTL_ORBIT)
            t0 = fleet.sim_t
            await client.wait_for(lambda m: fleet.sim_t - t0 > 10.0, 20.0)  # onto the circle
            angles, radii, yaw_err = [], [], []
            t1 = fleet.sim_t
            while fleet.sim_t - t1 < 12.0:
                await client.wait_for(lambda m: m.get_type() == "ATTITUDE", 2.0)
                p = v.pos()
                radii.append(math.hypot(p[0] - 10.0, p[1]))
                angles.append(math.atan2(p[1], p[0] - 10.0))
                to_centre = math.atan2(-p[1], 10.0 - p[0])
                yaw_err.append(abs((v.yaw() - to_centre + math.pi) % (2 * math.pi) - math.pi))
                assert abs(p[2] + 6.0) < 0.5
            assert abs(np.median(radii) - 6.0) < 0.8, np.median(radii)
            turned = np.unwrap(angles)[-1] - np.unwrap(angles)[0]
            assert 12.0 * 2.0 / 6.0 * 0.7 < turned < 12.0 * 2.0 / 6.0 * 1.3, turned  # 2 m/s on 6 m, clockwise
            assert np.median(yaw_err) < 0.3
        finally:
            await fleet.stop()
    run(body())


def test_do_orbit_is_refused_on_the_ground(port_offset) -> None:
    async def body():
        fleet, client = await start(port_offset)
        try:
            assert await client.command(1, MavCmd.DO_ORBIT, 5.0, 1.0, 0, 0, math.nan, math.nan, math.nan) == 2
        finally:
            await fleet.stop()
    run(body())
