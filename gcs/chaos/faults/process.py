"""The process faults: a vehicle killed and restarted, the GCS killed (and a vehicle pushed
out of the fence while no GCS runs) and a new GCS re-attached."""

from __future__ import annotations

import dataclasses
import math
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from gcs.chaos.logcheck import check_ticks, check_tlog
from gcs.chaos.procs import gcs_child
from gcs.chaos.pusher import FencePusher
from gcs.chaos.recorder import classify, fill_outcome, recorder_for
from gcs.chaos.rig import (ALT_M, REF, FaultOutcome, Rig, bring_up, chaos_environment, fixed_lockstep_address, land,
                           lockstep_clock, open_gcs, running_vehicles)
from gcs.chaos.wire import CommandSpyFactory
from gcs.link import EventKind
from px4_contract import FlightMode, sitl_ports

__all__ = ["gcs_kill", "vehicle_kill"]


async def vehicle_kill(o: FaultOutcome, rig: Rig, offset: int) -> None:
    """The last vehicle's worker is SIGKILLed while the swarm flies, in lockstep (the clock drops
    it from the barrier when it stops answering); the others fly on, it is reported lost, and
    once restarted it is armed, taken off and put back in the swarm."""
    async with lockstep_clock(rig) as clock, running_vehicles(rig, offset, clock=clock) as workers:
        victim_worker = workers[-1]
        victim = rig.n
        async with open_gcs(rig, offset, clock=clock) as gcs:
            rec = recorder_for(gcs)
            gcs.loop.tick_listeners.append(rec)
            sysids = await bring_up(gcs, None, rig.n)
            t0 = gcs.clock.now()
            await gcs.clock.sleep(3.0)
            since = gcs.link.events_total
            victim_worker.kill()
            t_kill = gcs.clock.now()
            lost = await gcs.link.wait_for_event(lambda e: e.kind == EventKind.LOST and e.sysid == victim, 5.0,
                                                 since=since)
            o.extra["lost_after_s"] = round(lost.t_s - t_kill, 2)
            await gcs.clock.sleep(3.0)
            others_state = classify(gcs, ignore={victim})
            o.extra["others_flying_while_lost"] = len(others_state["flying"])
            await victim_worker.stop()
            since = gcs.link.events_total
            await victim_worker.start()
            await gcs.link.wait_for_event(lambda e: e.kind == EventKind.REGAINED and e.sysid == victim, 15.0,
                                          since=since)
            # it rejoins: arm, climb above everyone, OFFBOARD, back in the swarm
            r = await gcs.arm_all([victim])
            r2 = await gcs.takeoff_all(ALT_M + rig.n, sysids=[victim]) if r.ok else r
            r3 = await gcs.start_swarm([victim]) if r2.ok else r2
            o.extra["rejoin"] = r3.describe()
            await gcs.clock.sleep(5.0)
            o.flown_s = gcs.clock.now() - t0
            state = classify(gcs)
            rec.enabled = False
            fill_outcome(o, rec, state)
            o.extra["rejoined"] = victim in state["flying"]
            # the vehicle processes stepping on the clock at the end (3: the restarted one too)
            o.extra["lockstep_processes"] = len(clock.members) if clock is not None else None
            o.extra["landed"] = await land(gcs, sysids)
            o.ok = (len(state["flying"]) == rig.n and o.extra["others_flying_while_lost"] == rig.n - 1
                    and o.separation_breaches == 0 and o.geofence_exits == 0)


