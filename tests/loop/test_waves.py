"""Land and RTL by waves over our vehicles: group by group, each wave's LAND proven per vehicle
(ACK, then AUTO_LAND in its HEARTBEAT), the next wave only once the one before is on the ground;
the swarm gives up one group at a time; an abort sends no further wave. Point-mass vehicles in
this process, sped up 5x; every assertion on the link's (simulated) clock."""

from __future__ import annotations

import asyncio
import math

import pytest
from loop_helpers import ENV, MILLING, TUNING, gcs_config

from gcs.loop import Gcs
from gcs.loop.batch import plans_equal
from gcs.loop.waves import Spacing, SpacingKind, WaveState, plan_groups
from gcs.link.mission import MissionItem
from gcs.targets import Groups
from px4_contract.mavlink_enums import MavCmd, MavFrame
from vehicles.fleet import Fleet as VehicleFleet
from vehicles.fleet import FleetConfig

pytestmark = pytest.mark.slow
K = 5.0
GROUPS = Groups.from_table({"a": [1, 2], "b": [3, 4]})


async def _flying_swarm(gcs: Gcs) -> None:
    await gcs.wait_for_vehicles(4, timeout_s=30.0)
    arm = await gcs.arm_all()
    assert arm.ok and {r.outcome for r in arm.rows} == {"confirmed"} and {r.proof for r in arm.rows} == {"armed"}
    assert math.isfinite(arm.ack_skew_s) and math.isfinite(arm.proof_skew_s)
    for step in (lambda: gcs.takeoff_all(3.0), gcs.start_swarm):
        result = await step()
        assert result.ok, result.describe()


async def test_two_groups_land_in_two_waves_with_proof(port_offset: int) -> None:
    cfg = FleetConfig(count=4, model="point", speed_factor=K, port_offset=port_offset, bind_host="127.0.0.1")
    async with VehicleFleet(cfg) as vf:
        await vf.wait_ready(timeout_s=60.0)
        async with Gcs.open(gcs_config(port_offset, K), params=MILLING, environment=ENV, tuning=TUNING) as gcs:
            await _flying_swarm(gcs)
            members_at: list[tuple[float, frozenset[int]]] = []
            gcs.loop.tick_listeners.append(lambda snap, _out: members_at.append(
                (snap.t_s, frozenset(int(s) for s, m in zip(snap.fleet.sysid, snap.members, strict=True) if m))))
            result = await gcs.land_waves(plan_groups(GROUPS))
            assert result.ok, result.describe()
            progress = gcs.waves
            assert progress is not None and progress.finished and progress.ok
            a, b = progress.waves
            assert (a.name, a.sysids, b.name, b.sysids) == ("a", (1, 2), "b", (3, 4))
            assert all(w.state == WaveState.DONE for w in progress.waves)
            for row in result.rows:  # LAND's ACK, AUTO_LAND seen, then on the ground
                assert row.proof == "mode AUTO_LAND, then on the ground, disarmed", row
                assert row.sent_s <= row.ack_s <= row.proof_s
            assert b.started_s >= a.ended_s  # the second wave went only once the first was down
            # the swarm gave up one group at a time: b flew on in the swarm while a landed
            during_a = [m for t, m in members_at if a.started_s + 0.5 < t < a.ended_s]
            assert during_a and all(m == {3, 4} for m in during_a), during_a[:3]
            for s in (1, 2, 3, 4):
                c = vf.vehicle(s).commander
                assert c.landed and not c.armed
            async with asyncio.timeout(10.0):  # the next snapshot carries the final progress
                async for snap in gcs.snapshots():
                    if snap.waves is progress:
                        break


async def test_abort_sends_no_further_wave_and_batch_upload_reads_back(port_offset: int) -> None:
    cfg = FleetConfig(count=4, model="point", speed_factor=K, port_offset=port_offset, bind_host="127.0.0.1")
    async with VehicleFleet(cfg) as vf:
        await vf.wait_ready(timeout_s=60.0)
        async with Gcs.open(gcs_config(port_offset, K), params=MILLING, environment=ENV, tuning=TUNING) as gcs:
            await gcs.wait_for_vehicles(4, timeout_s=30.0)
            # batch: one parameter and one mission to all four, each read back
            params = await gcs.set_params_all({"MPC_XY_CRUISE": 4.0, "RTL_RETURN_ALT": 12.0}, [1, 2, 3, 4])
            assert params.ok and {r.outcome for r in params.rows} == {"verified"}, params.describe()
            assert all(vf.vehicle(s).commander.params["MPC_XY_CRUISE"] == 4.0 for s in (1, 2, 3, 4))
            item = MissionItem(MavCmd.NAV_WAYPOINT, MavFrame.GLOBAL_RELATIVE_ALT_INT, x=473977420, y=85455940, z=5.0)
            plan = await gcs.upload_all("mission", [item, item], [1, 2, 3, 4])
            assert plan.ok and all("read back equal" in r.detail for r in plan.rows), plan.describe()
            assert plans_equal([item], [item, item]) == "read back 2 items, sent 1"
            await _flying_swarm(gcs)
            task = asyncio.ensure_future(gcs.rtl_waves(plan_groups(GROUPS), Spacing(SpacingKind.TIME, 30.0)))
            await gcs.link.wait_for_state(1, lambda r: r.flight_mode is not None and r.flight_mode.name == "AUTO_RTL",
                                          10.0)
            aborted = await gcs.abort_waves()
            assert aborted.sysids == [3, 4]
            result = await asyncio.wait_for(task, 30.0)
            progress = gcs.waves
            assert progress is not None and progress.aborted and progress.finished
            assert [w.state for w in progress.waves] == [WaveState.DONE, WaveState.ABORTED]
            rows = {r.sysid: r for r in result.rows}
            assert rows[1].ok and rows[2].ok and rows[3].outcome == "aborted" and not rows[4].ok
            # the aborted wave was never commanded: still in the swarm, in OFFBOARD
            assert vf.vehicle(3).commander.mode.name == "OFFBOARD" and vf.vehicle(4).commander.mode.name == "OFFBOARD"
            assert vf.vehicle(1).commander.mode.name == "AUTO_RTL"
            await gcs.land_all()
