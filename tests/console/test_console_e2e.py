"""End to end: ``swarmgcs console --embedded 3 --model point`` as the CLI builds it, driven by
keys: arm, take off, start the swarm (each confirmed), change α, one vehicle leaves the swarm and
rejoins it, quit (lands, stops the vehicles' processes)."""

from __future__ import annotations

import argparse
import dataclasses
import os
from pathlib import Path

import numpy as np
import pytest
from console_fakes import confirmed_actions, in_lockstep, wait_for

from apps import console as cli
from gcs.console import make_console
from gcs.console.port_api import PortStatus
from gcs.console.proc_port import ProcessPort
from gcs.console.screens import ConsoleScreen
from gcs.console.widgets import FleetGrid

def _processes_with(text: str) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            except OSError:
                continue
            if text in cmdline and int(entry.name) != os.getpid():
                found.append(int(entry.name))
    return found


def _args(tmp_path: Path, offset: int, *extra: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    cli.add_arguments(parser)
    return parser.parse_args(["--embedded", "3", "--model", "point", "--speed-factor", "3", "--takeoff-alt", "4",
                              "--port-offset", str(offset), "--out", str(tmp_path), *extra])


@pytest.mark.slow
async def test_embedded_point_vehicles_fly_from_the_console(tmp_path: Path, port_offset: int) -> None:
    cfg, settings, run_dir = cli.build(_args(tmp_path, port_offset))
    # PX4 disarms an armed vehicle that does not take off within COM_DISARM_PRFLT (10 s, sim time);
    # the key presses between the arm's result and the take-off are on wall time: 20 s at 3x (6.7 s
    # of wall time) was too short at load 12 (all three disarmed, take-off DENIED, 2026-12-25). This
    # test is about the console's flow, so the timeout is off (a negative value, as on PX4); the
    # auto-disarm itself is tested in tests/vehicles/test_commander.py
    cfg.vehicles = dataclasses.replace(cfg.vehicles, params=(("COM_DISARM_PRFLT", -1.0),))
    port = ProcessPort(in_lockstep(cfg, port_offset))  # what the CLI runs by default (--loop-in process)
    port.start()
    try:
        app = make_console(port, settings, oplog_path=run_dir / "operator.jsonl")
        async with app.run_test(size=(150, 46)) as pilot:
            await wait_for(pilot, lambda: isinstance(app.screen, ConsoleScreen), what="main screen")
            screen = app.screen
            await port.wait_ready(90.0)
            grid = screen.query_one(FleetGrid)
            await wait_for(pilot, lambda: len(grid.rows_shown) == 3, what="3 rows")
            await confirmed_actions(pilot, app, screen, (("ctrl+a", "arm_all", 20.0), ("ctrl+t", "takeoff_all", 60.0),
                                                         ("ctrl+s", "start_swarm", 30.0)))
            def members() -> bool:
                snap = port.latest()
                return snap.members.size == 3 and bool(snap.members.all())
            try:
                await wait_for(pilot, members, timeout_s=30.0, what="3 swarm members")
            except AssertionError:
                f = port.latest().fleet
                raise AssertionError(f"members {port.latest().members} link_ok {f.link_ok} aligned {f.aligned} "
                                     f"offboard {f.in_offboard} streaming {f.streaming} left {port.latest().left} "
                                     f"events {[str(e) for e in screen.port.drain_events()]}") from None
            await wait_for(pilot, lambda: all(r.cells[1].text == "OFFBOARD" for r in grid.rows_shown),
                           what="grid shows OFFBOARD")
            await pilot.press("minus")
            await wait_for(pilot, lambda: abs(port.latest().tuning.alpha - 4.9) < 1e-9, what="alpha 4.9 in the loop")
            await wait_for(pilot, lambda: np.linalg.norm(port.latest().fleet.vel_ned, axis=1).mean() > 1.0,
                           timeout_s=30.0, what="the swarm flying (mean speed > 1 m/s)")
            # sysid 2 leaves the swarm (through the loop's process) and rejoins it
            await pilot.press("j", "j", "i")
            await wait_for(pilot, lambda: "leave" in screen.last_result, what="leave ACK")
            assert screen.last_result["leave"].ok, screen.last_result["leave"].describe()
            def seen() -> str:
                snap = port.latest()
                return (f"excluded {snap.excluded} members {snap.members.tolist()} offboard "
                        f"{snap.fleet.in_offboard.tolist()} link_ok {snap.fleet.link_ok.tolist()} left {snap.left}")
            await wait_for(pilot, lambda: port.latest().excluded == (2,) and not port.latest().members[1]
                           and bool(port.latest().members[[0, 2]].all()), what="sysid 2 out of the swarm", state=seen)
            # the grid shows it when the screen has drawn that snapshot (its own refresh, a moment later)
            await wait_for(pilot, lambda: "leave swarm ✓" in grid.notes[2].plain and "out" in grid.notes[2].plain,
                           what="grid note: leave swarm ✓, out")
            await pilot.press("p")
            await wait_for(pilot, lambda: "rejoin" in screen.last_result, timeout_s=30.0, what="rejoin ACK")
            assert screen.last_result["rejoin"].ok, screen.last_result["rejoin"].describe()
            await wait_for(pilot, lambda: port.latest().excluded == () and bool(port.latest().members.all()),
                           timeout_s=20.0, what="sysid 2 back in the swarm")
            await pilot.press("g")  # keyboard operator: engage the left hand, in the loop's process
            await wait_for(pilot, lambda: port.source.last_pair is not None and port.source.last_pair.left.engaged,
                           what="left hand engaged")
            await pilot.press("ctrl+q")
            await wait_for(pilot, lambda: port.closed, timeout_s=60.0, what="console closed")
    finally:
        port.close(timeout_s=60.0)
    assert port.status == PortStatus.CLOSED
    assert port.quit_result is not None and port.quit_result.action == "land" and port.quit_result.ok
    assert port._proc.exitcode == 0  # the loop's process ended
    # and the vehicles' processes too (the launcher and its workers)
    assert _processes_with(f"--port-offset {port_offset} ") == []
    assert _processes_with(f'"port_offset": {port_offset},') == []
    log = (run_dir / "operator.jsonl").read_text()
    assert '"verb":"start_swarm"' in log and "α 5 → 4.9" in log
