"""Geofence geometry, as PX4's navigator reads an uploaded fence plan: pure functions, no I/O.

A fence plan (mission type FENCE) is a list of items: inclusion/exclusion polygons (one item per
vertex, ``param1`` = the polygon's vertex count, consecutive items of the same command forming one
polygon) and inclusion/exclusion circles (``param1`` = radius in metres). PX4's rule
(``Geofence::isInsidePolygonOrCircle``): a position is inside the fence when it lies in at least
one inclusion area (if there is any) and in no exclusion area. The horizontal and vertical
limits from home (GF_MAX_HOR_DIST, GF_MAX_VER_DIST) are checked beside it (``limits_breached``).

Geometry is done in the vehicle's local NED (north, east in metres): ``build_fence`` takes a
function that maps (lat_deg, lon_deg) to (north_m, east_m), so the same code serves any origin.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from px4_contract.mavlink_enums import MavCmd, MavMissionResult

POLYGON_INCLUSION = MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION
POLYGON_EXCLUSION = MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION
CIRCLE_INCLUSION = MavCmd.NAV_FENCE_CIRCLE_INCLUSION
CIRCLE_EXCLUSION = MavCmd.NAV_FENCE_CIRCLE_EXCLUSION
FENCE_COMMANDS = frozenset({MavCmd.NAV_FENCE_RETURN_POINT, POLYGON_INCLUSION, POLYGON_EXCLUSION,
                            CIRCLE_INCLUSION, CIRCLE_EXCLUSION})


@dataclass(frozen=True, slots=True)
class FenceVertex:
    """One fence item as the geometry needs it (degrees; ``param1`` as uploaded)."""

    command: int
    param1: float
    lat_deg: float
    lon_deg: float


@dataclass(frozen=True, eq=False)
class Polygon:
    vertices_ne: np.ndarray  # (k, 2) north, east in metres, k >= 3
    inclusion: bool


@dataclass(frozen=True, slots=True)
class Circle:
    center_ne: tuple[float, float]
    radius_m: float
    inclusion: bool


@dataclass(frozen=True, eq=False)
class Fence:
    polygons: tuple[Polygon, ...] = ()
    circles: tuple[Circle, ...] = ()

    @property
    def empty(self) -> bool:
        return not self.polygons and not self.circles


def check_item(command: int, param1: float) -> MavMissionResult:
    """One fence item on its own, as PX4 checks it on upload."""
    if command not in FENCE_COMMANDS:
        return MavMissionResult.UNSUPPORTED
    if command in (POLYGON_INCLUSION, POLYGON_EXCLUSION):
        if not (math.isfinite(param1) and param1 >= 3 and param1 == int(param1)):
            return MavMissionResult.INVALID_PARAM1
    # a circle's radius is stored unchecked, as PX4's mavlink_mission.cpp stores circle_radius: a
    # circle of radius <= 0 (MAVSDK-Python's geofence example sends Circle(Point(0, 0), 0, ...)
    # because its GeofenceData wants one) is accepted and contains nothing (_in_circle)
    return MavMissionResult.ACCEPTED


def check_plan(items: Sequence[FenceVertex]) -> MavMissionResult:
    """The whole plan: every polygon's vertex run is complete and consistent."""
    k = 0
    while k < len(items):
        item = items[k]
        result = check_item(item.command, item.param1)
        if result != MavMissionResult.ACCEPTED:
            return result
        if item.command in (POLYGON_INCLUSION, POLYGON_EXCLUSION):
            count = int(item.param1)
            run = items[k:k + count]
            if len(run) < count or any(v.command != item.command or int(v.param1) != count for v in run):
                return MavMissionResult.INVALID
            k += count
        else:
            k += 1
    return MavMissionResult.ACCEPTED


def build_fence(items: Sequence[FenceVertex], to_ne: Callable[[float, float], tuple[float, float]]) -> Fence:
    """The plan (already ``check_plan``-ed) as local geometry; return points are not areas."""
    polygons: list[Polygon] = []
    circles: list[Circle] = []
    k = 0
    while k < len(items):
        item = items[k]
        if item.command in (POLYGON_INCLUSION, POLYGON_EXCLUSION):
            count = int(item.param1)
            pts = np.array([to_ne(v.lat_deg, v.lon_deg) for v in items[k:k + count]], dtype=float)
            pts.setflags(write=False)
            polygons.append(Polygon(pts, item.command == POLYGON_INCLUSION))
            k += count
            continue
        if item.command in (CIRCLE_INCLUSION, CIRCLE_EXCLUSION):
            circles.append(Circle(to_ne(item.lat_deg, item.lon_deg), float(item.param1),
                                  item.command == CIRCLE_INCLUSION))
        k += 1
    return Fence(tuple(polygons), tuple(circles))


def point_in_polygon(north: float, east: float, vertices_ne: np.ndarray) -> bool:
    """Even-odd rule (a ray from the point towards +east); points on an edge may go either way."""
    inside = False
    n = len(vertices_ne)
    j = n - 1
    for i in range(n):
        ni, ei = vertices_ne[i]
        nj, ej = vertices_ne[j]
        if (ni > north) != (nj > north):
            cross_e = ei + (north - ni) * (ej - ei) / (nj - ni)
            if east < cross_e:
                inside = not inside
        j = i
    return inside


def _in_circle(north: float, east: float, circle: Circle) -> bool:
    return circle.radius_m > 0 and math.hypot(north - circle.center_ne[0], east - circle.center_ne[1]) <= circle.radius_m


def inside(fence: Fence, north: float, east: float) -> bool:
    """PX4's rule: in some inclusion area (when there is one) and in no exclusion area."""
    had_inclusion = False
    in_inclusion = False
    for poly in fence.polygons:
        hit = point_in_polygon(north, east, poly.vertices_ne)
        if poly.inclusion:
            had_inclusion = True
            in_inclusion = in_inclusion or hit
        elif hit:
            return False
    for circle in fence.circles:
        hit = _in_circle(north, east, circle)
        if circle.inclusion:
            had_inclusion = True
            in_inclusion = in_inclusion or hit
        elif hit:
            return False
    return in_inclusion or not had_inclusion


def limits_breached(pos_ned: Sequence[float], home_ned: Sequence[float], max_hor_m: float, max_ver_m: float) -> bool:
    """GF_MAX_HOR_DIST / GF_MAX_VER_DIST from home (0: that limit is off)."""
    hor = math.hypot(pos_ned[0] - home_ned[0], pos_ned[1] - home_ned[1])
    up = home_ned[2] - pos_ned[2]
    return (max_hor_m > 0 and hor > max_hor_m) or (max_ver_m > 0 and up > max_ver_m)
