"""The whole loop against two in-process vehicles: arm, take off, swarm, land."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.frames import GeoPoint
from gcs.link import LinkConfig
from gcs.loop import Gcs, GcsConfig
from gcs.types import CouzinParams, Environment, Tuning
from px4_contract import DEFAULT_HOME
from vehicles.fleet import Fleet as VehicleFleet
from vehicles.fleet import FleetConfig

K = 3.0
REF = GeoPoint(DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg, DEFAULT_HOME.alt_amsl_m)


@pytest.mark.parametrize(("model", "speed_factor"), [("point", K), ("f450", 1.0)])
async def test_two_vehicles_fly_the_loop(model: str, speed_factor: float, port_offset: int) -> None:
    """Point-mass sped up, and the JSBSim F450 at real time on their own clocks (it is the model
    the issue names; sped up, F450s fly in lockstep: tests/loop/test_lockstep.py, sitl backend)."""
    offset = port_offset
    vcfg = FleetConfig(count=2, model=model, speed_factor=speed_factor, port_offset=offset, bind_host="127.0.0.1")
    gcfg = GcsConfig(link=LinkConfig(host="127.0.0.1", port_offset=offset), reference=REF, speed_factor=speed_factor)
    env = Environment(ground=True, ceiling_d_m=-40.0, min_separation_m=1.0)
    async with VehicleFleet(vcfg) as vehicles, Gcs.open(gcfg, params=CouzinParams(), environment=env,
                                                        tuning=Tuning(0.0, 1.0, 0.5)) as gcs:
        await vehicles.wait_ready(timeout_s=60.0)
        assert await gcs.wait_for_vehicles(2, timeout_s=10.0) == [1, 2]
        for s in (1, 2):
            assert await gcs.link.wait_for_state(s, lambda r: np.isfinite(r.pos_local_ned).all(), 5.0)
        fleet = gcs.fleet()
        # 5 m grid spacing: the two origins are 5 m apart in the world frame
        assert abs(np.linalg.norm(fleet.pos_ned[0, :2] - fleet.pos_ned[1, :2]) - 5.0) < 0.1
        r = await gcs.arm_all()
        assert r.ok, r.describe()
        r = await gcs.takeoff_all(5.0, separation_m=1.0)
        assert r.ok, r.describe()
        r = await gcs.start_swarm()
        assert r.ok, r.describe()
        await gcs.clock.sleep(5.0)
        snap = gcs.snapshot()
        assert snap is not None and snap.members.all() and snap.fleet.in_offboard.all()
        assert np.linalg.norm(snap.fleet.vel_ned, axis=1).min() > 1.0  # flying at the swarm's speed
        r = await gcs.land_all(wait=True, timeout_s=60.0)
        assert r.ok, r.describe()
