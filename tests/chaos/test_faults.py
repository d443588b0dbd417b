"""The CI part of the fault suite (the rest runs behind ``swarmgcs chaos``; figures in
docs/reliability.md). Vehicles in worker processes, in lockstep with one GCS in this process (or
a child process for the GCS-kill fault): every fault's figures are on simulated time, whatever
the box's load. Every fault flies four JSBSim F450s (the design card's vehicle) under a 3x
ceiling (the hostile-telemetry fault's fourth vehicle is the scripted peer that lies). Each test reads the runner's outcome and asserts on its figures; the runner itself
never asserts.
"""

from __future__ import annotations

import json
import math

import pytest

from gcs.chaos import Rig, run_fault

pytestmark = pytest.mark.slow

F450 = {"model": "f450", "speed_factor": 3.0}


def _why(o) -> str:
    return json.dumps(o.row(), default=str)


def _check_common(o, n: int) -> None:
    """What every fault must leave: no error, all ``n`` vehicles accounted for, apart and inside
    the fence at every tick, each in a safe state or flying, and all ``n`` landed at the end.

    Apart: the closest pair may dip under min_separation_m (0.5 m) for a tick or two (a figure of
    docs/reliability.md); it must never come near a collision. Judged on the GCS's view with each
    position carried by its age, as the safety layer carries it (``view_dr_min_sep_m``), and, where
    the fault taps every report the vehicles sent, on their true separation. The view's raw
    closest pair (``min_sep_m``) is only reported: under loss, or while a starved vehicle process
    is dropped from the lockstep barrier, a position is as old as the gap (a vehicle at the
    swarm's 3 m/s unheard for 0.4 s is drawn 1.2 m from where it is; F23). Finite: a recorder
    that never saw two vehicles reads inf, which is no separation at all."""
    assert not o.error, o.error
    assert o.unaccounted == 0, _why(o)
    assert math.isfinite(o.extra["view_dr_min_sep_m"]) and o.extra["view_dr_min_sep_m"] > 0.2, _why(o)
    if "true_min_sep_m" in o.extra:
        assert math.isfinite(o.extra["true_min_sep_m"]) and o.extra["true_min_sep_m"] > 0.2, _why(o)
    assert o.geofence_exits == 0, _why(o)
    assert o.not_safe == 0, _why(o)
    assert o.extra["landed"] == n, _why(o)


async def test_thirty_percent_packet_loss_both_ways() -> None:
    """30 % loss each way while the swarm flies (seeded per vehicle and direction, so the k-th
    datagram to or from each vehicle has the same fate in every run; bring-up and landing on a
    clean wire). Members are counted over simulated time."""
    o = await run_fault("loss_30", Rig(n=4, fly_s=15.0, seed=11, **F450))
    _check_common(o, 4)
    # a vehicle may drop out of OFFBOARD into hold (safe, counted above) when a starved GCS process and
    # 30 % loss together leave a 1 s gap in its setpoints; on a busy 2-core box that happens
    assert o.extra["member_share"] > 0.8, _why(o)
    assert 0.2 < o.extra["measured_loss"] < 0.4, _why(o)  # the fraction lost on the way in
    assert o.extra["dropped"] > 1000, _why(o)
    assert "true_min_sep_m" in o.extra, _why(o)  # the loss fault taps the reports (checked above)


async def test_gcs_killed_then_restarted_reattaches_without_arming_or_taking_off() -> None:
    o = await run_fault("gcs_kill", Rig(n=4, fly_s=10.0, **F450))
    _check_common(o, 4)
    assert o.extra["all_left_offboard"] and o.extra["modes_after_kill"] == ["AUTO_LOITER"], _why(o)
    assert o.extra["armed_after_kill"] == 4 and o.extra["airborne_after_kill"] == 4, _why(o)
    assert o.extra["arm_cmds_sent"] == 0 and o.extra["takeoff_cmds_sent"] == 0, _why(o)
    # the last vehicle, pushed east out of the fence while no GCS ran, stopped itself at its own fence
    assert o.extra["fence_acted"] and "geofence" in o.extra["fence_text"], _why(o)
    assert o.extra["fence_mode_after"] == "AUTO_LOITER" and 147.0 < o.extra["fence_east_at_action_m"] < 155.0, _why(o)
    assert o.extra["flying_after_resume"] == 3 and o.ok, _why(o)
    # every worker, back on its own clock while no GCS ran, stepped on the new GCS's lockstep clock
    assert o.extra["lockstep_processes"] == 3, _why(o)
    # the killed GCS's logs: every tlog and the tick log intact up to the record the kill cut
    assert o.extra["tlogs_intact"] == "4/4" and o.extra["ticks_intact"] and o.extra["tick_lines"] > 10, _why(o)


