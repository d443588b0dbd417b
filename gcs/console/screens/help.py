"""The help screen: every key, generated from ``keymap.KEYS`` (with the keymap file's remaps)."""

from __future__ import annotations

from collections.abc import Mapping

from rich.table import Table
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import VerticalScroll
from textual.screen import ModalScreen
from textual.widgets import Static

from ..keymap import GROUPS, KEYS, shown


def help_table(keymap: Mapping[str, str] | None = None) -> Table:
    keymap = keymap or {}
    table = Table(show_header=False, box=None, padding=(0, 1))
    table.add_column(style="bold cyan", no_wrap=True)
    table.add_column()
    for group in GROUPS:
        table.add_row(f"[bold underline]{group}[/]", "")
        for k in KEYS:
            if k.group == group:
                table.add_row(shown(keymap.get(k.id, k.keys)), k.help)
        table.add_row("", "")
    return table


class HelpScreen(ModalScreen[None]):
    DEFAULT_CSS = """
    HelpScreen { align: center middle; }
    HelpScreen > VerticalScroll { width: 80; height: 90%; border: thick $accent; background: $surface; }
    """
    BINDINGS = [Binding("escape,question_mark,f1,q,Q", "close", "close")]

    def __init__(self, keymap: Mapping[str, str] | None = None) -> None:
        super().__init__()
        self.keymap = keymap or {}

    def compose(self) -> ComposeResult:
        with VerticalScroll():
            yield Static(help_table(self.keymap), id="help-text")
            yield Static("escape closes this help.  Quit policy: see docs/console.md.")

    def on_mount(self) -> None:
        self.query_one(VerticalScroll).border_title = "keys"

    def action_close(self) -> None:
        self.dismiss(None)
