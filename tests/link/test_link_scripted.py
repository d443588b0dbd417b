"""gcs.link against scripted autopilots over loopback (ephemeral ports, no PX4 ports)."""

from __future__ import annotations

import asyncio
import math
import statistics

import numpy as np
import pytest

from gcs.clock import RealClock
from gcs.frames import GeoPoint, ned_to_geodetic
from gcs.link import (
    CommandOutcome,
    EventKind,
    Link,
    LinkConfig,
    MavResult,
)
from gcs.chaos.scripted_peer import Script, ScriptedPeer
from gcs.chaos.wire import SeededLossEndpointFactory
from gcs.link.enums import MavCmd
from px4_contract import FlightMode

REF = GeoPoint(47.397742, 8.545594, 488.0)
FAST = 4.0  # clock speed factor: every timeout and timer runs 4x faster than wall time


def at(n: float, e: float) -> GeoPoint:
    lat, lon, alt = ned_to_geodetic(np.array([n, e, 0.0]), REF)
    return GeoPoint(float(lat), float(lon), float(alt))


def config(**kw: object) -> LinkConfig:
    base: dict[str, object] = {"host": "127.0.0.1", "api_ports": (0,), "gcs_port": None}
    base.update(kw)
    return LinkConfig(**base)  # type: ignore[arg-type]


async def peer(link: Link, sysid: int, origin: GeoPoint = REF, **kw: object) -> ScriptedPeer:
    p = ScriptedPeer(sysid, link.ports[0], origin=origin, **kw)  # type: ignore[arg-type]
    await p.start()
    return p


async def test_discovery_alignment_and_fleet_rows() -> None:
    async with Link(config(), clock=RealClock(FAST), reference=REF) as link:
        a = await peer(link, 1, at(0.0, 10.0))
        b = await peer(link, 2, at(5.0, 0.0))
        a.pos_ned = (1.0, 2.0, -3.0)
        b.pos_ned = (0.0, 0.0, -3.0)
        try:
            await link.wait_for_vehicles(sysids=[1, 2], aligned=True, timeout_s=8.0)
            assert await link.wait_for_state(1, lambda r: r.pos_local_ned[2] == -3.0, timeout_s=4.0)
            assert await link.wait_for_state(2, lambda r: r.pos_local_ned[2] == -3.0, timeout_s=4.0)
            fleet = link.fleet()
            assert fleet.sysid.tolist() == [1, 2]
            assert fleet.link_ok.all() and fleet.aligned.all() and not fleet.duplicate.any()
            # vehicle 1's origin is 10 m east of the reference: local (1,2,-3) is world (1,12,-3)
            # (atol: MAVLink carries the origin in 1e-7 degrees, about 1.1 cm)
            assert np.allclose(fleet.pos_ned[0], [1.0, 12.0, -3.0], atol=0.02)
            assert np.allclose(fleet.pos_ned[1], [5.0, 0.0, -3.0], atol=0.02)
            assert fleet.mode_name(0) == "POSCTL" and not fleet.armed.any()
            kinds = {e.kind for e in link.events()[0]}
            assert {EventKind.DISCOVERED, EventKind.ALIGNED} <= kinds
            assert a.gcs_heartbeats >= 1 or await _wait_for(lambda: a.gcs_heartbeats >= 1)
        finally:
            a.close()
            b.close()


async def _wait_for(pred, timeout_s: float = 3.0) -> bool:  # type: ignore[no-untyped-def]
    """Bounded poll of a scripted peer's counters (the peer has no events of its own)."""
    async with asyncio.timeout(timeout_s):
        while not pred():
            await asyncio.sleep(0.01)
    return True


@pytest.mark.parametrize(("drop", "outcome", "attempts"), [(0, CommandOutcome.ACCEPTED, 1),
                                                          (2, CommandOutcome.ACCEPTED, 3),
                                                          (3, CommandOutcome.TIMEOUT, 3)])
async def test_command_retries_are_bounded(drop: int, outcome: CommandOutcome, attempts: int) -> None:
    async with Link(config(command_timeout_s=0.5, command_attempts=3), clock=RealClock(FAST), reference=REF) as link:
        p = await peer(link, 7, script=Script(drop_first={int(MavCmd.COMPONENT_ARM_DISARM): drop}))
        try:
            await link.wait_for_vehicles(sysids=[7], timeout_s=5.0)
            result = await link.arm(7)
            assert result.outcome == outcome and result.attempts == attempts
            arm_sends = [c for c in p.commands if c[0] == MavCmd.COMPONENT_ARM_DISARM]
            assert [c[1] for c in arm_sends] == list(range(attempts))  # confirmation counts up
            if outcome == CommandOutcome.TIMEOUT:
                assert result.elapsed_s >= 3 * 0.5 - 1e-6
        finally:
            p.close()