async def test_a_killed_vehicle_is_reported_lost_and_rejoins_while_the_others_fly_on() -> None:
    o = await run_fault("vehicle_kill", Rig(n=4, **F450))
    _check_common(o, 4)
    # lost after its link's lost_after_s (1.5 s) of silence, counted from its last heartbeat
    # (1 Hz): 0.5-1.5 s of simulated time after the kill, plus a housekeeping period
    assert 0.4 < o.extra["lost_after_s"] < 2.0, _why(o)
    assert o.extra["others_flying_while_lost"] == 3 and o.extra["rejoined"] and o.ok, _why(o)
    assert o.extra["lockstep_processes"] == 3, _why(o)  # the restarted worker steps on the clock again


async def test_delay_and_jitter_on_simulated_time_keep_the_swarm_in_offboard() -> None:
    """100 ms +- 50 ms each way on the lockstep clock: the setpoints arrive late and out of order,
    never 1 s apart, so no vehicle leaves OFFBOARD."""
    o = await run_fault("delay_jitter", Rig(n=4, fly_s=10.0, **F450))
    _check_common(o, 4)
    assert o.extra["delayed"] > 1000 and o.extra["offboard_lost"] == 0 and o.extra["late_ticks"] == 0, _why(o)
    # the datagrams were held 100 ms of simulated time on average (the draw's mean), not of wall time
    assert 95.0 < o.extra["mean_delay_ms_measured"] < 105.0, _why(o)
    assert o.ok, _why(o)


async def test_vr_dropout_fades_the_influence_out_and_back_without_a_jump() -> None:
    o = await run_fault("vr_dropout", Rig(n=4, fly_s=12.0, **F450))
    _check_common(o, 4)
    assert o.extra["weight_min_during_drop"] == 0.0 and o.extra["weight_after_return"] == 1.0, _why(o)
    # the weight moves no faster than the fade allows (1 / 0.25 s), so u changes gradually
    assert o.extra["max_weight_rate_per_s"] <= o.extra["weight_rate_bound_per_s"] * 1.001, _why(o)
    assert o.extra["max_u"] > 0.5, _why(o)  # there was an influence to fade
    assert o.extra["max_u_step_per_tick"] < 0.5 * o.extra["max_u"], _why(o)
    assert o.extra["lockstep_processes"] == 3, _why(o)  # every worker (instances 0, 1-2 and 3) on the clock


async def test_vehicle_reporting_nan_or_absurd_telemetry_is_excluded_and_reported() -> None:
    o = await run_fault("bad_telemetry", Rig(n=4, **F450))
    _check_common(o, 3)
    assert o.extra["member_ticks_while_bad"] == {"nan": 0, "inf": 0, "absurd": 0}, _why(o)
    assert o.extra["bad_setpoint_ticks"] == 0 and o.extra["hostile_setpoints_finite"], _why(o)
    assert any("telemetry" in r for r in o.extra["hostile_reported"]), _why(o)
    # the Fleet shows it: telemetry_ok false at the end of each bad phase, true again after good numbers
    assert o.extra["telemetry_ok_by_phase"] == {"good": True, "nan": False, "inf": False, "absurd": False,
                                                "good_again": True}, _why(o)


async def test_duplicated_and_reordered_packets_do_not_stop_the_swarm() -> None:
    o = await run_fault("dup_reorder", Rig(n=4, fly_s=10.0, **F450))
    _check_common(o, 4)
    assert o.extra["duplicated"] > 100 and o.extra["reordered"] > 100, _why(o)
    assert o.extra["offboard_lost"] == 0 and o.ok, _why(o)
