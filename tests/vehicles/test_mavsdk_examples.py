"""MAVSDK-Python's own examples, as a new user runs them, against one of our vehicles.

Each test makes the calls of one example from MAVSDK-Python's ``examples/`` (mission.py,
offboard_attitude.py, geofence.py, follow_me_example.py) through the binding the project uses,
the native ``mavsdk`` 4.1.0 (libcmavsdk in process, no mavsdk_server), in the example's order, and
then checks what PX4 does (docs/vehicles.md, "MAVSDK's examples"). The examples' wall-clock
``asyncio.sleep`` calls become waits of simulated time, so the vehicles can run faster than real
time; the examples' coordinates, which are PX4 SITL's home, are our default home too.
"""

from __future__ import annotations

import math

import pytest
from test_mavsdk import _connect_offset, first

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from px4_contract import FlightMode
from px4_contract.mavlink_enums import MavMissionType
from vehicles import Fleet, FleetConfig

pytestmark = pytest.mark.slow
SPEED = 8.0


async def sim_sleep(fleet: Fleet, telemetry: TelemetryAsync, seconds: float) -> None:
    """The examples' ``asyncio.sleep(s)``, in the vehicle's simulated time."""
    t0 = fleet.sim_t
    await first(telemetry.subscribe_position(), lambda p: fleet.sim_t - t0 >= seconds, seconds + 30.0)


async def wait_until(fleet: Fleet, telemetry: TelemetryAsync, pred, sim_s: float) -> bool:
    """Poll ``pred`` at the position rate for at most ``sim_s`` of simulated time."""
    t0 = fleet.sim_t
    found = await first(telemetry.subscribe_position(), lambda p: pred() or fleet.sim_t - t0 > sim_s, sim_s + 60.0)
    return found is not None and pred()


async def wait_healthy(telemetry: TelemetryAsync) -> None:
    """The examples' "Waiting for drone to have a global position estimate"."""
    await first(telemetry.subscribe_health(), lambda h: h.is_global_position_ok and h.is_home_position_ok, 20.0)


def _mavsdk() -> Mavsdk:
    return Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))


def test_mission_py_uploads_speed_and_rtl_items_and_flies_them(port_offset) -> None:
    """mission.py: three fly-through waypoints at 25 m with speed 10 m/s, RTL after the mission.
    MAVSDK's Mission plugin adds a DO_CHANGE_SPEED after each waypoint and a NAV_RETURN_TO_LAUNCH
    (both MAV_FRAME_MISSION); PX4 accepts them (mavlink_mission.cpp) and flies the legs at 10 m/s."""
    import asyncio

    from mavsdk.asyncio.plugins.mission import MissionAsync
    from mavsdk.plugins.mission import MissionItem, MissionPlan

    async def body():
        async with Fleet(FleetConfig(count=1, model="point", speed_factor=SPEED, port_offset=port_offset,
                                     param_overrides={"RTL_RETURN_ALT": 30.0})) as fleet:
            async with _mavsdk() as mavsdk:
                system = await _connect_offset(mavsdk, port_offset)
                mission, telemetry = MissionAsync(system), TelemetryAsync(system)
                nan = float("nan")
                items = [MissionItem(lat, lon, 25, 10, True, nan, nan, MissionItem.CameraAction.NONE,
                                     nan, nan, nan, nan, nan)
                         for lat, lon in ((47.398039859999997, 8.5455725400000002),
                                          (47.398036222362471, 8.5450146439425509),
                                          (47.397825620791885, 8.5450092830163271))]
                await mission.set_return_to_launch_after_mission(True)
                await mission.upload_mission(MissionPlan(items))
                v = fleet.vehicle(1)
                plan = v.missions.server.plans[MavMissionType.MISSION]
                await wait_healthy(telemetry)
                await ActionAsync(system).arm()
                await mission.start_mission()
                top_speed = 0.0
                was_in_air = False
                async with asyncio.timeout(120.0):
                    async for in_air in telemetry.subscribe_in_air():   # observe_is_in_air
                        if v.commander.mode == FlightMode.AUTO_MISSION:
                            top_speed = max(top_speed, math.hypot(*fleet.backend.state.vel_ned[v.slot][:2]))
                        was_in_air = was_in_air or in_air
                        if was_in_air and not in_air:
                            break
            assert [(it.command, it.frame) for it in plan] == [(16, 3), (178, 2)] * 3 + [(20, 2)]
            run = v.commander.mission_run
            assert run is not None and run.finished and run.cruise_m_s == 10.0   # every item done, 10 m/s set
            assert 6.0 < top_speed <= 10.5, top_speed      # DO_CHANGE_SPEED 10 m/s, not MPC_XY_CRUISE's 5
            assert v.commander.landed and math.hypot(*v.pos()[:2]) < 1.0, v.pos()   # RTL: home
    asyncio.run(body())