async def test_rejection_and_in_progress_are_typed() -> None:
    script = Script(results={int(MavCmd.NAV_TAKEOFF): int(MavResult.DENIED)},
                    in_progress={int(MavCmd.NAV_LAND)})
    async with Link(config(), clock=RealClock(FAST), reference=REF) as link:
        p = await peer(link, 3, script=script)
        try:
            await link.wait_for_vehicles(sysids=[3], timeout_s=5.0)
            r = await link.takeoff(3, 498.0)
            assert r.outcome == CommandOutcome.REJECTED and r.mav_result == MavResult.DENIED
            r = await link.land(3)
            assert r.ok and r.mav_result == MavResult.ACCEPTED and r.attempts == 1
            r = await link.set_mode(3, FlightMode.OFFBOARD)
            assert r.ok and await link.wait_for_state(3, lambda rec: rec.flight_mode == FlightMode.OFFBOARD, 3.0)
            unknown = await link.arm(99)
            assert unknown.outcome == CommandOutcome.NOT_SENT
        finally:
            p.close()


async def test_params_get_and_set() -> None:
    async with Link(config(), clock=RealClock(FAST), reference=REF) as link:
        p = await peer(link, 4)
        try:
            await link.wait_for_vehicles(sysids=[4], timeout_s=5.0)
            assert await link.param_get(4, "MPC_XY_VEL_MAX") == pytest.approx(12.0)
            assert await link.param_set(4, "MPC_XY_VEL_MAX", 7.5) == pytest.approx(7.5)
            assert p.params["MPC_XY_VEL_MAX"] == pytest.approx(7.5)
            with pytest.raises(TimeoutError, match="NOT_A_PARAM"):
                await link.param_get(4, "NOT_A_PARAM", timeout_s=0.2)
        finally:
            p.close()


async def test_duplicate_sysid_is_flagged_and_never_commanded() -> None:
    async with Link(config(), clock=RealClock(FAST), reference=REF) as link:
        a = await peer(link, 5)
        b = await peer(link, 5, seq_start=100)
        try:
            await link.wait_for_vehicles(sysids=[5], timeout_s=5.0)
            assert await link.wait_for_state(5, lambda r: r.duplicate, timeout_s=4.0)
            assert link.fleet().duplicate.tolist() == [True]
            assert any(e.kind == EventKind.DUPLICATE for e in link.events()[0])
            before = len(a.commands) + len(b.commands)  # a discovery request may precede the second sender
            result = await link.arm(5)
            assert result.outcome == CommandOutcome.NOT_SENT and "duplicate" in result.detail
            assert not link.start_stream(5)
            assert len(a.commands) + len(b.commands) == before
            assert not a.setpoints and not b.setpoints
        finally:
            a.close()
            b.close()


async def test_a_second_sender_that_appeared_while_the_first_was_silent_is_flagged_when_both_are_heard() -> None:
    """The duplicate check ran only on a new sender's first datagram: a second sender that appeared
    while the vehicle's own link was silent (or whose first datagram was read before the vehicle's,
    after a starved poll) was never flagged once both were heard. Now a sender heard again after
    ``lost_after_s`` of silence is checked too."""
    async with Link(config(lost_after_s=1.5), clock=RealClock(FAST), reference=REF) as link:
        a = await peer(link, 5)
        b = None
        try:
            await link.wait_for_vehicles(sysids=[5], timeout_s=5.0)
            a.silent = True
            assert await _wait_for(lambda: any(e.kind == EventKind.LOST for e in link.events()[0]), 5.0)
            b = await peer(link, 5, seq_start=100)
            assert await link.wait_for_state(5, lambda r: len(r.links) == 2, timeout_s=4.0)
            assert not link.record(5).duplicate  # one sender alive: nothing to flag yet
            a.silent = False
            assert await link.wait_for_state(5, lambda r: r.duplicate, timeout_s=4.0)
            assert link.fleet().duplicate.tolist() == [True]
        finally:
            a.close()
            if b is not None:
                b.close()


async def test_offboard_stream_rate_and_frame() -> None:
    # at real time, not FAST: the rate is checked on wall-clock sends, and the timer keeps it
    # only while it wakes within half its grain (6.25 ms here, 1.6 ms at 4x: a loaded box missed that)
    async with Link(config(offboard_rate_hz=20.0), clock=RealClock(1.0), reference=REF) as link:
        p = await peer(link, 6, at(0.0, 10.0))
        try:
            await link.wait_for_vehicles(sysids=[6], aligned=True, timeout_s=5.0)
            assert link.start_stream(6)
            link.set_velocity_setpoints([6], np.array([[1.0, 2.0, -0.5]]), np.array([0.7]))
            await _wait_for(lambda: len(p.setpoints) >= 30, timeout_s=5.0)
            sp = p.setpoints[-1]
            assert (sp.vx, sp.vy, sp.vz) == pytest.approx((1.0, 2.0, -0.5), abs=1e-3)
            assert sp.yaw == pytest.approx(0.7, abs=1e-3) and sp.type_mask == 2503 and sp.coordinate_frame == 1
            dts = np.diff([s.time_boot_ms for s in p.setpoints[5:]])
            assert statistics.median(dts) == pytest.approx(50, abs=6)  # 20 Hz of clock time
            assert link.fleet().setpoint_age_s[0] < 5.0
        finally:
            p.close()


