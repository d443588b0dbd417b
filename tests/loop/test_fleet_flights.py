"""Integration: the GCS loop against our simulated vehicles over loopback UDP.

Point-mass vehicles throughout (the JSBSim F450 costs ~10x the CPU per vehicle: on their own
clocks 16 of them and the GCS do not hold 4x on a loaded 2-core box; lockstep, tests/loop/
test_lockstep.py, is what runs F450s fast), sped up with one speed factor shared by the vehicles
and the GCS clock. Every wait is bounded and on a condition. Only the milling flight
binds PX4's own ports (offset 0); the others use offsets of their own.
"""

from __future__ import annotations

import asyncio
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from loop_helpers import ENV, MILLING, REF, TUNING, Worker, gcs_config

from gcs.frames import GeoPoint, LocalFrameAlignment, geodetic_to_ned
from gcs.chaos.wire import SeededLossEndpointFactory
from gcs.link import CommandOutcome, EventKind
from gcs.loop import Gcs, PreflightPolicy
from gcs.loop.lockstep import LockstepClock
from px4_contract import FlightMode, OffboardLossAction
from vehicles.fleet import Fleet as VehicleFleet
from vehicles.fleet import FleetConfig, grid_origins

pytestmark = pytest.mark.slow


def _events(gcs: Gcs, kind: EventKind) -> list:
    return [e for e in gcs.events()[0] if e.kind == kind]


async def _bring_up(gcs: Gcs, n: int, alt_m: float = 8.0) -> list[int]:
    sysids = await gcs.wait_for_vehicles(n, timeout_s=20.0)
    for step in (gcs.arm_all, lambda: gcs.takeoff_all(alt_m, separation_m=1.0), gcs.start_swarm):
        result = await step()
        assert result.ok, result.describe()
    return sysids


def test_sixteen_vehicles_mill_for_sixty_seconds(tmp_path: Path, port_offset: int) -> None:
    """The issue's flight: 16 vehicles, 60 s of milling, all stay in OFFBOARD, no separation
    breach, then land and disarm. Runs the full-stack backend itself (PX4's SITL port table,
    shifted to this test's port block: other people fly on PX4's own ports on this box)."""
    from scenarios.sitl import SitlOptions, run_sitl
    from scenarios.config import load_scenario

    scenario = load_scenario(Path(__file__).resolve().parents[2] / "scenarios" / "milling.toml",
                             {"vehicles.model": "point", "run.duration_s": 60.0})
    # lockstep (the backend's default): 4x is a cap, a busy box only slows the flight down
    result = run_sitl(scenario, tmp_path, speed_factor=4.0,
                      options=SitlOptions(port_offset=port_offset))
    m = result.metrics
    assert m["vehicles_lost"] == 0 and m["offboard_dropouts"] == 0, m
    assert m["min_separation_m"] >= scenario.environment.min_separation_m, m
    assert m["m_group_mean"] > 0.5, m  # milling (kinematic reference from a compact spawn: ~0.7)
    assert m["landed_all"] and m["disarmed_all"], m
    assert 18.0 <= m["setpoint_rate_hz"] <= 25.0, m
    tlogs = sorted((tmp_path / "tlogs").glob("*.tlog"))
    assert len(tlogs) == 16
    # a standard tlog: pymavlink reads it back (mavutil only here, in a test)
    from pymavlink import mavutil
    log = mavutil.mavlink_connection(str(tlogs[0]))
    kinds = set()
    while (msg := log.recv_match()) is not None:
        kinds.add(msg.get_type())
    assert {"HEARTBEAT", "SET_POSITION_TARGET_LOCAL_NED", "COMMAND_ACK", "LOCAL_POSITION_NED"} <= kinds
    with open(tmp_path / "ticks.jsonl", encoding="utf-8") as fh:
        assert sum(1 for _ in fh) > 500


