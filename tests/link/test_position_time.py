"""Each vehicle's position time (gcs/link/position_time.py): LOCAL_POSITION_NED's time_boot_ms
on the link's clock, the offset of the quickest report, reboots and reordered reports."""

from __future__ import annotations

import dataclasses
import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from gcs.chaos.scripted_peer import ScriptedPeer
from gcs.clock import RealClock
from gcs.frames import GeoPoint
from gcs.link import Link, LinkConfig
from gcs.link.fleet import FleetTable
from gcs.link.position_time import REBOOT_S, BootClock

REF = GeoPoint(47.397742, 8.545594, 488.0)


def test_a_report_is_as_old_as_its_stamp_says_not_as_its_arrival() -> None:
    clock = BootClock(window_s=2.0)
    boot0 = 100.0  # the vehicle booted 100 s before our clock's zero
    # 20 reports at 10 Hz, each 20 ms on the way: the quickest sets the offset
    for k in range(20):
        t = 0.1 * k
        assert clock.to_link(boot0 + t, t + 0.02) == pytest.approx(t + 0.02)
    # one that queued for 0.4 s (a starved GCS, a held-back datagram): 0.4 s older than it arrived
    t = 2.0
    assert clock.to_link(boot0 + t, t + 0.42) == pytest.approx(t + 0.02)
    # and the next quick one is fresh again
    assert clock.to_link(boot0 + 2.1, 2.12) == pytest.approx(2.12)


def test_the_offset_follows_a_vehicle_clock_that_runs_slow() -> None:
    """A sped-up simulation that falls 10 % behind its pace: the windowed minimum follows it,
    so a quick report is never dated more than the drift over two windows too early."""
    clock = BootClock(window_s=2.0)
    worst = 0.0
    for k in range(600):  # 60 s at 10 Hz
        t = 0.1 * k
        boot = 0.9 * t + 5.0
        worst = max(worst, (t + 0.01) - clock.to_link(boot, t + 0.01))
    assert 0.0 < worst <= 0.1 * 2 * 2.0 + 1e-9


def test_a_reboot_starts_the_offset_anew_and_an_older_report_is_stale() -> None:
    clock = BootClock()
    for k in range(10):
        clock.to_link(50.0 + 0.1 * k, 0.1 * k)
    newest = clock.newest_boot_s
    assert clock.is_stale(newest - 0.3) and not clock.is_reboot(newest - 0.3)
    assert not clock.is_stale(newest) and not clock.is_stale(newest + 0.1)
    back = newest - REBOOT_S - 0.1
    assert clock.is_reboot(back) and not clock.is_stale(back)
    # rebooted 3 s ago: its new boot times are dated from its new offset, not the old one
    assert clock.to_link(3.0, 10.0) == pytest.approx(10.0)
    assert clock.to_link(3.1, 10.1) == pytest.approx(10.1)


def test_an_unstamped_report_is_dated_on_arrival() -> None:
    clock = BootClock()
    assert clock.to_link(0.0, 7.5) == 7.5
    assert clock.newest_boot_s == -math.inf


def test_the_fleet_ages_each_position_by_its_own_time() -> None:
    table = FleetTable()
    recs = {s: table.new_record(s, 0.0) for s in (1, 2, 3)}
    recs[1].pos_local_ned[:] = (1.0, 2.0, -3.0)
    recs[1].pos_t_s = 9.25  # stamped 0.75 s before the snapshot
    recs[2].pos_local_ned[:] = (0.0, 0.0, -3.0)
    recs[2].pos_t_s = 10.5  # after it (a quick report read a moment later): not negative
    # vehicle 3: no position yet (nor a time for it)
    fleet = table.build(recs, 10.0, 1.5)
    assert fleet.pos_t_s.tolist() == [9.25, 10.5, -math.inf]
    assert fleet.position_age_s().tolist() == [0.75, 0.0, 0.0]
    hand_built = dataclasses.replace(fleet, pos_t_s=None)
    assert hand_built.position_age_s().tolist() == [0.0, 0.0, 0.0]


async def test_the_link_dates_positions_by_the_vehicles_stamps_and_keeps_the_newest() -> None:
    """A scripted vehicle stamps its positions on a boot clock 100 s ahead of ours: fresh ones
    are young; ones it stamps 0.8 s in the past are 0.8 s old (while the old guess from positions
    changing saw a hovering vehicle's unchanged position grow older by the tick); a reordered
    older report does not overwrite the newer one."""
    link_cfg = LinkConfig(host="127.0.0.1", api_ports=(0,), gcs_port=None)
    async with Link(link_cfg, clock=RealClock(4.0), reference=REF) as link:
        p = ScriptedPeer(7, link.ports[0], origin=REF, pos_ned=(1.0, 0.0, -5.0))
        lag_s = [0.0]
        p.boot_ms = lambda: int((link.clock.now() + 100.0 - lag_s[0]) * 1000)
        await p.start()
        try:
            await link.wait_for_vehicles(sysids=[7], aligned=True, timeout_s=8.0)
            await link.clock.sleep(3.0)  # a few windows of reports, the position never changing
            period = 4.0 * p.heartbeat_s  # a report per heartbeat, on the link's 4x clock
            ages = []
            for _ in range(5):
                await link.clock.sleep(0.3)
                ages.append(float(link.fleet().position_age_s()[0]))
            assert max(ages) < period + 0.2, ages
            lag_s[0] = 0.8
            await link.clock.sleep(1.0)
            aged = float(link.fleet().position_age_s()[0])
            assert 0.8 - 0.05 < aged < 0.8 + period + 0.2, aged
            rec = link.record(7)
            assert rec is not None
            # the stamps stepped 0.8 s back: those older than the newest held were refused
            assert rec.stale_positions >= 1
            stale = rec.stale_positions
            # an older report, sent after newer ones: refused, the newer position stays
            old = int((link.clock.now() + 100.0 - 0.8 - 0.5) * 1000)
            p.send(mavlink.MAVLink_local_position_ned_message(old, 50.0, 50.0, -5.0, 0.0, 0.0, 0.0))
            assert await link.wait_for_state(7, lambda r: r.stale_positions == stale + 1, 4.0)
            assert rec.pos_local_ned.tolist() == [1.0, 0.0, -5.0]
        finally:
            p.close()
