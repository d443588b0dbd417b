"""The telemetry fault: a hostile peer flies with the fleet and then reports NaN, infinite and
absurd numbers; none of them may reach a setpoint."""

from __future__ import annotations

import numpy as np

from gcs.chaos.scripted_peer import ScriptedPeer
from gcs.chaos.recorder import classify, fill_outcome, recorder_for, settle
from gcs.chaos.rig import REF, FaultOutcome, Rig, bring_up, land, open_gcs, running_vehicles
from gcs.loop import LoopSnapshot

__all__ = ["bad_telemetry"]


async def bad_telemetry(o: FaultOutcome, rig: Rig, offset: int) -> None:
    """n-1 real vehicles and one hostile peer (sysid n) that flies with them, then reports NaN,
    infinite and absurd telemetry for a few seconds each, then good numbers again."""
    n_real = rig.n - 1
    async with running_vehicles(rig, offset, count=n_real):
        hostile_id = rig.n
        peer = ScriptedPeer(hostile_id, 14540 + offset, origin=REF, pos_ned=(60.0, 60.0, 0.0),
                            heartbeat_s=0.1 / rig.speed_factor, full_telemetry=True)
        try:
            # the hostile peer is no PX4 (it answers no parameters and takes no fence): its pre-flight
            # refusal is overridden, as an operator would, so that it can fly with the others
            async with open_gcs(rig, offset, override_preflight=True) as gcs:
                await peer.start()
                rec = recorder_for(gcs, {hostile_id})
                gcs.loop.tick_listeners.append(rec)
                phases: list[tuple[float, str]] = []
                fed_bad: list[str] = []
                bad_setpoints: list[int] = []
                reported: list[str] = []

                def watch(snap: LoopSnapshot, out: object) -> None:
                    f = snap.fleet
                    if hostile_id in f.sysid:
                        k = f.slot_of(hostile_id)
                        # (a tick within 0.3 s of a switch may still see good numbers already on their way)
                        settled = bool(phases) and snap.t_s - phases[-1][0] > 0.3
                        if peer.telemetry != "good" and settled and snap.members[k]:
                            fed_bad.append(peer.telemetry)
                    for e in snap.events:
                        if e.sysid == hostile_id and str(e.kind) not in ("mode", "armed", "disarmed", "discovered",
                                                                         "aligned", "joined_swarm"):
                            reported.append(f"{e.kind}: {e.detail}")
                    if not np.isfinite(snap.vel_sp_ned).all() or np.abs(snap.vel_sp_ned).max(initial=0.0) > 50:
                        bad_setpoints.append(snap.tick)
                gcs.loop.tick_listeners.append(watch)
                sysids = await bring_up(gcs, None, rig.n)
                t0 = gcs.clock.now()
                flags: list[bool | None] = []  # the Fleet's telemetry_ok for the hostile vehicle, end of each phase
                for kind in ("good", "nan", "inf", "absurd", "good"):
                    peer.telemetry = kind
                    phases.append((gcs.clock.now(), kind))
                    await gcs.clock.sleep(3.0)
                    fleet = gcs.fleet()
                    flags.append(bool(fleet.telemetry_ok[fleet.slot_of(hostile_id)]) if hostile_id in fleet.sysid
                                 else None)
                o.flown_s = gcs.clock.now() - t0
                await settle(gcs)
                state = classify(gcs, ignore={hostile_id})
                rec.enabled = False
                fill_outcome(o, rec, state)
                o.extra["member_ticks_while_bad"] = {k: fed_bad.count(k) for k in ("nan", "inf", "absurd")}
                o.extra["bad_setpoint_ticks"] = len(bad_setpoints)
                o.extra["hostile_reported"] = sorted(set(reported))[:6]
                o.extra["hostile_setpoints_finite"] = bool(np.isfinite(np.array([(m.vx, m.vy, m.vz) for m in peer.setpoints] or [(0, 0, 0)])).all())
                o.extra["telemetry_ok_by_phase"] = dict(zip(("good", "nan", "inf", "absurd", "good_again"), flags,
                                                             strict=True))
                o.extra["landed"] = await land(gcs, [s for s in sysids if s != hostile_id])
                o.ok = (not fed_bad and not bad_setpoints and len(state["flying"]) == n_real
                        and o.separation_breaches == 0 and any("telemetry" in r for r in reported)
                        and flags == [True, False, False, False, True])
        finally:
            peer.close()
