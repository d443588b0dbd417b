"""Geodetic <-> ECEF <-> local NED maths (WGS-84), pure and vectorised. Leaf: numpy + stdlib.

The world frame of a scenario is a local NED frame tangent to the ellipsoid at the scenario's
reference point. Each PX4 vehicle reports positions in its *own* local NED frame whose origin is
its EKF origin (``GPS_GLOBAL_ORIGIN``; at boot usually the home position). To move a vehicle's
local position into the world frame we go through ECEF:

    p_ecef  = ecef(origin_v) + R_v^T p_local          (R: ECEF -> NED rotation at a point)
    p_world = R_w (p_ecef - ecef(reference))

and velocities rotate by ``R_w R_v^T`` (no offset). For origins metres to kilometres apart this
rotation differs from the identity by the angle between the two verticals (about 1.6e-4 rad per
kilometre), so the result is essentially the offset of the vehicle's origin in the world frame
plus the vehicle's local position; we keep the full form because it costs nothing.

PX4 itself maps local <-> global with an azimuthal-equidistant projection around the origin, not
the tangent plane. The two agree to well under a millimetre within a kilometre of the origin (the
difference grows with the cube of the distance), which is far below GPS noise; docs/link.md has
the numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "WGS84_A_M",
    "WGS84_F",
    "GeoPoint",
    "LocalFrameAlignment",
    "ecef_to_geodetic",
    "ecef_to_ned_rotation",
    "geodetic_to_ecef",
    "geodetic_to_ned",
    "ned_to_geodetic",
]

WGS84_A_M = 6378137.0  # semi-major axis (m)
WGS84_F = 1.0 / 298.257223563  # flattening
_E2 = WGS84_F * (2.0 - WGS84_F)  # first eccentricity squared
_B_M = WGS84_A_M * (1.0 - WGS84_F)  # semi-minor axis (m)
_EP2 = (WGS84_A_M**2 - _B_M**2) / _B_M**2  # second eccentricity squared


@dataclass(frozen=True, slots=True)
class GeoPoint:
    """A geodetic point: latitude and longitude in degrees, altitude in metres (AMSL as PX4 reports;
    we treat it as height above the ellipsoid, which is exact for differences between nearby points
    up to the geoid slope)."""

    lat_deg: float
    lon_deg: float
    alt_m: float

    def __post_init__(self) -> None:
        for name in ("lat_deg", "lon_deg", "alt_m"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ValueError(f"GeoPoint.{name} must be a finite number, got {value!r}")
        if not -90.0 <= self.lat_deg <= 90.0:
            raise ValueError(f"GeoPoint.lat_deg must be in [-90, 90], got {self.lat_deg!r}")
        if not -180.0 <= self.lon_deg <= 180.0:
            raise ValueError(f"GeoPoint.lon_deg must be in [-180, 180], got {self.lon_deg!r}")

    @staticmethod
    def from_int(lat_e7: int, lon_e7: int, alt_mm: int) -> GeoPoint:
        """From MAVLink's integer encoding (degE7, degE7, mm)."""
        return GeoPoint(lat_e7 * 1e-7, lon_e7 * 1e-7, alt_mm * 1e-3)


def geodetic_to_ecef(lat_deg: np.ndarray | float, lon_deg: np.ndarray | float, alt_m: np.ndarray | float) -> np.ndarray:
    """ECEF coordinates (..., 3) in metres of geodetic points (broadcasting over inputs)."""
    lat = np.radians(np.asarray(lat_deg, dtype=float))
    lon = np.radians(np.asarray(lon_deg, dtype=float))
    h = np.asarray(alt_m, dtype=float)
    sin_lat = np.sin(lat)
    n = WGS84_A_M / np.sqrt(1.0 - _E2 * sin_lat**2)
    x = (n + h) * np.cos(lat) * np.cos(lon)
    y = (n + h) * np.cos(lat) * np.sin(lon)
    z = (n * (1.0 - _E2) + h) * sin_lat
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1)