@pytest.mark.parametrize("model", ["point", "f450"])
def test_offboard_attitude_py_flies_roll_and_thrust(port_offset, model: str) -> None:
    """offboard_attitude.py: arm, set_attitude(0, 0, 0, 0), start offboard, roll +30° / -30° / 0°
    at 60 % thrust for 2 s each, stop. PX4 accepts SET_ATTITUDE_TARGET as the offboard setpoint
    and flies the attitude and thrust as given (docs.px4.io, "Offboard Mode")."""
    import asyncio

    from mavsdk.asyncio.plugins.offboard import OffboardAsync
    from mavsdk.plugins.offboard import Attitude

    # MAVSDK streams the setpoint on wall time: at 4x a 0.3 s stall of its thread on a loaded box
    # was 1.2 s of the vehicle's time without the new setpoint (the 2-s climb at 0 deg gave
    # 0.19 m once, 2026-12-25), so the F450 flies at 2x
    async def body():
        async with Fleet(FleetConfig(count=1, model=model, speed_factor=2.0 if model == "f450" else SPEED,
                                     port_offset=port_offset)) as fleet:
            async with _mavsdk() as mavsdk:
                system = await _connect_offset(mavsdk, port_offset)
                action, offboard, telemetry = ActionAsync(system), OffboardAsync(system), TelemetryAsync(system)
                v, s = fleet.vehicle(1), fleet.backend.state
                await action.arm()
                await offboard.set_attitude(Attitude(0.0, 0.0, 0.0, 0.0))
                await offboard.start()
                assert v.commander.mode == FlightMode.OFFBOARD
                rolls, heights, modes = {}, {}, set()
                for roll in (30.0, -30.0, 0.0):
                    await offboard.set_attitude(Attitude(roll, 0.0, 0.0, 0.6))
                    t0, seen = fleet.sim_t, []

                    def sample(a, seen=seen, t0=t0) -> bool:
                        seen.append(math.degrees(s.att_rad[v.slot, 0]))
                        modes.add(v.commander.mode)
                        return fleet.sim_t - t0 >= 2.0

                    await first(telemetry.subscribe_attitude_euler(), sample, 30.0)
                    rolls[roll], heights[roll] = seen[-1], round(-float(v.pos()[2]), 2)
                height = -float(v.pos()[2])
                await offboard.stop()
                assert v.commander.mode == FlightMode.AUTO_LOITER   # MAVSDK's stop() is Hold
            assert modes == {FlightMode.OFFBOARD}, (modes, heights)  # no offboard loss on the way
            for asked, flown in rolls.items():
                assert abs(flown - asked) < 3.0, rolls
            assert height > 0.5, (height, heights)  # 60 % thrust is above hover (≈ 50 %): it climbed
    asyncio.run(body())


def test_geofence_py_polygon_is_kept_and_a_zero_radius_circle_never_leaves_mavsdk(port_offset) -> None:
    """geofence.py: an inclusion square of ±0.0001° round home. Its newer form adds the
    Circle(Point(0, 0), 0, INCLUSION) its comment says must be sent: MAVSDK 4.1.0 itself answers
    INVALID_ARGUMENT to that and sends nothing (the vehicle hears no MISSION_COUNT), so the fence
    on the vehicle is still the square. Sent on the wire, the vehicle accepts that circle as PX4
    does (tests/vehicles/test_mission_flight.py)."""
    import asyncio

    from mavsdk.asyncio.plugins.geofence import GeofenceAsync
    from mavsdk.plugins.geofence import Circle, FenceType, GeofenceData, Point, Polygon

    async def body():
        async with Fleet(FleetConfig(count=1, model="point", speed_factor=SPEED, port_offset=port_offset)) as fleet:
            async with _mavsdk() as mavsdk:
                system = await _connect_offset(mavsdk, port_offset)
                telemetry, fence = TelemetryAsync(system), GeofenceAsync(system)
                home = await first(telemetry.subscribe_home(), lambda h: math.isfinite(h.latitude_deg), 20.0)
                lat, lon = home.latitude_deg, home.longitude_deg
                square = [Point(lat - 0.0001, lon - 0.0001), Point(lat + 0.0001, lon - 0.0001),
                          Point(lat + 0.0001, lon + 0.0001), Point(lat - 0.0001, lon + 0.0001)]
                polygon = Polygon(square, FenceType.INCLUSION)
                await fence.upload_geofence(GeofenceData([polygon], []))
                v = fleet.vehicle(1)
                kept = v.commander.fence
                assert kept is not None and len(kept.polygons) == 1 and not kept.circles
                assert abs(kept.polygons[0].vertices_ne[:, 0]).max() == pytest.approx(11.1, abs=0.2)
                counts = []
                server = v.missions.server
                on_count = server.on_count
                server.on_count = lambda *a: counts.append(a) or on_count(*a)
                from mavsdk.plugins.geofence import GeofenceError
                with pytest.raises(GeofenceError, match="INVALID_ARGUMENT"):
                    await fence.upload_geofence(GeofenceData([polygon], [Circle(Point(0, 0), 0, FenceType.INCLUSION)]))
                await sim_sleep(fleet, telemetry, 1.0)
                assert counts == [] and v.commander.fence is kept
    asyncio.run(body())


