"""What a vehicle's MAVLink surface and its telemetry read of the simulation in this process.

``World`` holds the simulated clock, the physical state arrays of the hosted vehicles (one row
per slot), their batteries and drop counters, and the local-NED <-> geodetic helpers. The
``Fleet`` owns one and advances it; ``surface`` and ``telemetry`` only read it. It sits below all
three, so the surface and its telemetry never need the ``Fleet`` (which builds them):

    fleet ──▶ surface ──▶ telemetry ──▶ world ◀── fleet
"""

from __future__ import annotations

import math

import numpy as np

from vehicles.backend import VehicleArrays
from vehicles.battery import Battery
from vehicles.geo import EARTH_RADIUS_M
from vehicles.link import DropCounters


class World:
    def __init__(self, state: VehicleArrays, battery: Battery, counters: list[DropCounters]) -> None:
        self.state = state            # positions in each vehicle's own local NED (its boot point)
        self.battery = battery
        self.counters = counters      # per slot
        self.sim_t = 0.0              # simulated seconds since start

    def boot_ms(self) -> int:
        return int(self.sim_t * 1000) & 0xFFFFFFFF

    def ned_to_geodetic(self, slot: int, pos_ned) -> tuple[float, float, float]:
        s = self.state
        lat0 = s.origin_lat_deg[slot]
        lat = lat0 + math.degrees(pos_ned[0] / EARTH_RADIUS_M)
        lon = s.origin_lon_deg[slot] + math.degrees(pos_ned[1] / (EARTH_RADIUS_M * math.cos(math.radians(lat0))))
        return lat, lon, s.origin_alt_m[slot] - pos_ned[2]

    def geodetic_to_ned(self, slot: int, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> np.ndarray:
        """A geodetic point in this vehicle's local NED (NaN in, NaN out per component)."""
        s = self.state
        lat0 = s.origin_lat_deg[slot]
        north = math.radians(lat_deg - lat0) * EARTH_RADIUS_M
        east = math.radians(lon_deg - s.origin_lon_deg[slot]) * EARTH_RADIUS_M * math.cos(math.radians(lat0))
        return np.array([north, east, s.origin_alt_m[slot] - alt_amsl_m])