def ecef_to_geodetic(ecef_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lat_deg, lon_deg, alt_m) of ECEF points (..., 3): Bowring's formula plus two Newton
    refinements of the latitude, which is exact to well below a millimetre at any altitude an
    aircraft reaches."""
    p = np.asarray(ecef_m, dtype=float)
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    lon = np.arctan2(y, x)
    rho = np.hypot(x, y)
    theta = np.arctan2(z * WGS84_A_M, rho * _B_M)
    lat = np.arctan2(z + _EP2 * _B_M * np.sin(theta) ** 3, rho - _E2 * WGS84_A_M * np.cos(theta) ** 3)
    for _ in range(2):
        sin_lat = np.sin(lat)
        n = WGS84_A_M / np.sqrt(1.0 - _E2 * sin_lat**2)
        lat = np.arctan2(z + _E2 * n * sin_lat, rho)
    sin_lat = np.sin(lat)
    cos_lat = np.cos(lat)
    n = WGS84_A_M / np.sqrt(1.0 - _E2 * sin_lat**2)
    # height: well conditioned form away from the poles, the z form near them
    with np.errstate(divide="ignore", invalid="ignore"):
        h_eq = rho / cos_lat - n
        h_pole = z / sin_lat - n * (1.0 - _E2)
    h = np.where(np.abs(cos_lat) > 1e-3, h_eq, h_pole)
    return np.degrees(lat), np.degrees(lon), h


def ecef_to_ned_rotation(lat_deg: float, lon_deg: float) -> np.ndarray:
    """The 3x3 rotation taking ECEF vectors into the NED frame tangent at (lat, lon)."""
    lat = math.radians(lat_deg)
    lon = math.radians(lon_deg)
    sl, cl = math.sin(lat), math.cos(lat)
    so, co = math.sin(lon), math.cos(lon)
    return np.array(
        [
            [-sl * co, -sl * so, cl],
            [-so, co, 0.0],
            [-cl * co, -cl * so, -sl],
        ]
    )


def geodetic_to_ned(lat_deg: np.ndarray | float, lon_deg: np.ndarray | float, alt_m: np.ndarray | float,
                    ref: GeoPoint) -> np.ndarray:
    """NED coordinates (..., 3) in metres of geodetic points, in the tangent frame at ``ref``."""
    ecef = geodetic_to_ecef(lat_deg, lon_deg, alt_m)
    ref_ecef = geodetic_to_ecef(ref.lat_deg, ref.lon_deg, ref.alt_m)
    rot = ecef_to_ned_rotation(ref.lat_deg, ref.lon_deg)
    return (ecef - ref_ecef) @ rot.T


def ned_to_geodetic(pos_ned: np.ndarray, ref: GeoPoint) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lat_deg, lon_deg, alt_m) of NED points (..., 3) given in the tangent frame at ``ref``."""
    rot = ecef_to_ned_rotation(ref.lat_deg, ref.lon_deg)
    ecef = np.asarray(pos_ned, dtype=float) @ rot + geodetic_to_ecef(ref.lat_deg, ref.lon_deg, ref.alt_m)
    return ecef_to_geodetic(ecef)


@dataclass(frozen=True, slots=True, eq=False)
class LocalFrameAlignment:
    """The rigid map from one vehicle's local NED frame (origin ``origin``) into the world NED
    frame (origin ``reference``): ``world = rotation @ local + offset_ned``."""

    origin: GeoPoint
    reference: GeoPoint
    rotation: np.ndarray  # (3,3)
    offset_ned: np.ndarray  # (3,) m: the vehicle's origin in world NED

    @staticmethod
    def between(origin: GeoPoint, reference: GeoPoint) -> LocalFrameAlignment:
        r_world = ecef_to_ned_rotation(reference.lat_deg, reference.lon_deg)
        r_vehicle = ecef_to_ned_rotation(origin.lat_deg, origin.lon_deg)
        rotation = r_world @ r_vehicle.T
        offset = geodetic_to_ned(origin.lat_deg, origin.lon_deg, origin.alt_m, reference)
        rotation.setflags(write=False)
        offset = np.array(offset, dtype=float)
        offset.setflags(write=False)
        return LocalFrameAlignment(origin, reference, rotation, offset)

    @staticmethod
    def identity(reference: GeoPoint) -> LocalFrameAlignment:
        rotation = np.eye(3)
        offset = np.zeros(3)
        rotation.setflags(write=False)
        offset.setflags(write=False)
        return LocalFrameAlignment(reference, reference, rotation, offset)

    def pos_to_world(self, pos_local_ned: np.ndarray) -> np.ndarray:
        return np.asarray(pos_local_ned, dtype=float) @ self.rotation.T + self.offset_ned

    def vel_to_world(self, vel_local_ned: np.ndarray) -> np.ndarray:
        return np.asarray(vel_local_ned, dtype=float) @ self.rotation.T

    def pos_to_local(self, pos_world_ned: np.ndarray) -> np.ndarray:
        return (np.asarray(pos_world_ned, dtype=float) - self.offset_ned) @ self.rotation

    def yaw_to_local_rad(self, yaw_world_rad: float) -> float:
        """A heading in the world frame expressed in the vehicle's frame (the small rotation of
        north between the two tangent planes, about the local down axis)."""
        north_local = self.rotation[0]  # world north expressed in local axes (row of R)
        delta = math.atan2(north_local[1], north_local[0])
        return yaw_world_rad + delta
