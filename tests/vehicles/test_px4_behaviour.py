"""PX4's documented behaviour where ours used to differ (issue 20), on simulated time without a
network (``Fleet.step``/``advance``), for both models where the physics matters:

- RTL flies to the nearest of home and the rally points (docs.px4.io "Return Mode (Multicopter)",
  RTL_TYPE=0: "the nearest of any rally points and the home position");
- a mission waypoint is flown at MPC_XY_CRUISE, accelerating at no more than MPC_ACC_HOR, and an
  item with acceptance radius 0 is accepted within NAV_ACC_RAD (PX4 mission_block.cpp: the
  item's radius when > 0, else the default);
- Orbit holds its radius within 0.1 m at 2 m/s (docs.px4.io "Orbit (Multicopter)");
- DO_REPOSITION outside an inclusion fence: ACCEPTED by commander, the vehicle holds where it is
  and says "Reposition is outside geofence" (PX4 navigator_main.cpp).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import vehicles.geofence as geofence
from px4_contract import FlightMode
from px4_contract.mavlink_enums import MavCmd
from vehicles import Fleet, FleetConfig
from vehicles.mav_enums import MavResult
from vehicles.mission_exec import Leg, LegKind, OrbitYaw, make_orbit
from vehicles.navigator import cruise_velocity, rtl_destination


def airborne(model: str = "point", alt_m: float = 5.0, **params) -> Fleet:
    fleet = Fleet(FleetConfig(count=1, model=model, param_overrides={"MIS_TAKEOFF_ALT": alt_m, **params}))
    v = fleet.vehicles[0]
    c = v.commander
    assert c.arm(fleet.sim_t, v.pos().copy(), v.yaw()) == MavResult.ACCEPTED
    assert c.takeoff(math.nan, v.pos().copy(), v.yaw(), fleet.sim_t) == MavResult.ACCEPTED
    fleet.advance(alt_m / 1.5 + 4.0, telemetry=False)
    assert c.mode == FlightMode.AUTO_LOITER and not c.landed
    return fleet


def run_until(fleet: Fleet, done, limit_s: float) -> None:
    t0 = fleet.sim_t
    while not done() and fleet.sim_t - t0 < limit_s:
        fleet.step()
    assert done(), f"not done within {limit_s} s of simulated time"


def test_rtl_destination_is_the_nearest_of_home_and_rally_points() -> None:
    home = np.zeros(3)
    rally = [np.array([30.0, 0.0, 0.0]), np.array([0.0, -12.0, 0.0])]
    assert rtl_destination(home, rally, [25.0, 1.0, -5.0]) is rally[0]
    assert rtl_destination(home, rally, [2.0, -3.0, -5.0]) is home
    assert rtl_destination(home, [], [25.0, 1.0, -5.0]) is home


def test_rtl_lands_at_a_rally_point_closer_than_home() -> None:
    fleet = airborne(RTL_RETURN_ALT=6.0)
    v, c = fleet.vehicles[0], fleet.vehicles[0].commander
    c.rally_ned = [np.array([14.0, 6.0, 0.0])]
    c.enter_hold(np.array([10.0, 6.0, -6.0]), v.yaw())  # fly to 10 m N, 6 m E: the rally point is 4 m away
    fleet.advance(10.0, telemetry=False)
    assert c.rtl(v.pos().copy(), v.yaw()) == MavResult.ACCEPTED
    run_until(fleet, lambda: not c.armed, 60.0)
    np.testing.assert_allclose(v.pos()[:2], [14.0, 6.0], atol=1.0)
    # and with the rally point farther than home, it lands at home
    fleet = airborne(RTL_RETURN_ALT=6.0)
    v, c = fleet.vehicles[0], fleet.vehicles[0].commander
    c.rally_ned = [np.array([40.0, 0.0, 0.0])]
    c.enter_hold(np.array([6.0, 0.0, -6.0]), v.yaw())
    fleet.advance(8.0, telemetry=False)
    c.rtl(v.pos().copy(), v.yaw())
    run_until(fleet, lambda: not c.armed, 60.0)
    np.testing.assert_allclose(v.pos()[:2], [0.0, 0.0], atol=1.0)


@pytest.mark.parametrize("model", ["point", "f450"])
def test_rtl_returns_at_mpc_xy_cruise_not_at_the_velocity_limit(model: str) -> None:
    """PX4's navigator gives RTL no cruising speed of its own (Navigator::get_cruising_speed is -1
    outside a planned mission), so the flight task flies it at MPC_XY_CRUISE."""
    fleet = airborne(model, alt_m=6.0, RTL_RETURN_ALT=6.0, MPC_XY_CRUISE=4.0, MPC_ACC_HOR=2.0)
    v, c = fleet.vehicles[0], fleet.vehicles[0].commander
    c.enter_hold(np.array([50.0, 0.0, -6.0]), v.yaw())
    fleet.advance(30.0, telemetry=False)
    assert abs(v.pos()[0] - 50.0) < 1.0
    assert c.rtl(v.pos().copy(), v.yaw()) == MavResult.ACCEPTED
    speeds, t0 = [], fleet.sim_t
    while c.armed and fleet.sim_t - t0 < 90.0:
        fleet.step()
        speeds.append(math.hypot(*fleet.backend.state.vel_ned[0, :2]))
    assert not c.armed
    assert 3.7 < max(speeds) < 4.4, max(speeds)  # MPC_XY_CRUISE, not MPC_XY_VEL_MAX (12 m/s)
    np.testing.assert_allclose(v.pos()[:2], [0.0, 0.0], atol=1.0)


def test_cruise_profile_respects_speed_and_acceleration() -> None:
    speed, pos, target = 0.0, np.zeros(2), np.array([100.0, 0.0])
    speeds = []
    for _ in range(500):
        vel, speed = cruise_velocity(pos, target, speed, 5.0, 3.0, 0.02)
        speeds.append(speed)
        pos = pos + vel * 0.02
    assert max(speeds) == pytest.approx(5.0)
    assert max(np.diff([0.0] + speeds)) <= 3.0 * 0.02 + 1e-12  # MPC_ACC_HOR per step
    _, near = cruise_velocity(np.array([99.5, 0.0]), target, 5.0, 5.0, 3.0, 0.02)
    assert near == pytest.approx(math.sqrt(2 * 3.0 * 0.5))  # braking to stop at the waypoint


@pytest.mark.parametrize("model", ["point", "f450"])
def test_a_waypoint_is_flown_at_mpc_xy_cruise(model: str) -> None:
    fleet = airborne(model, MPC_XY_CRUISE=4.0, MPC_ACC_HOR=2.0)
    v, c = fleet.vehicles[0], fleet.vehicles[0].commander
    target = np.array([60.0, 0.0, v.pos()[2]])
    c.mission_legs = [Leg(0, LegKind.WAYPOINT, target, acceptance_m=1.0)]
    assert c.start_mission(0, v.pos().copy(), v.yaw()) == MavResult.ACCEPTED
    speeds, t0 = [], fleet.sim_t
    while c.mode == FlightMode.AUTO_MISSION and fleet.sim_t - t0 < 60.0:
        fleet.step()
        speeds.append(math.hypot(*fleet.backend.state.vel_ned[0, :2]))
    assert c.mode == FlightMode.AUTO_LOITER and c.events[-1] == "mission finished"
    assert 3.7 < max(speeds) < 4.4  # MPC_XY_CRUISE, not MPC_XY_VEL_MAX (12 m/s)
    first_s = next(k for k, s in enumerate(speeds) if s > 3.0) * fleet.dt
    assert first_s > 1.2  # 3 m/s at 2 m/s^2 takes 1.5 s
    np.testing.assert_allclose(v.pos()[:2], target[:2], atol=1.0)


def test_nav_acc_rad_is_the_acceptance_radius_of_an_item_without_one() -> None:
    from vehicles.mission_exec import legs_from_items
    from vehicles.mission_protocol import MissionItem
    # frame 6 = MAV_FRAME_GLOBAL_RELATIVE_ALT_INT; param2 is NAV_WAYPOINT's acceptance radius
    items = [MissionItem(command=MavCmd.NAV_WAYPOINT, frame=6, param2=0.0, x=10, y=10, z=5.0, seq=0),
             MissionItem(command=MavCmd.NAV_WAYPOINT, frame=6, param2=3.0, x=10, y=10, z=5.0, seq=1)]
    legs = legs_from_items(items, lambda lat, lon, alt: np.zeros(3), 488.0, default_acceptance_m=10.0)
    assert [leg.acceptance_m for leg in legs] == [10.0, 3.0]


@pytest.mark.parametrize("model", ["point", "f450"])
def test_orbit_holds_its_radius_within_a_decimetre_at_2_m_s(model: str) -> None:
    fleet = airborne(model, alt_m=8.0)
    v, c = fleet.vehicles[0], fleet.vehicles[0].commander
    p = v.pos().copy()
    orbit = make_orbit((p[0] + 5.0, p[1]), p[2], 5.0, 2.0, OrbitYaw.FRONT_TO_CENTER, v.yaw())
    assert c.start_orbit(orbit, p, v.yaw()) == MavResult.ACCEPTED
    fleet.advance(40.0, telemetry=False)  # fly onto the circle and settle (about 2.5 laps)
    radii = []
    for _ in range(int(16.0 / fleet.dt)):  # one lap
        fleet.step()
        q = v.pos()
        radii.append(math.hypot(q[0] - orbit.center_ne[0], q[1] - orbit.center_ne[1]))
    assert max(abs(r - 5.0) for r in radii) <= 0.1, (min(radii), max(radii))
    assert 1.8 < math.hypot(*fleet.backend.state.vel_ned[0, :2]) < 2.2


def test_reposition_outside_an_inclusion_fence_is_refused_as_px4_does() -> None:
    fleet = airborne()
    v, c = fleet.vehicles[0], fleet.vehicles[0].commander
    square = [geofence.FenceVertex(MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION, 4, lat, lon)
              for lat, lon in ((-20, -20), (-20, 20), (20, 20), (20, -20))]
    c.fence = geofence.build_fence(square, lambda lat, lon: (lat, lon))  # degrees as metres: a 40 m square
    here = v.pos().copy()
    assert c.reposition(np.array([50.0, 0.0, here[2]]), math.nan, here, v.yaw()) == MavResult.ACCEPTED
    assert c.mode == FlightMode.AUTO_LOITER and c.events[-1] == "Reposition is outside geofence"
    fleet.advance(6.0, telemetry=False)
    np.testing.assert_allclose(v.pos(), here, atol=0.3)  # held where it was
    assert c.reposition(np.array([10.0, 0.0, here[2]]), math.nan, v.pos().copy(), v.yaw()) == MavResult.ACCEPTED
    fleet.advance(12.0, telemetry=False)
    np.testing.assert_allclose(v.pos()[:2], [10.0, 0.0], atol=0.5)  # inside: flown


# ---- issue 20, item 7: what MAVSDK's examples ask of PX4 ---------------------------------------
def test_do_change_speed_sets_the_mission_cruise_and_nav_delay_holds() -> None:
    """DO_CHANGE_SPEED's param2 > 0 is the cruise speed from there on, -2 the default again
    (MAVLink common; PX4 mission_block.cpp); NAV_DELAY holds for param1 s; payload items pass."""
    from vehicles.mission_exec import MissionRun

    here = np.zeros(3)
    nan3 = np.full(3, math.nan)
    legs = [Leg(0, LegKind.SPEED, nan3, 8.0), Leg(1, LegKind.PAYLOAD, nan3), Leg(2, LegKind.DELAY, nan3, 2.0),
            Leg(3, LegKind.SPEED, nan3, -2.0), Leg(4, LegKind.LOITER, nan3)]
    run = MissionRun(legs)
    guidance, reached = run.step(0.0, here, landed=False)
    assert reached == [0, 1] and guidance.kind == LegKind.DELAY and run.cruise_m_s == 8.0
    assert run.step(1.9, here, landed=False)[1] == []
    guidance, reached = run.step(2.0, here, landed=False)
    assert reached == [2, 3] and guidance.kind == LegKind.LOITER and run.cruise_m_s is None


@pytest.mark.parametrize("model", ["point", "f450"])
def test_offboard_attitude_is_flown_as_given(model: str) -> None:
    """SET_ATTITUDE_TARGET in OFFBOARD (what MAVSDK's set_attitude streams): roll and thrust as
    given, no position loop (docs.px4.io, "Offboard Mode": attitude and thrust setpoints)."""
    from vehicles.commander import OffboardSetpoint

    fleet = airborne(model)
    v, c = fleet.vehicles[0], fleet.vehicles[0].commander
    nan3 = np.full(3, math.nan)
    sp = OffboardSetpoint(nan3, nan3, 0.0, math.nan, (math.radians(20.0), 0.0, 0.55))
    c.on_setpoint(sp, fleet.sim_t)
    assert c.set_mode(FlightMode.OFFBOARD, fleet.sim_t, v.pos().copy(), v.yaw()) == MavResult.ACCEPTED
    east0 = float(v.pos()[1])
    for _ in range(100):  # 2 s, the setpoint restreamed at 50 Hz
        c.on_setpoint(sp, fleet.sim_t)
        fleet.step()
    roll = math.degrees(float(fleet.backend.state.att_rad[0, 0]))
    assert abs(roll - 20.0) < 2.0, roll
    assert float(v.pos()[1]) - east0 > 1.0  # rolled right: accelerating east
    assert c.mode == FlightMode.OFFBOARD


def test_follow_target_holds_without_a_target_then_follows_behind_it() -> None:
    """Follow-Me (docs.px4.io "Follow-Me Mode (Multicopter)"): no target, hold; a target moving
    north is followed FLW_TGT_DST behind (south of) it at FLW_TGT_HT above home, facing it."""
    fleet = airborne(FLW_TGT_DST=4.0, FLW_TGT_HT=8.0)
    v, c = fleet.vehicles[0], fleet.vehicles[0].commander
    assert c.set_mode(FlightMode.AUTO_FOLLOW_TARGET, fleet.sim_t, v.pos().copy(), v.yaw()) == MavResult.ACCEPTED
    start = v.pos().copy()
    fleet.advance(2.0, telemetry=False)
    assert np.allclose(v.pos()[:2], start[:2], atol=0.2)  # nothing heard: it stays
    target = np.array([10.0, 0.0, 0.0])
    for k in range(40 * 50):  # 40 s: the target walks north at 1 m/s, FOLLOW_TARGET at 5 Hz
        if k % 10 == 0:
            c.follow.measure(fleet.sim_t, target.copy(), None, 0.1)
        target[0] += 1.0 * 0.02
        fleet.step()
    behind = target - np.array([4.0, 0.0, 0.0])
    assert math.hypot(*(v.pos()[:2] - behind[:2])) < 1.0, (v.pos(), behind)
    assert abs(-float(v.pos()[2]) - 8.0) < 0.3
    assert abs(math.remainder(float(fleet.backend.state.att_rad[0, 2]), 2 * math.pi)) < math.radians(10)  # north
    assert c.arm(fleet.sim_t, v.pos().copy(), v.yaw()) == MavResult.ACCEPTED  # already armed
    c.follow.heard_s -= 10.0  # the target goes quiet: lost, hold
    here = v.pos().copy()
    fleet.advance(3.0, telemetry=False)
    assert math.hypot(*(v.pos()[:2] - here[:2])) < 1.5


@pytest.mark.parametrize("interval_s", [0.125, 0.5, 1.0, 8.0])
def test_a_follow_target_sent_again_keeps_its_course_whatever_the_interval(interval_s: float) -> None:
    """MAVSDK resends the last target location about once a second of wall time, so a vehicle
    at any speed factor hears a target that stopped as the same position again and again: its
    course (south here) must stay, or the vehicle goes round to the target's other side (F22)."""
    from vehicles.follow import FollowTarget

    target, t = FollowTarget(), 0.0
    for north in (40.0, 30.0, 20.0):  # moving south at 10 m/s
        target.measure(t, np.array([north, 0.0, 0.0]), None, 0.02)
        t += 1.0
    assert target.course_rad == pytest.approx(math.pi)
    for _ in range(40):  # then standing still at N 20, sent again
        target.measure(t, np.array([20.0, 0.0, 0.0]), None, 0.02)
        t += interval_s
        assert target.course_rad == pytest.approx(math.pi), (interval_s, target.vel_ned)
    assert float(np.hypot(*target.vel_ned[:2])) < 0.5 and abs(float(target.pos_ned[0]) - 20.0) < 0.1