async def test_twenty_percent_packet_loss_keeps_everyone_in_offboard(port_offset: int) -> None:
    offset, k, n = port_offset, 4.0, 8
    # the fault is in flight: bring-up (arm, take off, OFFBOARD) on a clean link, then 20 % loss
    # each way while the swarm flies, then a clean link again for the landing. (Bring-up under
    # loss is a different claim: one vehicle in 8 timed out its take-off ACK after 6 tries once.)
    # (seeded per vehicle and direction: the same datagrams lost in every run, however they interleave)
    lossy = SeededLossEndpointFactory(loss_rx=0.0, loss_tx=0.0, seed=7)
    # on the GCS's lockstep clock (k its ceiling): a stalled box slows the flight instead of
    # starving the vehicles' heartbeats and setpoints in simulated time
    async with LockstepClock(k) as clock:
        worker = Worker(n, list(range(n)), offset=offset, speed_factor=k, lockstep=clock.address)
        try:
            await worker.start()
            async with Gcs.open(gcs_config(offset, k, command_attempts=6), params=MILLING, environment=ENV, tuning=TUNING,
                                endpoint_factory=lossy, clock=clock) as gcs:
                sysids = await _bring_up(gcs, n)
                lossy.loss_rx = lossy.loss_tx = 0.2
                share: list[float] = []
                gcs.loop.tick_listeners.append(lambda snap, out: share.append(float(snap.members.mean())))
                await gcs.clock.sleep(20.0)
                snap = gcs.snapshot()
                assert snap is not None
                assert not _events(gcs, EventKind.OFFBOARD_LOST), gcs.events()[0]
                assert snap.fleet.in_offboard.all(), snap.fleet.custom_mode
                # a vehicle whose heartbeats were all dropped for 1.5 s leaves the swarm until the next
                # one: allowed, but rare (p = 0.2^6 per heartbeat at 4 Hz)
                assert np.mean(share) > 0.9, (np.mean(share), _events(gcs, EventKind.LOST))
                loss = float(np.mean(snap.fleet.packet_loss))
                assert 0.1 < loss < 0.3, loss  # measured from sequence gaps
                assert lossy.dropped_rx > 100 and lossy.dropped_tx > 100
                lossy.loss_rx = lossy.loss_tx = 0.0
                result = await gcs.land_all(sysids, wait=True, timeout_s=120.0)
                assert result.ok, result.describe()
                assert len(clock.members) == 1  # the worker steps on the clock
        finally:
            await worker.stop()


async def test_killed_vehicle_is_reported_lost_and_seen_again_after_restart(port_offset: int) -> None:
    offset, k, n = port_offset, 4.0, 6
    # in lockstep: the killed process stops answering the clock's grants and is dropped from its
    # barrier after the clock's wall-time wait; the restarted one joins it again
    async with LockstepClock(k) as clock:
        group = Worker(n, list(range(n - 1)), offset=offset, speed_factor=k, lockstep=clock.address)
        victim = Worker(n, [n - 1], offset=offset, speed_factor=k, lockstep=clock.address)
        try:
            await asyncio.gather(group.start(), victim.start())
            async with Gcs.open(gcs_config(offset, k), params=MILLING, environment=ENV, tuning=TUNING, clock=clock) as gcs:
                sysids = await _bring_up(gcs, n)
                await gcs.clock.sleep(3.0)
                since = gcs.link.events_total
                victim.kill()
                t_kill = gcs.clock.now()
                lost = await gcs.link.wait_for_event(lambda e: e.kind == EventKind.LOST and e.sysid == n, 5.0,
                                                     since=since)
                assert lost.t_s - t_kill <= 2.0
                await gcs.clock.sleep(2.0)
                snap = gcs.snapshot()
                assert snap is not None and n in snap.left
                others = snap.fleet.sysid != n
                assert snap.members[others].all() and snap.fleet.in_offboard[others].all()
                await victim.stop()
                since = gcs.link.events_total
                await victim.start()
                await gcs.link.wait_for_event(lambda e: e.kind == EventKind.REGAINED and e.sysid == n, 10.0, since=since)
                assert gcs.fleet().link_ok.all()
                result = await gcs.land_all([s for s in sysids if s != n], wait=True, timeout_s=60.0)
                assert result.ok, result.describe()
                assert len(clock.members) == 2  # both workers, the restarted one too, step on the clock
        finally:
            await asyncio.gather(group.stop(), victim.stop())


async def test_stopping_the_gcs_makes_vehicles_fail_safe_within_com_of_loss_t(port_offset: int) -> None:
    offset, k = port_offset, 4.0
    cfg = FleetConfig(count=2, model="point", speed_factor=k, port_offset=offset, bind_host="127.0.0.1")
    async with VehicleFleet(cfg) as vehicles:
        await vehicles.wait_ready(timeout_s=60.0)
        # the pre-flight check sets the failsafe parameters the policy requires before take-off:
        # ask it for LAND on offboard loss (its default is hold)
        policy = PreflightPolicy(values={**PreflightPolicy().values, "COM_OBL_RC_ACT": float(OffboardLossAction.LAND),
                                         "COM_OF_LOSS_T": 1.0})
        config = dataclasses.replace(gcs_config(offset, k), preflight=policy)
        async with Gcs.open(config, params=MILLING, environment=ENV, tuning=TUNING) as gcs:
            await gcs.wait_for_vehicles(2, timeout_s=10.0)
            await _bring_up(gcs, 2)
            for s in (1, 2):
                assert vehicles.vehicle(s).params["COM_OBL_RC_ACT"] == int(OffboardLossAction.LAND)
            await gcs.clock.sleep(2.0)
            assert all(vehicles.vehicle(s).commander.mode == FlightMode.OFFBOARD for s in (1, 2))
        t_stop = vehicles.sim_t
        async with asyncio.timeout(10.0):
            while any(vehicles.vehicle(s).commander.mode == FlightMode.OFFBOARD for s in (1, 2)):
                await asyncio.sleep(0.01)
        elapsed = vehicles.sim_t - t_stop
        assert elapsed <= 1.0 + 0.3  # COM_OF_LOSS_T plus one GCS period and one vehicle step
        for s in (1, 2):
            c = vehicles.vehicle(s).commander
            assert c.mode == FlightMode.AUTO_LAND and any("offboard loss" in e for e in c.events)