async def gcs_kill(o: FaultOutcome, rig: Rig, offset: int) -> None:
    """A GCS child process flies the fleet and is SIGKILLed; the vehicles must fail safe (hold:
    COM_OBL_RC_ACT after COM_OF_LOSS_T); with no GCS running, the last vehicle is pushed east out
    of the fence the dead GCS uploaded before take-off and must stop itself (GF_ACTION: hold); a
    new GCS re-attaches without arming or taking off, and resumes the swarm (all but the pushed
    vehicle) on command. In lockstep: the child GCS's clock listens on a fixed port, the vehicles
    go back to their own clocks when it dies (px4_contract.lockstep's VEHICLE_WAIT_WALL_S) and the
    new GCS's clock, on the same port, takes them over again."""
    address = fixed_lockstep_address(offset) if rig.lockstep else None
    async with running_vehicles(rig, offset, lockstep=address):
        logs = Path(tempfile.mkdtemp(prefix="swarmgcs-chaos-"))
        child = gcs_child({"n": rig.n, "model": rig.model, "speed_factor": rig.speed_factor, "offset": offset,
                           "fly_s": 3.0, "out_dir": str(logs), "link": dataclasses.asdict(rig.link),
                           "lockstep": list(address) if address is not None else None})
        try:
            await child.start(timeout_s=120.0)
            child.kill()
            t_kill = time.monotonic()
            await child.proc.wait()  # type: ignore[union-attr]
            tlogs = [check_tlog(p) for p in sorted((logs / "tlogs").glob("*.tlog"))]
            ticks = check_ticks(logs / "ticks.jsonl")
            o.extra["tlogs_intact"] = f"{sum(t.intact for t in tlogs)}/{len(tlogs)}"
            o.extra["tlog_records"] = sum(t.records for t in tlogs)
            o.extra["tlog_cut_bytes_max"] = max((t.tail_bytes for t in tlogs), default=0)
            o.extra["tick_lines"] = ticks.records
            o.extra["ticks_intact"] = ticks.intact
            victim = rig.n
            push = await FencePusher(victim, sitl_ports(victim - 1, offset=offset).api_remote, REF).push()
            fence_east = float(chaos_environment().geofence_max_ned[1])  # type: ignore[index]
            east = push.world_at_text_ned[1] if push.world_at_text_ned is not None else math.nan
            o.extra["fence_text"] = push.fence_text
            o.extra["fence_mode_after"] = push.mode_after
            o.extra["fence_east_at_action_m"] = round(east, 1)
            o.extra["fence_max_east_m"] = round(push.max_east_m, 1)
            # the last position heard before the STATUSTEXT is up to one GLOBAL_POSITION_INT period (0.2 s,
            # 2 m at 10 m/s) old: the vehicle acted within a few metres of its edge, not 150 m further
            o.extra["fence_acted"] = bool("geofence" in push.fence_text and push.stayed_out_of_offboard
                                          and fence_east - 3.0 < east < fence_east + 5.0
                                          and push.max_east_m < fence_east + 10.0)
            spy = CommandSpyFactory()
            async with lockstep_clock(rig, address) as clock, open_gcs(rig, offset, spy, clock=clock) as gcs:
                await gcs.wait_for_vehicles(rig.n, timeout_s=30.0)
                # wait (bounded) until every vehicle has left OFFBOARD by itself
                async def all_left_offboard() -> bool:
                    for s in range(1, rig.n + 1):
                        if not await gcs.link.wait_for_state(
                                s, lambda r: r.flight_mode is not None and r.flight_mode != FlightMode.OFFBOARD
                                and r.last_heartbeat_s > -math.inf, 10.0):
                            return False
                    return True
                left = await all_left_offboard()
                for s_ in range(1, rig.n + 1):  # positions too (a re-attached link hears them a little later)
                    await gcs.link.wait_for_state(s_, lambda r: bool(np.isfinite(r.pos_local_ned).all()), 5.0)
                o.extra["failsafe_seen_after_wall_s"] = round(time.monotonic() - t_kill, 2)
                state = classify(gcs)
                f = gcs.fleet()
                o.extra["all_left_offboard"] = left
                o.extra["modes_after_kill"] = sorted({f.mode_name(k) for k in range(f.n)})
                o.extra["armed_after_kill"] = int(f.armed.sum())
                o.extra["airborne_after_kill"] = int((f.pos_ned[:, 2] < -2.0).sum())
                o.unaccounted = len(state["unaccounted"])
                o.not_safe = len(state["not_safe"])
                rec = recorder_for(gcs, {victim})  # the pushed one is outside on purpose
                gcs.loop.tick_listeners.append(rec)
                r = await gcs.start_swarm([s for s in range(1, rig.n + 1) if s != victim])
                o.extra["resume"] = r.describe()
                t0 = gcs.clock.now()
                await gcs.clock.sleep(rig.fly_s / 2)
                o.flown_s = gcs.clock.now() - t0
                after = classify(gcs)
                rec.enabled = False
                o.separation_breaches, o.min_separation_m = rec.breaches, rec.min_sep
                o.extra["view_dr_min_sep_m"] = round(rec.view_dr_min_sep, 2)
                o.geofence_exits = len(rec.outside)
                o.extra["flying_after_resume"] = len(after["flying"])
                o.extra["arm_cmds_sent"] = spy.sent(400)
                o.extra["takeoff_cmds_sent"] = spy.sent(22)
                # the vehicle processes that stepped on the new GCS's clock (3: every worker)
                o.extra["lockstep_processes"] = len(clock.members) if clock is not None else None
                o.extra["landed"] = await land(gcs)
                o.ok = (left and o.not_safe == 0 and o.unaccounted == 0 and o.extra["armed_after_kill"] == rig.n
                        and o.extra["airborne_after_kill"] == rig.n and o.extra["flying_after_resume"] == rig.n - 1
                        and o.extra["fence_acted"] and spy.sent(400) == 0 and spy.sent(22) == 0 and o.separation_breaches == 0
                        and ticks.intact and all(t.intact for t in tlogs) and len(tlogs) == rig.n)
        finally:
            child.kill()
            await child.stop()
            shutil.rmtree(logs, ignore_errors=True)
