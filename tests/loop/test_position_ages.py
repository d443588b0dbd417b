"""The loop dead-reckons each position by the Fleet's own position time (gcs/link/position_time.py),
not by a guess from positions changing: a tick hands the safety layer ``Fleet.position_age_s()``."""

from __future__ import annotations

import numpy as np

import gcs.loop.runner as runner
from gcs.clock import ManualClock
from gcs.frames import GeoPoint, LocalFrameAlignment
from gcs.link.fleet import FleetTable
from gcs.loop.runner import LoopConfig, SwarmLoop
from gcs.types import CouzinParams, Environment, Tuning
from px4_contract import FlightMode

REF = GeoPoint(47.397742, 8.545594, 488.0)


class _StubLink:
    """Just what ``SwarmLoop.tick_once`` reads and writes of a link."""

    def __init__(self, table: FleetTable, recs: dict, now_s: float) -> None:
        self.table, self.recs, self.clock = table, recs, ManualClock(now_s)
        self.sent: list[list[int]] = []

    def fleet(self):  # type: ignore[no-untyped-def]
        return self.table.build(self.recs, self.clock.now(), 1.5)

    def set_velocity_setpoints(self, sysids, vel, yaw, send_now=False) -> None:  # type: ignore[no-untyped-def]
        self.sent.append(list(sysids))

    def events(self, cursor: int):  # type: ignore[no-untyped-def]
        return [], cursor


def test_a_tick_dead_reckons_by_each_positions_own_age(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    now = 50.0
    table = FleetTable()
    recs = {}
    for s, (north, t) in {1: (0.0, now - 0.4), 2: (6.0, now - 0.05), 3: (12.0, now)}.items():
        r = table.new_record(s, 0.0)
        r.pos_local_ned[:] = (north, 0.0, -8.0)
        r.vel_local_ned[:] = (1.0, 0.0, 0.0)
        r.pos_t_s = t
        r.custom_mode, r.armed, r.streaming, r.last_heartbeat_s = int(FlightMode.OFFBOARD), True, True, now
        r.alignment = LocalFrameAlignment.between(REF, REF)
        r.origin = REF
        table.set_alignment(r)
        recs[s] = r
    loop = SwarmLoop(_StubLink(table, recs, now), params=CouzinParams(), environment=Environment(),  # type: ignore[arg-type]
                     tuning=Tuning(0.0), config=LoopConfig())
    loop.add_to_swarm([1, 2, 3])
    seen: list[np.ndarray] = []
    real = runner.compute_tick_fused

    def spy(inp, rng, members):  # type: ignore[no-untyped-def]
        seen.append(np.array(inp.report_age_s))
        return real(inp, rng, members)

    monkeypatch.setattr(runner, "compute_tick_fused", spy)
    snap = loop.tick_once()
    assert snap.members.all() and len(seen) == 1
    assert np.allclose(seen[0], [0.4, 0.05, 0.0])
    # the same positions a tick later: 50 ms older each (the old guess called an unchanged
    # position as old as the first tick that saw it, and a new one half a tick old)
    loop.link.clock._t = now + 0.05  # type: ignore[attr-defined]
    loop.tick_once()
    assert np.allclose(seen[1], [0.45, 0.1, 0.05])