async def test_alignment_of_vehicles_spawned_metres_apart(port_offset: int) -> None:
    offset, k = port_offset, 4.0
    cfg = FleetConfig(count=4, model="point", speed_factor=k, port_offset=offset, bind_host="127.0.0.1",
                      spacing_m=7.0)
    async with VehicleFleet(cfg) as vehicles:
        await vehicles.wait_ready(timeout_s=60.0)
        async with Gcs.open(gcs_config(offset, k), params=MILLING, environment=ENV, tuning=TUNING) as gcs:
            await gcs.wait_for_vehicles(4, timeout_s=10.0)
            for s in range(1, 5):
                assert await gcs.link.wait_for_state(s, lambda r: np.isfinite(r.pos_local_ned).all(), 5.0)
            fleet = gcs.fleet()
            expected = np.array([geodetic_to_ned(lat, lon, alt, REF) for lat, lon, alt in grid_origins(4, cfg.home, 7.0)])
            # every vehicle reports ~(0,0,0) in its own frame, yet they sit on a 7 m grid in ours
            assert np.allclose(fleet.pos_local_ned[:, :2], 0.0, atol=0.05)
            assert np.allclose(fleet.pos_ned[:, :2], expected[:, :2], atol=0.05)
            d = np.linalg.norm(fleet.pos_ned[:, None, :2] - fleet.pos_ned[None, :, :2], axis=2)
            assert np.isclose(np.sort(d[0])[1], 7.0, atol=0.05)
            # the same origins seen from a reference 100 m further north sit 100 m further south
            rec = gcs.link.record(1)
            assert rec is not None and rec.origin is not None
            lat_n = REF.lat_deg + math.degrees(100.0 / 6378137.0)
            shifted = LocalFrameAlignment.between(rec.origin, GeoPoint(lat_n, REF.lon_deg, REF.alt_m))
            assert abs(shifted.pos_to_world(rec.pos_local_ned)[0] - (fleet.pos_ned[0, 0] - 100.0)) < 0.5
            # flying: after take-off the grid keeps its spacing in the world frame
            r = await gcs.arm_all()
            assert r.ok, r.describe()
            r = await gcs.takeoff_all(5.0, separation_m=1.0)
            assert r.ok, r.describe()  # (confirmed within 1 m of each height: still climbing)
            heights = {1: 5.0, 2: 6.0, 3: 7.0, 4: 8.0}
            for s, h in heights.items():  # levelled off at its own height (simulated seconds)
                assert await gcs.link.wait_for_state(
                    s, lambda r, h=h: r.alignment is not None and abs(r.alignment.pos_to_world(r.pos_local_ned)[2] + h) < 0.25
                    and abs(r.vel_local_ned[2]) < 0.2, 20.0), (s, gcs.link.record(s).pos_local_ned)
            fleet = gcs.fleet()
            assert np.allclose(fleet.pos_ned[:, :2], expected[:, :2], atol=0.5)
            assert np.allclose(-fleet.pos_ned[:, 2], list(heights.values()), atol=0.3)
            assert np.allclose(np.diff(-fleet.pos_ned[:, 2]), 1.0, atol=0.3)  # the take-off separation: 1 m
            r = await gcs.land_all(wait=True, timeout_s=60.0)
            assert r.ok, r.describe()


async def test_duplicate_sysid_is_shown_and_never_commanded(port_offset: int) -> None:
    offset, k = port_offset, 4.0
    a = FleetConfig(count=1, model="point", speed_factor=k, port_offset=offset, bind_host="127.0.0.1")
    b = FleetConfig(count=1, model="point", speed_factor=k, port_offset=offset + 1, bind_host="127.0.0.1")
    async with VehicleFleet(a) as va, VehicleFleet(b) as vb:
        await asyncio.gather(va.wait_ready(timeout_s=60.0), vb.wait_ready(timeout_s=60.0))
        async with Gcs.open(gcs_config(offset, k), params=MILLING, environment=ENV, tuning=TUNING) as gcs:
            await gcs.link.wait_for_vehicles(sysids=[1], timeout_s=10.0)
            assert await gcs.link.wait_for_state(1, lambda r: r.duplicate, 5.0)
            fleet = gcs.fleet()
            assert fleet.duplicate.tolist() == [True] and not fleet.healthy.any()
            assert [e for e in gcs.events()[0] if e.kind == EventKind.DUPLICATE]
            result = await gcs.link.arm(1)
            assert result.outcome == CommandOutcome.NOT_SENT
            assert (await gcs.arm_all()).rows == ()  # the group verbs leave duplicates out
            swarm = await gcs.start_swarm([1])
            assert not swarm.ok
            assert not va.vehicle(1).commander.armed and not vb.vehicle(1).commander.armed
            assert va.vehicle(1).commander.setpoint is None and vb.vehicle(1).commander.setpoint is None
