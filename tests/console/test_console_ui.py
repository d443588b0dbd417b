"""Pilot tests of the console against a fake LoopPort with frozen snapshots."""

from __future__ import annotations

import os
from pathlib import Path

from console_fakes import FakePort, make_fleet, make_snapshot, wait_for
from textual.widgets import Input, Label

from gcs.console import ConsoleSettings, make_console
from gcs.console.keymap import KEYS
from gcs.console.model import Severity
from gcs.console.screens import ConfirmAction, ConsoleScreen, HelpScreen, KillConfirm, ValuePrompt
from gcs.console.widgets import FleetGrid, MapPanel, SwarmPanel

SHOTS = Path(os.environ.get("CONSOLE_SHOTS", "/tmp/swarmgcs-console-shots"))


def _screen(app) -> ConsoleScreen:
    screen = app.get_screen_stack()[1] if len(app.screen_stack) > 1 else app.screen  # the main screen
    assert isinstance(screen, ConsoleScreen)
    return screen


async def test_alpha_keys_send_stepped_tuning(tmp_path: Path) -> None:
    port = FakePort(make_snapshot(make_fleet(4)))
    app = make_console(port, oplog_path=tmp_path / "operator.jsonl")
    async with app.run_test(size=(140, 44)) as pilot:
        await wait_for(pilot, lambda: isinstance(app.screen, ConsoleScreen), what="main screen")
        await pilot.press("equals_sign", "equals_sign", "plus", "minus")
        await pilot.pause()
        assert [round(t.alpha, 6) for t in port.tunings] == [5.1, 5.2, 6.2, 6.1]
        await pilot.press("u")  # undo the last step
        await pilot.pause()
        assert round(port.tunings[-1].alpha, 6) == 6.2
    lines = (tmp_path / "operator.jsonl").read_text().splitlines()
    assert len(lines) == 5 and '"kind":"tuning"' in lines[0] and '"t_s":100.0' in lines[0]


async def test_typed_invalid_values_are_refused() -> None:
    port = FakePort(make_snapshot(make_fleet(4)))
    app = make_console(port)
    async with app.run_test(size=(140, 44)) as pilot:
        await wait_for(pilot, lambda: isinstance(app.screen, ConsoleScreen), what="main screen")
        await pilot.press("enter")  # alpha is selected first
        await wait_for(pilot, lambda: isinstance(app.screen, ValuePrompt), what="value prompt")
        for bad, why in (("-3", "out of range"), ("abc", "not a number"), ("nan", "finite")):
            app.screen.query_one(Input).value = bad
            await pilot.press("enter")
            await pilot.pause()
            assert isinstance(app.screen, ValuePrompt), f"{bad!r} closed the prompt"
            assert why in str(app.screen.query_one("#error", Label).render())
        assert port.tunings == []  # nothing reached the loop
        app.screen.query_one(Input).value = "2.5"
        await pilot.press("enter")
        await wait_for(pilot, lambda: isinstance(app.screen, ConsoleScreen), what="prompt closed")
        assert [t.alpha for t in port.tunings] == [2.5]
        # stepping below a field's minimum is refused the same way
        await pilot.press("up")  # wraps to the last field: speed
        await pilot.press("left_curly_bracket", "left_curly_bracket", "left_curly_bracket", "left_curly_bracket")
        await pilot.pause()
        assert [p.speed_m_s for p in port.params_sent] == [2.0, 1.0, 0.0]
        assert "refused" in str(_screen(app).message)


