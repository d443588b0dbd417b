"""Modal dialogs: type a value; y/n for a fleet-wide action; type the word (or the sysid) to kill."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import Input, Label

from ..verbs import KILL_WORD, is_typed_kill


class ValuePrompt(ModalScreen[Any]):
    """Ask for a value (a number, a target, a group name); ``check`` returns it or raises
    ValueError with a message to refuse it (the prompt stays open and shows why). Escape cancels
    (None)."""

    DEFAULT_CSS = """
    ValuePrompt { align: center middle; }
    ValuePrompt > Vertical { width: 60; height: auto; border: thick $accent; background: $surface; padding: 1; }
    ValuePrompt #error { color: $error; }
    """
    BINDINGS = [Binding("escape", "cancel", "cancel")]

    def __init__(self, title: str, current: str, check: Callable[[str], Any]) -> None:
        super().__init__()
        self.title_text = title
        self.current = current
        self.check = check

    def compose(self) -> ComposeResult:
        with Vertical():
            yield Label(self.title_text)
            yield Input(value=self.current, id="value")
            yield Label("", id="error")

    def on_mount(self) -> None:
        self.query_one(Input).focus()

    def on_input_submitted(self, event: Input.Submitted) -> None:
        event.stop()
        try:
            value = self.check(event.value)
        except ValueError as exc:
            self.query_one("#error", Label).update(f"refused: {exc}")
            self.app.bell()
            return
        self.dismiss(value)

    def action_cancel(self) -> None:
        self.dismiss(None)


class ConfirmAction(ModalScreen[bool]):
    """Yes or no before a fleet-wide action: y confirms; n or escape cancels (either case: Caps
    Lock changes nothing)."""

    DEFAULT_CSS = """
    ConfirmAction { align: center middle; }
    ConfirmAction > Vertical { width: 72; height: auto; border: thick $warning; background: $surface; padding: 1; }
    ConfirmAction #question { text-style: bold; }
    """
    BINDINGS = [Binding("y,Y", "answer(True)", "yes"), Binding("n,N,escape", "answer(False)", "no")]

    def __init__(self, question: str, detail: str) -> None:
        super().__init__()
        self.question = question
        self.detail = detail

    def compose(self) -> ComposeResult:
        with Vertical():
            yield Label(self.question, id="question")
            yield Label(self.detail, id="detail")
            yield Label("y: yes    n or escape: no")

    def action_answer(self, yes: bool) -> None:
        self.dismiss(yes)


class KillConfirm(ModalScreen[bool]):
    """Kill stops the motors: the vehicles fall. Only the typed word confirms it: KILL for the
    whole fleet; for one vehicle its sysid or the word kill."""

    DEFAULT_CSS = """
    KillConfirm { align: center middle; }
    KillConfirm > Vertical { width: 64; height: auto; border: thick $error; background: $surface; padding: 1; }
    """
    BINDINGS = [Binding("escape", "cancel", "cancel")]

    def __init__(self, sysid: int | None = None) -> None:
        super().__init__()
        self.sysid = sysid

    def compose(self) -> ComposeResult:
        with Vertical():
            if self.sysid is None:
                yield Label(f"KILL ALL stops every motor: the vehicles fall.\nType {KILL_WORD} and press enter to "
                            "confirm; anything else or escape cancels.")
                yield Input(placeholder=KILL_WORD, id="confirm")
            else:
                yield Label(f"KILL sysid {self.sysid} stops its motors: it falls.\nType {self.sysid} (or kill) and "
                            "press enter to confirm; anything else or escape cancels.")
                yield Input(placeholder=str(self.sysid), id="confirm")

    def on_mount(self) -> None:
        self.query_one(Input).focus()

    def on_input_submitted(self, event: Input.Submitted) -> None:
        event.stop()
        self.dismiss(is_typed_kill(event.value, self.sysid))

    def action_cancel(self) -> None:
        self.dismiss(False)