def test_follow_me_example_sets_flw_tgt_params_and_follows_behind(port_offset) -> None:
    """follow_me_example.py (its calls in MAVSDK 4.x's API): arm, set_config(8 m height, 2 m
    distance, responsiveness 0.02), take off, start Follow-Me, three target locations, stop, land.
    The plugin sets PX4's FLW_TGT_* parameters, switches to AUTO.FOLLOW_TARGET and streams
    FOLLOW_TARGET; PX4 follows 2 m behind the target's course at 8 m above home, facing it
    (docs.px4.io, "Follow-Me Mode (Multicopter)")."""
    import asyncio

    from mavsdk.asyncio.plugins.follow_me import FollowMeAsync
    from mavsdk.plugins.follow_me import Config, TargetLocation

    fake_location = [[47.398039859999997, 8.5455725400000002], [47.398036222362471, 8.5450146439425509],
                     [47.397825620791885, 8.5450092830163271]]

    async def body():
        async with Fleet(FleetConfig(count=1, model="point", speed_factor=SPEED, port_offset=port_offset)) as fleet:
            async with _mavsdk() as mavsdk:
                system = await _connect_offset(mavsdk, port_offset)
                action, follow, telemetry = ActionAsync(system), FollowMeAsync(system), TelemetryAsync(system)
                v = fleet.vehicle(1)
                await wait_healthy(telemetry)
                await action.arm()
                await follow.set_config(Config(8.0, 2.0, 0.02))
                assert (v.params["FLW_TGT_HT"], v.params["FLW_TGT_DST"]) == (8.0, 2.0)
                assert v.params["FLW_TGT_RS"] == pytest.approx(0.02)
                await action.takeoff()
                await sim_sleep(fleet, telemetry, 8.0)
                await follow.start()
                await first(telemetry.subscribe_flight_mode(), lambda m: m.name == "FOLLOW_ME", 10.0)
                assert v.commander.mode == FlightMode.AUTO_FOLLOW_TARGET
                await sim_sleep(fleet, telemetry, 8.0)    # no target yet: PX4 holds (and climbs to 8 m)
                for latitude, longitude in fake_location:
                    await follow.set_target_location(TargetLocation(latitude, longitude, 0, 0, 0, 0))
                    await sim_sleep(fleet, telemetry, 2.0)
                last = v.world.geodetic_to_ned(v.slot, *fake_location[-1], 488.0)
                # the target went south from the second point to the third: behind it is north of it
                behind = (float(last[0]) + 2.0, float(last[1]))
                def yaw_off_south() -> float:
                    return abs(math.remainder(float(fleet.backend.state.att_rad[v.slot, 2]) - math.pi, 2 * math.pi))

                assert await wait_until(fleet, telemetry, lambda: math.hypot(
                    v.pos()[0] - behind[0], v.pos()[1] - behind[1]) < 0.5 and yaw_off_south() < math.radians(10),
                    30.0), (v.pos(), behind, yaw_off_south())             # and faces it: south
                assert abs(-float(v.pos()[2]) - 8.0) < 0.5, v.pos()
                await follow.stop()
                assert v.commander.mode == FlightMode.AUTO_LOITER
                await sim_sleep(fleet, telemetry, 5.0)
                await action.land()
                await first(telemetry.subscribe_armed(), lambda armed: not armed, 60.0)
    asyncio.run(body())