async def test_kill_needs_the_typed_word() -> None:
    port = FakePort(make_snapshot(make_fleet(4)))
    app = make_console(port)
    async with app.run_test(size=(140, 44)) as pilot:
        await wait_for(pilot, lambda: isinstance(app.screen, ConsoleScreen), what="main screen")
        await pilot.press("ctrl+k")
        await wait_for(pilot, lambda: isinstance(app.screen, KillConfirm), what="kill dialog")
        await pilot.press("k", "i", "l", "enter")  # lower case, short: not the word
        await wait_for(pilot, lambda: isinstance(app.screen, ConsoleScreen), what="dialog closed")
        await pilot.press("ctrl+k")
        await wait_for(pilot, lambda: isinstance(app.screen, KillConfirm), what="kill dialog")
        await pilot.press("escape")
        await wait_for(pilot, lambda: isinstance(app.screen, ConsoleScreen), what="dialog closed")
        await pilot.pause()
        assert port.actions == []  # nothing was sent
        await pilot.press("ctrl+k")
        await wait_for(pilot, lambda: isinstance(app.screen, KillConfirm), what="kill dialog")
        await pilot.press("K", "I", "L", "L", "enter")
        await wait_for(pilot, lambda: port.actions != [], what="kill sent")
        assert port.actions == [("kill_all", {"confirm": True})]
        await wait_for(pilot, lambda: "kill_all" in _screen(app).last_result, what="kill result shown")


async def test_group_actions_show_per_vehicle_results() -> None:
    from gcs.loop import ActionRow, GroupResult

    def result(verb: str, kwargs: dict) -> GroupResult:
        return GroupResult(verb, (ActionRow(1, True, "accepted"), ActionRow(2, False, "timeout", "no ACK", 3)))

    port = FakePort(make_snapshot(make_fleet(2)), act_result=result)
    app = make_console(port, ConsoleSettings(takeoff_alt_m=7.0))
    async with app.run_test(size=(140, 44)) as pilot:
        await wait_for(pilot, lambda: isinstance(app.screen, ConsoleScreen), what="main screen")
        for key in ("ctrl+a", "ctrl+t"):  # each asks first
            await pilot.press(key)
            await wait_for(pilot, lambda: isinstance(app.screen, ConfirmAction), what="y/n dialog")
            await pilot.press("y")
            await wait_for(pilot, lambda: isinstance(app.screen, ConsoleScreen), what="dialog closed")
        await wait_for(pilot, lambda: len(_screen(app).last_result) == 2, what="two results")
        assert port.actions == [("arm_all", {}), ("takeoff_all", {"alt_m": 7.0, "separation_m": 1.0})]
        shown = str(app.screen.query_one("#actions").render())
        assert "1/2 ok" in shown and "2:✗ timeout (3 tries)" in shown
        notes = app.screen.query_one(FleetGrid).notes  # and next to each vehicle
        assert "take off all ✓" in notes[1].plain and "take off all ✗ timeout" in notes[2].plain


async def test_grid_reflects_a_vehicle_going_lost() -> None:
    port = FakePort(make_snapshot(make_fleet(3), tick=10))
    app = make_console(port)
    async with app.run_test(size=(140, 44)) as pilot:
        await wait_for(pilot, lambda: isinstance(app.screen, ConsoleScreen), what="main screen")
        grid = app.screen.query_one(FleetGrid)
        await wait_for(pilot, lambda: len(grid.rows_shown) == 3, what="three rows")
        assert all(r.severity == Severity.OK for r in grid.rows_shown)
        port.snap = make_snapshot(make_fleet(3, lost=(2,)), tick=11)
        await wait_for(pilot, lambda: grid.rows_shown[1].cells[1].text.startswith("LOST"), what="sysid 2 lost")
        row = grid.rows_shown[1]
        assert row.sysid == 2 and row.severity == Severity.FATAL  # lost while in the air
        assert row.cells[4].text == "3.0"  # heartbeat age
        assert "fatal 1" in str(grid.border_title)
        await pilot.press("o")  # worst first
        await pilot.pause()
        assert grid.rows_shown[0].sysid == 2


