"""The console against the real loop (a Gcs on its own thread): the α keys change the tuning
the loop ticks with, and the run-time threads and files are left clean."""

from __future__ import annotations

from pathlib import Path

from console_fakes import wait_for

from gcs.console import make_console
from gcs.console.port import GcsPort
from gcs.console.port_api import PortStatus
from gcs.console.port_config import GcsPortConfig
from gcs.console.screens import ConsoleScreen
from gcs.loop import GcsConfig, LinkConfig
from gcs.loop.runner import LoopConfig
from gcs.types import CouzinParams, Environment, Tuning

async def test_alpha_keys_change_the_tuning_the_loop_uses(tmp_path: Path, port_offset: int) -> None:
    cfg = GcsPortConfig(
        gcs=GcsConfig(link=LinkConfig(host="127.0.0.1", port_offset=port_offset),
                      loop=LoopConfig(log_path=tmp_path / "ticks.jsonl")),
        params=CouzinParams(), environment=Environment(), tuning=Tuning(5.0, 1.0, 0.5), run_dir=tmp_path)
    port = GcsPort(cfg)
    port.start()
    try:
        await port.wait_ready(30.0)
        app = make_console(port, oplog_path=tmp_path / "operator.jsonl")
        async with app.run_test(size=(140, 44)) as pilot:
            await wait_for(pilot, lambda: isinstance(app.screen, ConsoleScreen), what="main screen")
            await wait_for(pilot, lambda: port.latest() is not None, what="first tick")
            before = port.latest().tick
            assert port.latest().tuning.alpha == 5.0
            await pilot.press("equals_sign", "equals_sign", "plus")  # +0.1 +0.1 +1
            # the loop's own snapshot says which tuning it ticked with
            await wait_for(pilot, lambda: abs(port.latest().tuning.alpha - 6.2) < 1e-9,
                           what="the loop ticking with alpha 6.2")
            assert port.latest().tick > before
            screen = app.screen
            await wait_for(pilot, lambda: screen.applied_tick is not None and not screen.pending, what="applied")
            await pilot.press("4")  # preset stiff: K = 2 I
            await wait_for(pilot, lambda: port.latest().tuning.K[0, 0] == 2.0, what="K from the preset")
            # the bound is a field like any other: select it and step it up from "off"
            from gcs.console.tuning_edit import FIELDS

            screen.editor.selected = next(i for i, f in enumerate(FIELDS) if f.key == "u_max")
            await pilot.press("right")
            await wait_for(pilot, lambda: port.latest().tuning.u_max == 0.05, what="u_max in the loop")
            await pilot.press("ctrl+q")
            await wait_for(pilot, lambda: port.closed, timeout_s=30.0, what="port closed")
    finally:
        port.close()
    assert port.status == PortStatus.CLOSED and not port._thread.is_alive()
    # the tick log shows the change at the tick the loop took it
    import json

    lines = [json.loads(line) for line in (tmp_path / "ticks.jsonl").read_text().splitlines()]
    alphas = [line["tuning"]["alpha"] for line in lines]
    assert alphas[0] == 5.0 and 6.2 in alphas
    assert lines[0]["tuning"]["u_max"] is None and lines[-1]["tuning"]["u_max"] == 0.05
    # each change is a "tuning" event in the tick log, naming the keys that moved
    changes = [json.loads(e["detail"]) for line in lines for e in line["events"] if e["kind"] == "tuning"]
    assert {"alpha": [5.2, 6.2]} in changes and {"u_max": [None, 0.05]} in changes
    assert any(set(c) == {"K", "B"} for c in changes)


async def test_a_loop_that_cannot_start_says_why(tmp_path: Path, port_offset: int) -> None:
    import socket

    offset = port_offset
    blocker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    blocker.bind(("127.0.0.1", 14540 + offset))  # the link's first API port is taken
    try:
        cfg = GcsPortConfig(gcs=GcsConfig(link=LinkConfig(host="127.0.0.1", port_offset=offset)),
                            params=CouzinParams(), environment=Environment(), tuning=Tuning(5.0), run_dir=tmp_path)
        port = GcsPort(cfg)
        port.start()
        try:
            app = make_console(port)
            async with app.run_test(size=(140, 44)) as pilot:
                await wait_for(pilot, lambda: port.status == PortStatus.FAILED, what="failed status")
                status = app.screen.query_one("#status")
                await wait_for(pilot, lambda: "failed" in str(status.render()), what="status line")
                assert f"{14540 + offset}" in port.status_detail
                await pilot.press("ctrl+l")  # an action (land all) on a failed loop is refused, not crashed on
                await wait_for(pilot, lambda: "not ready" in str(app.screen.query_one("#actions").render()),
                               what="refusal shown")
        finally:
            port.close()
    finally:
        blocker.close()
    assert not port._thread.is_alive()
