"""One vehicle leaves the swarm and rejoins it, against our point-mass vehicles over loopback UDP.

"Leave" (``Gcs.leave_swarm``) is an exclusion in the loop plus PX4 Hold: from the next tick the
vehicle is no agent of the swarm (not a member, no Couzin setpoint, no stream), a fleet-wide start
leaves it out, and ``rejoin_swarm`` puts it back in OFFBOARD and in the swarm.
"""

from __future__ import annotations

import asyncio

import numpy as np
import pytest
from loop_helpers import ENV, MILLING, TUNING, gcs_config

from gcs.loop import Gcs, LoopSnapshot
from px4_contract import FlightMode
from vehicles.fleet import Fleet as VehicleFleet
from vehicles.fleet import FleetConfig

pytestmark = pytest.mark.slow



async def _next_snapshots(gcs: Gcs, count: int) -> list[LoopSnapshot]:
    """The next ``count`` snapshots the loop publishes (bounded: the caller wraps it in a timeout)."""
    out: list[LoopSnapshot] = []
    async for snap in gcs.snapshots():
        out.append(snap)
        if len(out) == count:
            break
    return out


def _member(snap: LoopSnapshot, sysid: int) -> bool:
    return bool(snap.members[snap.fleet.slot_of(sysid)])


async def test_a_vehicle_leaves_the_swarm_and_rejoins(port_offset: int) -> None:
    k = 4.0
    cfg = FleetConfig(count=3, model="point", speed_factor=k, port_offset=port_offset, bind_host="127.0.0.1")
    async with VehicleFleet(cfg) as vehicles:
        await vehicles.wait_ready(timeout_s=15.0)
        async with Gcs.open(gcs_config(port_offset, k), params=MILLING, environment=ENV, tuning=TUNING) as gcs:
            await gcs.wait_for_vehicles(3, timeout_s=15.0)
            for step in (gcs.arm_all, lambda: gcs.takeoff_all(5.0), gcs.start_swarm):
                r = await step()
                assert r.ok, r.describe()
            async with asyncio.timeout(20.0):
                snap = (await _next_snapshots(gcs, 1))[0]
                while not all(_member(snap, v) for v in (1, 2, 3)):
                    snap = (await _next_snapshots(gcs, 1))[0]

            # who the loop computed swarm setpoints for, tick by tick, and the loop's events
            got: list[set[int]] = []
            events: list[tuple[int, str]] = []

            def listen(snap: LoopSnapshot, out: object) -> None:
                got.append({int(s) for s in snap.fleet.sysid[snap.members]})
                events.extend((int(e.sysid), str(e.kind)) for e in snap.events
                              if str(e.kind) in ("excluded", "included", "left_swarm", "joined_swarm"))
            gcs.loop.tick_listeners.append(listen)

            r = await gcs.leave_swarm([2])
            assert r.ok and [row.sysid for row in r.rows] == [2], r.describe()
            assert gcs.excluded == frozenset({2})
            assert await gcs.link.wait_for_state(2, lambda rec: rec.flight_mode == FlightMode.AUTO_LOITER, 5.0)
            async with asyncio.timeout(20.0):
                snaps = await _next_snapshots(gcs, 5)
            for snap in snaps:
                assert not _member(snap, 2) and _member(snap, 1) and _member(snap, 3)
                assert snap.excluded == (2,) and 2 not in snap.left
                slot = snap.fleet.slot_of(2)
                assert not snap.fleet.streaming[slot]  # no setpoints at all for it
                assert np.all(snap.vel_sp_ned[slot] == 0.0)
            got.clear()
            sp_before = vehicles.vehicle(2).commander.setpoint
            async with asyncio.timeout(20.0):
                await _next_snapshots(gcs, 5)
            assert got and all(2 not in members and {1, 3} <= members for members in got)
            assert vehicles.vehicle(2).commander.setpoint is sp_before  # the vehicle heard none

            # a fleet-wide start does not bring it back
            r = await gcs.start_swarm()
            assert sorted(row.sysid for row in r.rows) == [1, 3], r.describe()
            assert gcs.excluded == frozenset({2})

            r = await gcs.rejoin_swarm([2])
            assert r.ok and r.action == "rejoin", r.describe()
            assert gcs.excluded == frozenset()
            async with asyncio.timeout(20.0):
                snap = (await _next_snapshots(gcs, 2))[-1]
            assert _member(snap, 2) and snap.excluded == ()
            slot = snap.fleet.slot_of(2)
            assert snap.fleet.in_offboard[slot] and snap.fleet.streaming[slot]
            assert np.linalg.norm(snap.vel_sp_ned[slot]) > 0.5  # a swarm velocity again, not a hold
            assert events[:2] == [(2, "excluded"), (2, "left_swarm")], events
            assert (2, "included") in events and events[-1] == (2, "joined_swarm"), events
            r = await gcs.land_all()
            assert r.ok, r.describe()