async def test_layout_with_16_and_64_vehicles() -> None:
    SHOTS.mkdir(parents=True, exist_ok=True)
    for n, size in ((16, (120, 40)), (64, (160, 50))):
        port = FakePort(make_snapshot(make_fleet(n, lost=(5,), battery_pct=25.0)))
        app = make_console(port)
        async with app.run_test(size=size) as pilot:
            await wait_for(pilot, lambda a=app: isinstance(a.screen, ConsoleScreen), what="main screen")
            grid = app.screen.query_one(FleetGrid)
            await wait_for(pilot, lambda g=grid, k=n: len(g.rows_shown) == k, what=f"{n} rows")
            screen_region = app.screen.region
            for wid in ("#grid", "#map", "#swarm", "#tuning", "#influence", "#actions", "#log"):
                region = app.screen.query_one(wid).region
                assert region.height >= 3 and region.width >= 20, (n, wid, region)
                assert screen_region.contains_region(region), (n, wid, region)
            assert f"{n} vehicles" in str(grid.border_title) and "warn" in str(grid.border_title)
            assert grid.row_texts()[0][:4] == ["1", "OFFBOARD", "yes", "air"]
            text = str(app.screen.query_one(SwarmPanel).query_one("#swarm-text").render())
            assert "p_group 0.97" in text and "OFFBOARD" in text
            drawn = str(app.screen.query_one(MapPanel).render())
            # the automatic zoom shows the wall 40 m ahead, so agents 5 m apart share cells: an
            # arrow where one is alone, a count where several are
            assert "↑" in drawn or any(ch.isdigit() for ch in drawn)
            assert app.screen.query_one(MapPanel).view.m_per_dot >= 1.0
            app.save_screenshot(str(SHOTS / f"console-{n}.svg"))


async def test_help_lists_every_key() -> None:
    port = FakePort(make_snapshot(make_fleet(2)))
    app = make_console(port)
    async with app.run_test(size=(140, 60)) as pilot:
        await wait_for(pilot, lambda: isinstance(app.screen, ConsoleScreen), what="main screen")
        await pilot.press("question_mark")
        await wait_for(pilot, lambda: isinstance(app.screen, HelpScreen), what="help")
        from rich.console import Console

        from gcs.console.screens.help import help_table

        console = Console(width=120, record=True)
        console.print(help_table())
        text = console.export_text()
        for k in KEYS:
            assert k.help in text, k
        bound = {b.id for cls in (ConsoleScreen, FleetGrid, type(app)) for b in cls.BINDINGS}
        assert {k.id for k in KEYS} == bound
        await pilot.press("escape")
        await wait_for(pilot, lambda: isinstance(app.screen, ConsoleScreen), what="help closed")


async def test_keyboard_operator_keys_move_the_hands(tmp_path) -> None:
    import json

    from console_fakes import CANYON

    from gcs.console.port_config import SourceTap
    from vr_input import make_source

    kb = make_source({"kind": "keyboard"}, environment=CANYON, seed=0)
    port = FakePort(make_snapshot(make_fleet(4)), source=SourceTap(kb, "keyboard"))
    app = make_console(port, oplog_path=tmp_path / "operator.jsonl")
    async with app.run_test(size=(140, 44)) as pilot:
        await wait_for(pilot, lambda: isinstance(app.screen, ConsoleScreen), what="main screen")
        p0, _, engaged0 = kb.hand_state("left")
        await pilot.press("w", "w", "d", "g")
        await pilot.pause()
        p1, _, engaged1 = kb.hand_state("left")
        assert not engaged0 and engaged1
        assert abs(p1 - p0).sum() > 0.1  # 3 steps of 5 cm
        await pilot.press("v", "g")  # the right hand now
        await pilot.pause()
        assert kb.hand_state("right")[2]
    # every hand key is in the operator log, in order (a flight's keys side file)
    app.oplog.close()
    hands = [json.loads(line) for line in (tmp_path / "operator.jsonl").read_text().splitlines()]
    hands = [(h["verb"], h["hand"]) for h in hands if h["kind"] == "hand"]
    assert hands == [("move", "left")] * 3 + [("toggle", "left"), ("select", "right"), ("toggle", "right")]
