"""The wire faults: loss, delay and jitter, duplicates and reordering between the GCS and the
vehicles, each injected by an endpoint wrapper of gcs/chaos/wire.py under the GCS's sockets."""

from __future__ import annotations

from collections.abc import Awaitable, Callable

import numpy as np

from gcs.chaos.recorder import classify, fill_outcome, recorder_for, settle
from gcs.chaos.rig import FaultOutcome, Rig, bring_up, land, lockstep_clock, open_gcs, running_vehicles
from gcs.chaos.wire import (
    DelayEndpointFactory,
    DuplicateEndpointFactory,
    PositionTapFactory,
    ReorderEndpointFactory,
    SeededLossEndpointFactory,
)
from gcs.link import EventKind
from gcs.link.transport import EndpointFactory
from gcs.loop.lockstep import LockstepClock

__all__ = ["delay_jitter", "dup_reorder", "loss"]


async def wire_fault(o: FaultOutcome, rig: Rig, offset: int, factory: EndpointFactory, attempts: int,
                      stats: Callable[[], dict[str, object]], fault_on: Callable[[bool], None] | None = None,
                      tap: PositionTapFactory | None = None, clock: LockstepClock | None = None) -> None:
    """Fly ``rig`` through a wire fault. With ``fault_on`` the fault is switched on for the fault
    phase only (bring-up and landing on a clean wire); without it, it is on throughout. ``tap``:
    a :class:`PositionTapFactory` under the fault, for the true separation; ``clock``: a started
    lockstep clock the vehicles step on."""
    async with running_vehicles(rig, offset, clock=clock):
        async with open_gcs(rig, offset, factory, attempts=attempts, clock=clock) as gcs:
            if tap is not None:
                tap.now = gcs.clock.now
            rec = recorder_for(gcs, tap=tap)
            sysids = await bring_up(gcs, None, rig.n)
            gcs.loop.tick_listeners.append(rec)
            since = gcs.link.events_total
            if fault_on is not None:
                fault_on(True)
            t0 = gcs.clock.now()
            await gcs.clock.sleep(rig.fly_s)
            o.flown_s = gcs.clock.now() - t0
            rec.enabled = False
            loss = gcs.fleet().packet_loss  # the link's recent window: the fault phase's loss
            o.extra["measured_loss"] = round(float(np.nanmean(loss)), 3) if len(loss) else None
            if fault_on is not None:
                fault_on(False)
            await settle(gcs)
            state = classify(gcs)
            fill_outcome(o, rec, state)
            events = gcs.events(since)[0]
            o.extra["offboard_lost"] = sum(1 for e in events if e.kind == EventKind.OFFBOARD_LOST)
            o.extra["lost_events"] = sum(1 for e in events if e.kind == EventKind.LOST)
            texts = sorted({e.detail for e in events if e.kind == EventKind.STATUSTEXT})
            if texts:
                o.extra["statustext"] = texts[:4]
            o.extra["late_ticks"] = gcs.loop.late_ticks
            o.extra["offboard_timer_late"] = gcs.link.offboard_late
            if clock is not None:
                o.extra["lockstep_speed_factor"] = round(clock.achieved_speed_factor(), 2)
                # times a vehicle process was dropped from the barrier for not answering a grant
                # within the clock's wall-time wait (it is taken back on its late DONE)
                o.extra["barrier_drops"] = clock.dropped
            o.extra.update(stats())
            o.extra["landed"] = await land(gcs, sysids)
            o.ok = (len(state["flying"]) == rig.n and o.separation_breaches == 0 and o.geofence_exits == 0
                    and o.extra["landed"] == rig.n)


def loss(p: float) -> Callable[[FaultOutcome, Rig, int], Awaitable[None]]:
    """``p`` loss each way while the swarm flies (seeded per vehicle and direction: the k-th
    datagram to or from a vehicle has the same fate in every run); bring-up and landing on a
    clean wire, so a command that 10 tries did not get through is not what fails the fault."""
    async def run(o: FaultOutcome, rig: Rig, offset: int) -> None:
        tap = PositionTapFactory()
        lossy = SeededLossEndpointFactory(0.0, 0.0, seed=rig.seed, inner=tap)

        def fault_on(on: bool) -> None:
            lossy.loss_rx = lossy.loss_tx = p if on else 0.0
        async with lockstep_clock(rig) as clock:
            await wire_fault(o, rig, offset, lossy, 6 if p < 0.25 else 10,
                              lambda: {"dropped": lossy.dropped_rx + lossy.dropped_tx, "seed": rig.seed}, fault_on,
                              tap, clock)
    return run


async def delay_jitter(o: FaultOutcome, rig: Rig, offset: int) -> None:
    # 100 ms +- 50 ms each way (simulated), i.e. a 200 ms mean round trip: on the lockstep clock,
    # or (without lockstep) as wall time at the speed factor
    async with lockstep_clock(rig) as clock:
        k = rig.speed_factor if clock is None else 1.0
        f = DelayEndpointFactory(0.10 / k, 0.05 / k, seed=rig.seed + 5, clock=clock)
        await wire_fault(o, rig, offset, f, 6, lambda: {"delay_ms": 100, "jitter_ms": 50, "delayed": f.delayed,
                                                        "mean_delay_ms_measured": f.mean_delay_ms()},
                         clock=clock)


async def dup_reorder(o: FaultOutcome, rig: Rig, offset: int) -> None:
    # in lockstep too (duplicates know no time; a held datagram goes out after the next one, or
    # after at most 50 ms of simulated time: the wall-clock hold is 50 ms / K, and lockstep never
    # runs faster than K)
    dup = DuplicateEndpointFactory(0.2, seed=rig.seed + 3)
    f = ReorderEndpointFactory(0.2, max_hold_s=0.05 / rig.speed_factor, seed=rig.seed + 4, inner=dup)
    async with lockstep_clock(rig) as clock:
        await wire_fault(o, rig, offset, f, 6, lambda: {"duplicated": dup.duplicated, "reordered": f.reordered},
                          clock=clock)
