"""Pilot tests: selecting a vehicle in the fleet grid, its one-vehicle actions and their ACKs,
the confirmations of fleet-wide actions, Caps Lock, the footer and the keymap file."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import pytest
from console_fakes import FakePort, make_fleet, make_snapshot, wait_for
from textual.command import CommandPalette
from textual.widgets import Input, OptionList
from textual.widgets._footer import FooterKey

from apps import console as cli
from gcs.console import make_console
from gcs.console.keymap import KEYS
from gcs.console.keys_doc import BEGIN, END, keys_table
from gcs.console.keymap_file import KeymapError, load_keymap, resolve_keymap, validate_keymap
from gcs.console.screens import ConfirmAction, ConsoleScreen, HelpScreen, KillConfirm
from gcs.console.widgets import FleetGrid
from gcs.loop import ActionRow, GroupResult

ROOT = Path(__file__).resolve().parents[2]


def _main(app) -> ConsoleScreen:
    screen = app.screen_stack[1] if len(app.screen_stack) > 1 else app.screen
    assert isinstance(screen, ConsoleScreen)
    return screen


async def _started(app, pilot) -> FleetGrid:
    await wait_for(pilot, lambda: isinstance(app.screen, ConsoleScreen), what="main screen")
    grid = app.screen.query_one(FleetGrid)
    await wait_for(pilot, lambda: len(grid.rows_shown) > 0, what="grid rows")
    return grid


def _answers(verb: str, kwargs: dict) -> GroupResult:
    """hold is denied, RTL times out, everything else is accepted."""
    sysids = kwargs.get("sysids", [1, 2, 3, 4])
    if verb == "hold_all":
        return GroupResult(verb, tuple(ActionRow(s, False, "rejected", "DENIED", 1) for s in sysids))
    if verb == "rtl_all":
        return GroupResult(verb, tuple(ActionRow(s, False, "timeout", "", 3) for s in sysids))
    return GroupResult(verb, tuple(ActionRow(s, True, "accepted", "", 1) for s in sysids))


async def test_selection_by_keys_and_mouse_follows_the_vehicle_not_the_row() -> None:
    port = FakePort(make_snapshot(make_fleet(5), tick=1))
    app = make_console(port)
    async with app.run_test(size=(150, 46)) as pilot:
        grid = await _started(app, pilot)
        assert grid.selected is None
        await pilot.press("j")  # from anywhere: the first row
        assert grid.selected == 1
        await pilot.press("j", "j", "k")
        assert grid.selected == 2
        await pilot.press("J")  # Caps Lock on: the same key
        assert grid.selected == 3
        # ↑ ↓ select tuning fields until the grid has focus
        field = _main(app).editor.field.key
        await pilot.press("down")
        assert grid.selected == 3 and _main(app).editor.field.key != field
        # a click on the row of sysid 5 selects it and focuses the grid; then ↑ ↓ move the selection
        body = grid.query_one("#grid-body")
        await pilot.click(body, offset=(6, 4))
        assert grid.selected == 5 and app.focused is grid
        field = _main(app).editor.field.key
        await pilot.press("up", "up")
        assert grid.selected == 3 and _main(app).editor.field.key == field
        await pilot.press("escape")  # ↑ ↓ back to the tuning panel
        assert app.focused is None
        await pilot.press("tab")  # or tab to the grid
        assert app.focused is grid
        await pilot.press("escape")
        # the fleet changes (sysid 2 lost) and the grid sorts worst first: still sysid 3
        port.snap = make_snapshot(make_fleet(5, lost=(2,)), tick=2)
        await pilot.press("o")
        await wait_for(pilot, lambda: grid.rows_shown[0].sysid == 2, what="worst first")
        assert grid.selected == 3
        assert "▶" in str(grid.query_one("#grid-body").render()).splitlines()[2]  # sysid 3 is the third row now
        assert "sysid 3" in str(grid.border_subtitle)


async def test_selection_scrolls_into_view_and_a_click_on_a_scrolled_grid_picks_its_row() -> None:
    from textual.containers import VerticalScroll

    port = FakePort(make_snapshot(make_fleet(64)))
    app = make_console(port)
    async with app.run_test(size=(160, 50)) as pilot:
        grid = await _started(app, pilot)
        await pilot.press("k")  # from no selection: the last row, scrolled into view
        scroll = grid.query_one(VerticalScroll)
        await wait_for(pilot, lambda: scroll.scroll_y > 0, what="scrolled")
        assert grid.selected == 64 and scroll.scroll_y + scroll.size.height >= 64
        await pilot.click(scroll, offset=(6, 0))  # the first row on screen
        assert grid.selected == int(scroll.scroll_y) + 1


@pytest.mark.parametrize(("key", "verb", "shown"), [
    ("l", "land_all", "land ✓ accepted"),
    ("h", "hold_all", "hold ✗ denied"),
    ("n", "rtl_all", "RTL ✗ timeout (3 tries)"),
    ("i", "leave_swarm", "leave swarm ✓ accepted"),
    ("p", "rejoin_swarm", "rejoin swarm ✓ accepted"),
    ("L", "land_all", "land ✓ accepted"),  # Caps Lock: the same action
])
async def test_each_vehicle_action_goes_to_the_selected_vehicle_with_its_ack(key: str, verb: str, shown: str) -> None:
    port = FakePort(make_snapshot(make_fleet(4)), act_result=_answers)
    app = make_console(port)
    async with app.run_test(size=(150, 46)) as pilot:
        grid = await _started(app, pilot)
        await pilot.press(key)  # nothing selected: nothing sent
        await pilot.pause()
        assert port.actions == []
        assert "select a vehicle first" in str(app.screen.query_one("#actions").render())
        await pilot.press("j", "j", "j", key)  # sysid 3
        await wait_for(pilot, lambda: port.actions != [], what="action sent")
        assert port.actions == [(verb, {"sysids": [3]})]
        await wait_for(pilot, lambda: 3 in grid.notes and "…" not in grid.notes[3].plain, what="ACK shown")
        assert shown in grid.notes[3].plain and set(grid.notes) == {3}  # next to that vehicle only
        assert shown in str(grid.border_subtitle)  # and under the grid, for narrow screens
        assert shown.split(" ✓")[0].split(" ✗")[0] in str(grid.query_one("#grid-body").render()).splitlines()[2]
        assert f"sysid 3 {shown.replace(' ✓', ': ✓').replace(' ✗', ': ✗')}" in str(app.screen.query_one("#actions").render())


async def test_kill_one_vehicle_needs_its_sysid_or_the_word() -> None:
    port = FakePort(make_snapshot(make_fleet(4)))
    app = make_console(port)
    async with app.run_test(size=(150, 46)) as pilot:
        await _started(app, pilot)
        await pilot.press("j", "j")  # sysid 2
        for typed in ("3", "kil", ""):  # another vehicle's sysid, a short word, nothing
            await pilot.press("ctrl+x")
            await wait_for(pilot, lambda: isinstance(app.screen, KillConfirm), what="kill dialog")
            assert "sysid 2" in str(app.screen.query_one("Label").render())
            app.screen.query_one(Input).value = typed
            await pilot.press("enter")
            await wait_for(pilot, lambda: isinstance(app.screen, ConsoleScreen), what="dialog closed")
        await pilot.press("ctrl+x")
        await wait_for(pilot, lambda: isinstance(app.screen, KillConfirm), what="kill dialog")
        await pilot.press("escape")
        await wait_for(pilot, lambda: isinstance(app.screen, ConsoleScreen), what="dialog closed")
        await pilot.pause()
        assert port.actions == []
        for n, typed in enumerate(("2", "Kill")):
            await pilot.press("ctrl+x")
            await wait_for(pilot, lambda: isinstance(app.screen, KillConfirm), what="kill dialog")
            app.screen.query_one(Input).value = typed
            await pilot.press("enter")
            await wait_for(pilot, lambda n=n: len(port.actions) == n + 1, what="kill sent")
        assert port.actions == [("kill_all", {"confirm": True, "sysids": [2]})] * 2


@pytest.mark.parametrize(("key", "verb"), [("ctrl+a", "arm_all"), ("ctrl+t", "takeoff_all"),
                                           ("ctrl+s", "start_swarm"), ("ctrl+r", "rtl_all")])
async def test_fleet_actions_ask_first_cancel_sends_nothing(key: str, verb: str) -> None:
    snap = dataclasses.replace(make_snapshot(make_fleet(4)), excluded=(2,))
    port = FakePort(snap)
    app = make_console(port)
    async with app.run_test(size=(150, 46)) as pilot:
        grid = await _started(app, pilot)
        assert grid.notes[2].plain.startswith("out")  # excluded: marked in the grid
        for cancel in ("n", "escape", "N"):
            await pilot.press(key)
            await wait_for(pilot, lambda: isinstance(app.screen, ConfirmAction), what="y/n dialog")
            detail = str(app.screen.query_one("#detail").render())
            if verb in ("arm_all", "takeoff_all", "start_swarm"):
                assert "3 vehicles: sysid 1, 3, 4" in detail and "left out" in detail and "2" in detail
            else:
                assert "4 vehicles" in detail
            await pilot.press(cancel)
            await wait_for(pilot, lambda: isinstance(app.screen, ConsoleScreen), what="dialog closed")
        await pilot.pause()
        assert port.actions == []
        assert "cancelled: nothing sent" in str(app.screen.query_one("#actions").render())
        await pilot.press(key)
        await wait_for(pilot, lambda: isinstance(app.screen, ConfirmAction), what="y/n dialog")
        await pilot.press("Y")  # Caps Lock on
        await wait_for(pilot, lambda: port.actions != [], what="sent")
        assert [v for v, _ in port.actions] == [verb]


async def test_the_command_palette_runs_actions_with_their_confirmation() -> None:
    port = FakePort(make_snapshot(make_fleet(4)))
    app = make_console(port)
    async with app.run_test(size=(150, 46)) as pilot:
        await _started(app, pilot)
        await pilot.press("ctrl+p")
        await wait_for(pilot, lambda: isinstance(app.screen, CommandPalette), what="palette")
        await pilot.press(*"arm all")
        results = app.screen.query_one(OptionList)
        await wait_for(pilot, lambda: results.option_count > 0 and "arm all" in str(results.get_option_at_index(0).prompt),
                       what="arm all found")
        await pilot.press("down", "enter")
        await wait_for(pilot, lambda: isinstance(app.screen, ConfirmAction), what="arm: y/n")
        await pilot.press("y")
        await wait_for(pilot, lambda: port.actions != [], what="arm sent")
        assert port.actions == [("arm_all", {})]


async def test_caps_lock_keeps_letters_away_from_fleet_actions() -> None:
    """With Caps Lock on, A T S R H L K used to arm, take off, start, RTL, hold, land and kill
    the whole fleet. Now upper case is the same key as lower case: none of them is fleet-wide."""
    port = FakePort(make_snapshot(make_fleet(4)))
    app = make_console(port)
    async with app.run_test(size=(150, 46)) as pilot:
        await _started(app, pilot)
        await pilot.press("A", "T", "S", "R", "H", "L", "K")  # no vehicle selected: vehicle keys refuse
        await pilot.pause()
        assert port.actions == [] and isinstance(app.screen, ConsoleScreen)


async def test_footer_shows_the_main_keys() -> None:
    port = FakePort(make_snapshot(make_fleet(4)))
    app = make_console(port)
    async with app.run_test(size=(120, 40)) as pilot:  # the narrowest layout we test: all of them fit
        await _started(app, pilot)
        await wait_for(pilot, lambda: len(app.screen.query(FooterKey)) > 5, what="footer keys")
        keys = sorted(app.screen.query(FooterKey), key=lambda k: k.region.x)
        for a, b in zip(keys, keys[1:], strict=False):
            assert a.region.right <= b.region.x and b.region.right <= 120, (a.description, b.description)
        shown = {(k.key_display, k.description) for k in app.screen.query(FooterKey)}
        described = {d for _, d in shown}
        assert {"select", "land", "hold", "RTL", "leave", "rejoin", "kill", "arm all", "take off", "start",
                "RTL all", "help"} <= described, shown
        assert ("^a", "arm all") in shown or ("ctrl+a", "arm all") in shown, shown


async def test_a_keymap_remaps_bindings_by_id(tmp_path: Path) -> None:
    path = tmp_path / "keymap.toml"
    path.write_text('[keys]\nvehicle-land = "x"\nfleet-arm = "f2"\nvehicle-kill = "ctrl+y"\n')
    keymap = load_keymap(path)
    assert keymap["vehicle-land"] == "x,X"  # a letter in both cases: Caps Lock changes nothing
    _, settings, _ = cli.build(_parse("--keymap", str(path), "--operator", "none", "--out", str(tmp_path / "run")))
    assert dict(settings.keymap) == keymap and settings.keymap_file == str(path)
    port = FakePort(make_snapshot(make_fleet(4)))
    app = make_console(port, settings)
    async with app.run_test(size=(150, 46)) as pilot:
        await _started(app, pilot)
        log = "\n".join(str(line.text) for line in app.screen.query_one("#log").lines)
        assert f"keys: 3 remapped by {path}" in log
        await pilot.press("j", "l", "ctrl+a", "ctrl+x")  # the old keys do nothing now
        await pilot.pause()
        assert port.actions == [] and isinstance(app.screen, ConsoleScreen)
        await pilot.press("x", "X")
        await wait_for(pilot, lambda: port.actions == [("land_all", {"sysids": [1]})] * 2, what="land on x and X")
        await pilot.press("f2")
        await wait_for(pilot, lambda: isinstance(app.screen, ConfirmAction), what="arm on f2")
        await pilot.press("y")
        await wait_for(pilot, lambda: len(port.actions) == 3 and port.actions[2][0] == "arm_all", what="arm sent")
        await pilot.press("ctrl+y")
        await wait_for(pilot, lambda: isinstance(app.screen, KillConfirm), what="kill on ctrl+y")
        await pilot.press("escape")
        await pilot.press("question_mark")  # the help shows the keys in use
        await wait_for(pilot, lambda: isinstance(app.screen, HelpScreen), what="help")
        from rich.console import Console

        from gcs.console.screens.help import help_table
        console = Console(width=120, record=True)
        console.print(help_table(app.keymap))
        text = console.export_text()
        assert any(line.split()[:1] == ["x"] and "land the selected vehicle" in line for line in text.splitlines())


def _parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    cli.add_arguments(parser)
    return parser.parse_args(["--embedded", "2", "--model", "point", *argv])


@pytest.mark.parametrize(("content", "says"), [
    ('[keys]\nvehicle-lnd = "x"\n', "keys.vehicle-lnd: unknown binding id (did you mean vehicle-land?)"),
    ('[keys]\nfleet-arm = 3\n', "keys.fleet-arm: expected a string"),
    ('[keys]\nfleet-arm = "ctrl+zz"\n', "keys.fleet-arm: 'ctrl+zz' is not a key name"),
    ('[keys]\nvehicle-land = "j"\n', "keys.vehicle-land: 'j' is also bound to vehicle-next"),
    ('[keyz]\nfleet-arm = "f2"\n', "keyz: unknown; expected only a [keys] table"),
    ('[keys\n', "not valid TOML"),
])
def test_a_bad_keymap_file_is_one_line_and_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                  content: str, says: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(content)
    assert cli.run(_parse("--keymap", str(path), "--out", str(tmp_path / "run"))) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(path) in err and says in err, err
    assert not (tmp_path / "run").exists()  # nothing started, nothing written


def test_keymap_default_location_and_missing_file(tmp_path: Path) -> None:
    assert resolve_keymap(None, {"XDG_CONFIG_HOME": str(tmp_path)}) == ({}, None)
    (tmp_path / "swarmgcs").mkdir()
    (tmp_path / "swarmgcs" / "keymap.toml").write_text('[keys]\nfleet-land = "f9"\n')
    keymap, where = resolve_keymap(None, {"XDG_CONFIG_HOME": str(tmp_path)})
    assert keymap == {"fleet-land": "f9"} and where == tmp_path / "swarmgcs" / "keymap.toml"
    assert resolve_keymap(None, {"HOME": str(tmp_path / "home")}) == ({}, None)
    with pytest.raises(KeymapError, match="no such keymap file"):
        resolve_keymap(tmp_path / "nope.toml")


def test_default_keys_do_one_thing_each_and_swaps_are_allowed() -> None:
    assert validate_keymap({}, "defaults") == {}
    assert len({k.id for k in KEYS}) == len(KEYS)
    validate_keymap({"vehicle-land": "ctrl+x", "vehicle-kill": "l"}, "swap")  # a swap is no clash
    with pytest.raises(KeymapError, match="'L' is also bound to vehicle-land"):  # l means l and L
        validate_keymap({"vehicle-kill": "L"}, "caps")


def test_docs_keys_table_is_current() -> None:
    text = (ROOT / "docs" / "console.md").read_text()
    embedded = text.split(BEGIN, 1)[1].split(END, 1)[0].strip()
    assert embedded == keys_table(), "docs/console.md is stale: regenerate with python -m gcs.console.keys_doc"


@pytest.mark.parametrize(("row", "text"), [
    (ActionRow(1, True, "accepted", "", 1), "accepted"),
    (ActionRow(1, True, "confirmed", "", 1), "confirmed"),
    (ActionRow(1, False, "rejected", "DENIED", 1), "denied"),
    (ActionRow(1, False, "rejected", "TEMPORARILY_REJECTED", 1), "temp. rejected"),
    (ActionRow(1, False, "timeout", "", 3), "timeout (3 tries)"),
    (ActionRow(1, False, "not_sent", "lost", 0), "not sent"),
    (ActionRow(1, False, "preflight", "NAV_DLL_ACT 0", 0), "preflight"),
])
def test_ack_text(row: ActionRow, text: str) -> None:
    from gcs.console.verbs import ack_text
    assert ack_text(row) == text


def test_typed_kill_words() -> None:
    from gcs.console.verbs import is_typed_kill
    assert is_typed_kill("KILL", None) and not is_typed_kill("kill", None)  # the fleet: the word, as shown
    assert is_typed_kill(" 7 ", 7) and is_typed_kill("KiLL", 7)
    assert not is_typed_kill("17", 7) and not is_typed_kill("", 7) and not is_typed_kill("kil", 7)