async def test_packet_loss_estimated_from_sequence_gaps_through_a_lossy_wrapper() -> None:
    lossy = SeededLossEndpointFactory(loss_rx=0.3, loss_tx=0.0, seed=1)
    async with Link(config(), clock=RealClock(FAST), reference=REF, endpoint_factory=lossy) as link:
        p = await peer(link, 8, heartbeat_s=0.01)
        try:
            await link.wait_for_vehicles(sysids=[8], timeout_s=5.0)
            rec = link.record(8)
            assert rec is not None
            await _wait_for(lambda: next(iter(rec.links.values())).stats.received >= 300, timeout_s=10.0)
            loss = float(link.fleet().packet_loss[0])
            assert 0.15 < loss < 0.45 and lossy.dropped_rx > 50
        finally:
            p.close()


async def test_lost_and_regained() -> None:
    async with Link(config(lost_after_s=1.5), clock=RealClock(FAST), reference=REF) as link:
        p = await peer(link, 9)
        try:
            await link.wait_for_vehicles(sysids=[9], timeout_s=5.0)
            p.silent = True
            t0 = link.clock.now()
            assert await _wait_for(lambda: any(e.kind == EventKind.LOST for e in link.events()[0]), 5.0)
            lost_t = next(e.t_s for e in link.events()[0] if e.kind == EventKind.LOST)
            assert lost_t - t0 < 2.0
            assert not link.fleet().link_ok[0]
            p.silent = False
            assert await link.wait_for_state(9, lambda r: link.fleet().link_ok[0], 4.0)
            assert any(e.kind == EventKind.REGAINED for e in link.events()[0])
        finally:
            p.close()


async def test_leaving_offboard_is_a_loss_only_when_this_gcs_did_not_ask_for_it() -> None:
    """A vehicle that drops out of OFFBOARD while it is streamed lost its offboard control
    (another ground station's LAND, a failsafe); one that leaves because this GCS sent HOLD,
    LAND or RTL did not, even when its heartbeat with the new mode overtakes the ACK or the
    stream is still running."""
    async with Link(config(), clock=RealClock(FAST), reference=REF) as link:
        p = await peer(link, 11)
        p.custom_mode = int(FlightMode.OFFBOARD)
        try:
            await link.wait_for_vehicles(sysids=[11], timeout_s=5.0)
            assert link.start_stream(11)
            assert await link.wait_for_state(11, lambda r: r.flight_mode == FlightMode.OFFBOARD, 5.0)

            def kinds(kind: EventKind) -> list[str]:
                return [e.detail for e in link.events()[0] if e.kind == kind]

            p.custom_mode = int(FlightMode.AUTO_LAND)  # nobody here asked for it
            assert await _wait_for(lambda: kinds(EventKind.OFFBOARD_LOST), 5.0)
            assert kinds(EventKind.OFFBOARD_LOST) == ["AUTO_LAND"]
            p.custom_mode = int(FlightMode.OFFBOARD)
            assert await link.wait_for_state(11, lambda r: r.flight_mode == FlightMode.OFFBOARD, 5.0)
            result = await link.hold(11)  # the stream keeps running: only the group verbs stop it
            assert result.ok
            assert await link.wait_for_state(11, lambda r: r.flight_mode == FlightMode.AUTO_LOITER, 5.0)
            assert kinds(EventKind.OFFBOARD_LOST) == ["AUTO_LAND"]
            assert "AUTO_LOITER" in kinds(EventKind.MODE)
            # asking for OFFBOARD is no request to leave it, and it ends the HOLD's window: a
            # vehicle sent HOLD, then OFFBOARD a moment later, that drops out of OFFBOARD has lost it
            rec = link.record(11)
            assert rec is not None
            hold_until_s = rec.mode_change_ours_until_s
            assert hold_until_s > link.clock.now() + 2.0  # the HOLD's window is still open
            assert (await link.set_mode(11, FlightMode.OFFBOARD)).ok
            assert await link.wait_for_state(11, lambda r: r.flight_mode == FlightMode.OFFBOARD, 5.0)
            assert rec.mode_change_ours_until_s == -math.inf  # closed by the accepted OFFBOARD
            p.custom_mode = int(FlightMode.AUTO_RTL)
            assert await _wait_for(lambda: len(kinds(EventKind.OFFBOARD_LOST)) == 2, 5.0)
            assert link.clock.now() < hold_until_s  # reported inside what was the HOLD's window
            assert kinds(EventKind.OFFBOARD_LOST) == ["AUTO_LAND", "AUTO_RTL"]
            # a HOLD sent while an OFFBOARD request is on its way keeps its window
            p.custom_mode = int(FlightMode.OFFBOARD)
            assert await link.wait_for_state(11, lambda r: r.flight_mode == FlightMode.OFFBOARD, 5.0)
            offboard = asyncio.ensure_future(link.set_mode(11, FlightMode.OFFBOARD))
            await asyncio.sleep(0)  # the OFFBOARD request is sent, its ACK not yet read
            assert (await link.hold(11)).ok and (await offboard).ok
            assert rec.mode_change_ours_until_s > link.clock.now()
        finally:
            p.close()
