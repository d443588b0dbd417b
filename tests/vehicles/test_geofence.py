"""Fence geometry as PX4 reads an uploaded fence (vehicles.geofence), pure."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from px4_contract.mavlink_enums import MavCmd, MavMissionResult
from vehicles import geofence
from vehicles.geofence import Circle, Fence, FenceVertex, Polygon

INC, EXC = MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION, MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION
square = np.array([[-10.0, -10.0], [10.0, -10.0], [10.0, 10.0], [-10.0, 10.0]])
coord = st.floats(-50, 50, allow_nan=False)


def box(half: float, inclusion: bool = True, at=(0.0, 0.0)) -> Polygon:
    return Polygon(square * half / 10.0 + np.array(at), inclusion)


@given(n=coord, e=coord, half=st.floats(1, 40))
def test_point_in_a_square_is_its_coordinates_within_the_half_width(n, e, half) -> None:
    if min(abs(abs(n) - half), abs(abs(e) - half)) < 1e-6:
        return  # on an edge: either answer is allowed
    assert geofence.point_in_polygon(n, e, box(half).vertices_ne) == (abs(n) < half and abs(e) < half)


@given(n=coord, e=coord, k=st.integers(0, 3))
def test_the_vertex_order_does_not_matter(n, e, k) -> None:
    verts = np.roll(square, k, axis=0)
    assert geofence.point_in_polygon(n, e, verts) == geofence.point_in_polygon(n, e, verts[::-1])


def test_a_concave_polygon() -> None:
    l_shape = np.array([[0, 0], [10, 0], [10, 4], [4, 4], [4, 10], [0, 10]], dtype=float)
    assert geofence.point_in_polygon(2, 2, l_shape) and geofence.point_in_polygon(8, 2, l_shape)
    assert not geofence.point_in_polygon(8, 8, l_shape)


@given(n=coord, e=coord)
def test_px4s_rule_any_inclusion_and_no_exclusion(n, e) -> None:
    fence = Fence((box(20), box(5, at=(40.0, 0.0)), box(3, inclusion=False)),
                  (Circle((0.0, 15.0), 2.0, False),))
    in_incl = (abs(n) < 20 and abs(e) < 20) or (abs(n - 40) < 5 and abs(e) < 5)
    in_excl = (abs(n) < 3 and abs(e) < 3) or math.hypot(n, e - 15) <= 2.0
    near_edge = min(abs(abs(n) - 20), abs(abs(e) - 20), abs(abs(n) - 3), abs(abs(e) - 3), abs(abs(n - 40) - 5),
                    abs(abs(e) - 5), abs(math.hypot(n, e - 15) - 2.0)) < 1e-6
    if not near_edge:
        assert geofence.inside(fence, n, e) == (in_incl and not in_excl)


def test_only_exclusion_areas_leave_everything_else_inside() -> None:
    fence = Fence((), (Circle((0.0, 0.0), 5.0, False),))
    assert not geofence.inside(fence, 1.0, 1.0) and geofence.inside(fence, 100.0, 100.0)
    assert geofence.inside(Fence(), 1e6, 1e6)


def test_inclusion_circle() -> None:
    fence = Fence((), (Circle((10.0, 0.0), 5.0, True),))
    assert geofence.inside(fence, 12.0, 3.0) and not geofence.inside(fence, 0.0, 0.0)


def test_limits_from_home() -> None:
    home = (0.0, 0.0, 0.0)
    assert geofence.limits_breached((30.0, 40.0, -1.0), home, 49.0, 0.0)
    assert not geofence.limits_breached((30.0, 40.0, -1.0), home, 51.0, 0.0)
    assert geofence.limits_breached((0.0, 0.0, -21.0), home, 0.0, 20.0)
    assert not geofence.limits_breached((1e4, 0.0, -1e4), home, 0.0, 0.0)  # 0: off


def test_plan_checks() -> None:
    good = [FenceVertex(INC, 3, 0, 0), FenceVertex(INC, 3, 1, 0), FenceVertex(INC, 3, 1, 1),
            FenceVertex(MavCmd.NAV_FENCE_CIRCLE_EXCLUSION, 5.0, 0.5, 0.5)]
    assert geofence.check_plan(good) == MavMissionResult.ACCEPTED
    assert geofence.check_plan(good[:2]) == MavMissionResult.INVALID  # polygon cut short
    mixed = [FenceVertex(INC, 3, 0, 0), FenceVertex(EXC, 3, 1, 0), FenceVertex(INC, 3, 1, 1)]
    assert geofence.check_plan(mixed) == MavMissionResult.INVALID
    assert geofence.check_item(INC, 2) == MavMissionResult.INVALID_PARAM1
    # PX4 stores a circle's radius unchecked (mavlink_mission.cpp): radius 0 is accepted ...
    assert geofence.check_item(MavCmd.NAV_FENCE_CIRCLE_INCLUSION, 0.0) == MavMissionResult.ACCEPTED
    assert geofence.check_item(MavCmd.NAV_WAYPOINT, 0.0) == MavMissionResult.UNSUPPORTED


def test_build_fence_maps_each_vertex_through_the_projection() -> None:
    items = [FenceVertex(INC, 4, 0, 0), FenceVertex(INC, 4, 1, 0), FenceVertex(INC, 4, 1, 1),
             FenceVertex(INC, 4, 0, 1), FenceVertex(MavCmd.NAV_FENCE_CIRCLE_EXCLUSION, 2.0, 0.5, 0.5),
             FenceVertex(MavCmd.NAV_FENCE_RETURN_POINT, 0.0, 9, 9)]
    fence = geofence.build_fence(items, lambda lat, lon: (lat * 100.0, lon * 100.0))
    assert len(fence.polygons) == 1 and fence.polygons[0].inclusion
    np.testing.assert_allclose(fence.polygons[0].vertices_ne, [[0, 0], [100, 0], [100, 100], [0, 100]])
    assert fence.circles == (Circle((50.0, 50.0), 2.0, False),)
    assert geofence.inside(fence, 10, 10) and not geofence.inside(fence, 50, 51) and not geofence.inside(fence, 150, 0)


def test_a_zero_radius_inclusion_circle_contains_nothing_and_leaves_the_polygon_in_charge() -> None:
    """... and contains nothing: MAVSDK-Python's geofence example sends a polygon plus
    Circle(Point(0, 0), 0, INCLUSION), and the vehicle stays fenced by the polygon alone."""
    items = [FenceVertex(INC, 3, 0, 0), FenceVertex(INC, 3, 1, 0), FenceVertex(INC, 3, 0, 1),
             FenceVertex(MavCmd.NAV_FENCE_CIRCLE_INCLUSION, 0.0, 5.0, 5.0)]
    assert geofence.check_plan(items) == MavMissionResult.ACCEPTED
    fence = geofence.build_fence(items, lambda lat, lon: (lat * 100.0, lon * 100.0))
    assert geofence.inside(fence, 10, 10) and not geofence.inside(fence, 500, 500) and not geofence.inside(fence, 90, 90)
