"""Issue 20's acceptance test, driven by keys: the console flies canyon (16 embedded point
vehicles, the scenario's two named groups), flags a duplicated sysid (a second sender claims
sysid 5: alarm in the status line and the event log, the id out of the swarm until resolved),
then lands the two groups in two waves with per-vehicle proof (ACK, AUTO_LAND seen, on the ground)
in the grid, the actions panel and operator.jsonl."""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import json
import socket
from pathlib import Path

import pytest
from apps import console as cli
from console_fakes import confirmed_actions, in_lockstep, wait_for
from pymavlink.dialects.v20 import common as mavlink

from gcs.console import make_console
from gcs.console.port import GcsPort
from gcs.console.screens import ConfirmAction, ConsoleScreen
from gcs.console.widgets import FleetGrid
from gcs.loop.waves import WaveState

pytestmark = pytest.mark.slow


class RogueHeartbeats:
    """A second sender that claims a vehicle's sysid: autopilot HEARTBEATs from another address."""

    def __init__(self, sysid: int, port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
        self.port = port
        self.task: asyncio.Task[None] | None = None

    async def _beat(self) -> None:
        while True:  # pacing a sender (not a wait for anything): 10 Hz
            hb = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 1, 0, 3, 3)
            self.sock.sendto(hb.pack(self.mav), ("127.0.0.1", self.port))
            await asyncio.sleep(0.1)

    def start(self) -> None:
        self.task = asyncio.ensure_future(self._beat())

    def stop(self) -> None:
        if self.task is not None:
            self.task.cancel()
        self.sock.close()


def _args(tmp_path: Path, offset: int) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    cli.add_arguments(parser)
    # 4x is a ceiling: the vehicles step on the console's lockstep clock (in_lockstep), so a busy box
    # slows the flight instead of leaving the vehicles behind it (at 3x on a wall clock, before
    # lockstep, 16 vehicles took 8 s to ACK a take-off at load 8-12 and some never climbed in time)
    return parser.parse_args(["--embedded", "16", "--model", "point", "--scenario", "canyon", "--speed-factor", "4",
                              "--takeoff-alt", "3", "--port-offset", str(offset), "--out", str(tmp_path),
                              "--loop-in", "thread"])


async def test_canyon_two_groups_land_in_two_waves_and_a_duplicate_is_flagged(tmp_path: Path,
                                                                              port_offset: int) -> None:
    cfg, settings, run_dir = cli.build(_args(tmp_path, port_offset))
    # PX4 disarms a vehicle armed but not taken off within COM_DISARM_PRFLT (10 s of simulated time):
    # on a loaded box the key presses between arm and take-off (on wall time) can take longer than
    # that at the 4x ceiling
    cfg.vehicles = dataclasses.replace(cfg.vehicles, params=(("COM_DISARM_PRFLT", -1.0),))
    assert settings.groups.names == ["south", "north"]
    port = GcsPort(in_lockstep(cfg, port_offset))
    port.start()
    rogue = RogueHeartbeats(5, 14540 + port_offset)
    try:
        app = make_console(port, settings, oplog_path=run_dir / "operator.jsonl")
        async with app.run_test(size=(170, 50)) as pilot:
            await wait_for(pilot, lambda: isinstance(app.screen, ConsoleScreen), what="main screen")
            screen = app.screen
            await port.wait_ready(120.0)
            grid = screen.query_one(FleetGrid)
            await wait_for(pilot, lambda: len(grid.rows_shown) == 16, timeout_s=30.0, what="16 rows")
            await confirmed_actions(pilot, app, screen, (("ctrl+a", "arm_all", 30.0), ("ctrl+t", "takeoff_all", 90.0),
                                                         ("ctrl+s", "start_swarm", 40.0)))
            assert {r.proof for r in screen.last_result["arm_all"].rows} == {"armed"}
            await wait_for(pilot, lambda: int(port.latest().members.sum()) == 16, timeout_s=30.0, what="16 members")

            # a second sender claims sysid 5: alarm, and the id leaves the swarm until resolved
            rogue.start()
            status = screen.query_one("#status")
            await wait_for(pilot, lambda: "DUPLICATE sysid 5" in str(status.render()),
                           what="duplicate alarm in the status line")
            log_text = lambda: "\n".join(str(line.text) for line in screen.query_one("#log").lines)  # noqa: E731
            assert any("duplicate" in line and "sysid 5" in line for line in log_text().splitlines())
            await wait_for(pilot, lambda: not port.latest().members[port.latest().fleet.slot_of(5)],
                           what="sysid 5 out of the swarm")
            assert any(r.sysid == 5 and r.cells[1].text == "DUPLICATE" for r in grid.rows_shown)
            rogue.stop()
            await wait_for(pilot, lambda: "DUPLICATE" not in str(status.render()), timeout_s=30.0,
                           what="duplicate resolved")
            assert "duplicate_cleared" in log_text()

            # land the two groups in two waves: the dialog lists every wave and every sysid
            await pilot.press("ctrl+w")
            await wait_for(pilot, lambda: isinstance(app.screen, ConfirmAction), what="waves: y/n")
            detail = str(app.screen.detail)
            assert "wave 1 south: sysid 1, 2, 3, 4, 5, 6, 7, 8" in detail, detail
            assert "wave 2 north: sysid 9, 10, 11, 12, 13, 14, 15, 16" in detail, detail
            await pilot.press("y")
            await wait_for(pilot, lambda: "land_waves" in screen.last_result, timeout_s=150.0, what="waves landed")
            result = screen.last_result["land_waves"]
            assert result.ok, result.describe()
            # the result comes through the port's result queue, the wave states with the loop's next
            # snapshot: on the lockstep clock that snapshot can be a tick behind the result
            await wait_for(pilot, lambda: port.latest().waves is not None and port.latest().waves.finished,
                           what="the snapshot's waves finished", state=lambda: repr(port.latest().waves))
            progress = port.latest().waves
            assert progress is not None and [w.state for w in progress.waves] == [WaveState.DONE, WaveState.DONE]
            south, north = progress.waves
            assert north.started_s >= south.ended_s
            for row in result.rows:  # per-vehicle proof: ACK, AUTO_LAND seen, then on the ground
                assert row.proof == "mode AUTO_LAND, then on the ground, disarmed" and row.sent_s <= row.ack_s, row
            await wait_for(pilot, lambda: all("landed" in grid.notes[s].plain for s in range(1, 17)),
                           what="grid notes: landed")
            assert "south" in grid.notes[1].plain and "north" in grid.notes[16].plain
            await pilot.press("ctrl+q")
            await wait_for(pilot, lambda: port.closed, timeout_s=60.0, what="console closed")
    finally:
        rogue.stop()
        port.close(timeout_s=60.0)
    records = [json.loads(line) for line in (run_dir / "operator.jsonl").read_text().splitlines()]
    waves = [r for r in records if r["kind"] == "waves"]
    assert waves and waves[-1]["finished"] and [w["state"] for w in waves[-1]["waves"]] == ["done", "done"]
    rows = [row for w in waves[-1]["waves"] for row in w["rows"]]
    assert sorted(r[0] for r in rows) == list(range(1, 17)) and all(r[1] for r in rows)
    assert all(r[4].startswith("mode AUTO_LAND") and r[5] is not None and r[6] is not None for r in rows)
