"""Obstacles as top-priority neighbours (ground, ceiling, geofence, walls with a gap), the line of
sight through solids, the operator's push shed at a face, and safety events."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gcs.swarm import couzin_directions, repel_obstacles, safety_events, step
from gcs.swarm._kernels.walls import closest_away, segment_blocked, wall_clearance
from gcs.swarm.obstacles import environment_tables, turn_radius_m
from gcs.types import CouzinParams, Environment, SwarmState, Wall

N, E, D = np.eye(3)
WALL = Wall(north_m=10.0, thickness_m=2.0, gap_east_min_m=-4.0, gap_east_max_m=4.0)  # solid 9..11
R = turn_radius_m(3.0, 40.0)  # 4.3 m


def repel(pos, head, desired, env):
    out, hit = repel_obstacles(np.array([pos], float), np.array([head], float), np.array([desired], float), env, R)
    return out[0], bool(hit[0])


def test_the_clearance_is_the_margin_plus_what_a_full_rate_turn_closes():
    assert wall_clearance(1.0, R, 1.0) == pytest.approx(1.0 + R)  # head-on: the turning radius
    assert wall_clearance(0.5, R, 1.0) == pytest.approx(1.0 + 0.5 * R)
    assert wall_clearance(0.0, R, 1.0) == wall_clearance(-0.7, R, 1.0) == 1.0  # along or away: the margin
    assert turn_radius_m(6.0, 40.0) == pytest.approx(2 * R)


def test_closest_point_covers_faces_edges_and_corners():
    d, wx, wy = closest_away(7.0, 6.0, 9.0, 11.0, 4.0, np.inf)  # 2 m south of the face
    assert (d, wx, wy) == pytest.approx((2.0, -1.0, 0.0))
    d, wx, wy = closest_away(8.0, 3.0, 9.0, 11.0, 4.0, np.inf)  # south-west of the gap's corner
    assert d == pytest.approx(np.hypot(1.0, 1.0)) and wx < 0 and wy < 0
    d, wx, wy = closest_away(10.0, 3.0, 9.0, 11.0, 4.0, np.inf)  # in the slot, 1 m from its side
    assert (d, wx, wy) == pytest.approx((1.0, 0.0, -1.0))
    d, wx, wy = closest_away(10.0, 4.5, 9.0, 11.0, 4.0, np.inf)  # inside: the nearest face's normal
    assert d == 0.0 and (wx, wy) == pytest.approx((0.0, -1.0))


def test_free_space_leaves_the_direction_alone():
    out, hit = repel([0, 0, -20], N, [0, 3, 4], Environment())
    assert not hit
    np.testing.assert_array_equal(out, [0, 3, 4])


@pytest.mark.parametrize("east", [0.0, 2.0, -2.5])
def test_flying_along_the_gap_is_left_alone(east):
    env = Environment(walls=(WALL,))
    for north in (4.0, 8.9, 10.0, 11.5):  # before, at the face, inside the slot, just out
        out, hit = repel([north, east, -5], N, N, env)
        assert not hit, north
        np.testing.assert_array_equal(out, N)


def test_a_solid_ahead_repels_within_the_turning_clearance_and_turns_the_agent_along_it():
    env = Environment(walls=(WALL,))  # margin 1 m: head-on clearance 5.3 m
    out, hit = repel([4.0, 8.0, -5], N, N, env)  # 5 m from the face, head-on
    assert hit and out[0] < 0 and abs(out[1]) > 0.5  # away and along the face
    assert not repel([3.0, 8.0, -5], N, N, env)[1]  # 6 m: not yet
    graze = np.array([np.cos(1.3), np.sin(1.3), 0.0])  # closing at cos 0.27: 2.2 m clearance
    assert not repel([6.0, 8.0, -5], graze, graze, env)[1]  # 3 m away
    side = np.array([0.3, np.sqrt(1 - 0.09), 0.0])
    out, hit = repel([10.0, 3.5, -5], side, side, env)  # in the slot, 0.5 m from its east side
    assert hit and out[1] < side[1] and out[0] > 0  # out of the side, still north


def test_ground_ceiling_and_fence_are_neighbours_too():
    env = Environment(ground=True, ground_d_m=0.0, ground_clearance_m=2.0)
    out, hit = repel([0, 0, -5.0], D, D, env)  # diving, 3 m above the clearance line
    assert hit and out[2] < 0  # up
    assert not repel([0, 0, -4.5], N, N, env)[1]  # level, 2.5 m above the line
    env = Environment(ceiling_d_m=-50.0, geofence_min_ned=[-20, -20, -60], geofence_max_ned=[20, 20, 0])
    assert repel([0, 0, -48.0], -D, -D, env)[0][2] > 0  # climbing into the ceiling: down
    assert repel([17.0, 0, -30], N, N, env)[0][0] < 0  # north face ahead: back south
    assert repel([25.0, 0, -30], E, E, env)[0][0] < 0  # outside already: comes back
    assert not repel([0, 0, -30], N, N, env)[1]


def test_line_of_sight_no_neighbour_is_seen_through_a_solid():
    boxes = environment_tables(Environment(walls=(WALL,)))[2]
    assert segment_blocked(7.0, 6.0, 13.0, 6.0, boxes)  # across the solid part
    assert not segment_blocked(7.0, 0.0, 13.0, 0.0, boxes)  # through the gap
    assert not segment_blocked(7.0, 6.0, 8.0, 9.0, boxes)  # both on one side
    p = CouzinParams(r_r=1.0, dr_o=1.0, dr_a=14.0, fov_deg=360.0)
    pos = np.array([[7.0, 6.0, -5.0], [13.0, 6.0, -5.0]])  # 6 m apart with the wall between
    head = np.array([E, E])
    alone = couzin_directions(pos, head, None, p, env=Environment(walls=(WALL,)))
    np.testing.assert_array_equal(alone, head)  # nobody seen: each keeps its heading
    seen = couzin_directions(pos, head, None, p)
    assert seen[0][0] > 0.9 and seen[1][0] < -0.9  # in free space they attract each other
    for method in ("allpairs", "celllist"):  # the occlusion pass is exact in both searches
        np.testing.assert_array_equal(couzin_directions(pos, head, None, p, method, Environment(walls=(WALL,))), head)


def run_single(pos, head, env, steps, params, seed=0, u=None, alpha=0.0):
    rng = np.random.default_rng(seed)
    s = SwarmState(np.array([pos], float), np.array([head], float), True)
    inside = 0
    track = []
    for _ in range(steps):
        s = step(s, params, env, rng, u_ned=None if u is None else np.array([u], float), alpha=alpha).state
        inside += safety_events(s.pos_ned, s.active, env)[0]
        track.append(s.pos_ned[0].copy())
    return inside, np.array(track)


def test_an_agent_aimed_at_the_wall_turns_away_and_one_aimed_at_the_gap_flies_through():
    p = CouzinParams()
    env = Environment(walls=(WALL,))
    hits, track = run_single([0.0, 8.0, -5.0], N, env, 150, p)
    assert hits == 0
    in_slab = (track[:, 0] >= WALL.north_min_m) & (track[:, 0] <= WALL.north_max_m)
    assert (np.abs(track[in_slab, 1]) < 4.0).all()  # if it got past, it was through the gap
    hits, track = run_single([0.0, 0.0, -5.0], N, env, 150, p)
    assert hits == 0 and track[-1, 0] > WALL.north_max_m + 10


@pytest.mark.parametrize("alpha", [1.0, 20.0, 200.0])
def test_the_operator_cannot_press_an_agent_into_a_face(alpha):
    """A pull straight at the solid part, however strong, is shed at the face and outranked by
    the wall: the agent never enters it."""
    p = CouzinParams()
    env = Environment(walls=(WALL,))
    hits, track = run_single([0.0, 8.0, -5.0], N, env, 300, p, u=[1.0, 0.0, 0.0], alpha=alpha)
    assert hits == 0
    in_slab = (track[:, 0] >= WALL.north_min_m) & (track[:, 0] <= WALL.north_max_m)
    assert (np.abs(track[in_slab, 1]) < 4.0).all()  # slid along the face: past it only through the gap


def test_a_diving_agent_levels_off_above_the_ground():
    p = CouzinParams()
    env = Environment(ground=True, ground_d_m=0.0, ground_clearance_m=2.0)
    dive = np.array([1.0, 0.0, 1.0])
    hits, track = run_single([0.0, 0.0, -12.0], dive, env, 200, p)
    assert hits == 0 and track[:, 2].max() < 0.0


def test_safety_events_count_agents_in_obstacles_and_close_pairs():
    env = Environment(ground=True, walls=(WALL,), geofence_min_ned=[-50, -50, -60], geofence_max_ned=[50, 50, 1],
                      min_separation_m=0.5)
    pos = np.array([
        [10.0, 6.0, -5.0],  # inside the wall
        [10.0, 0.0, -5.0],  # in the gap: fine
        [0.0, 0.0, 0.5],  # below the ground
        [0.0, 70.0, -5.0],  # outside the fence
        [-30.0, 0.0, -5.0], [-30.2, 0.0, -5.0],  # a close pair
        [-40.0, 0.0, -5.0], [-40.0, 0.6, -5.0],  # apart enough
    ])
    assert safety_events(pos, None, env) == (3, 1)
    active = np.ones(len(pos), bool)
    active[[0, 5]] = False
    assert safety_events(pos, active, env) == (2, 0)


@settings(max_examples=80, deadline=None)
@given(
    pos=arrays(np.float64, (6, 3), elements=st.floats(-30, 30)),
    head=arrays(np.float64, (6, 3), elements=st.floats(-1, 1)),
    desired=arrays(np.float64, (6, 3), elements=st.floats(-20, 20)),
)
def test_repulsion_gives_finite_unit_directions_away_from_every_obstacle_it_answers(pos, head, desired):
    head = head + np.where(np.linalg.norm(head, axis=1, keepdims=True) < 1e-3, 1.0, 0.0)
    env = Environment(ground=True, ground_d_m=10.0, ceiling_d_m=-25.0, walls=(WALL, Wall(north_m=-10.0)),
                      geofence_min_ned=[-28, -28, -40], geofence_max_ned=[28, 28, 20])
    out, hit = repel_obstacles(pos, head, desired, env, R)
    assert np.isfinite(out).all()
    np.testing.assert_allclose(np.linalg.norm(out[hit], axis=1), 1.0, atol=1e-12)
    np.testing.assert_array_equal(out[~hit], desired[~hit])  # untouched where nothing is close
