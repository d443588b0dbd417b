"""Confirm a pre-flight override: the swarm starts although a vehicle would not fail safe.
Only the typed word confirms it (as KILL does)."""

from __future__ import annotations

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import Input, Label

OVERRIDE_WORD = "OVERRIDE"


class PreflightOverrideConfirm(ModalScreen[bool]):
    DEFAULT_CSS = """
    PreflightOverrideConfirm { align: center middle; }
    PreflightOverrideConfirm > Vertical { width: 72; height: auto; border: thick $warning; background: $surface;
                                          padding: 1; }
    """
    BINDINGS = [Binding("escape", "cancel", "cancel")]

    def __init__(self, why: str) -> None:
        super().__init__()
        self.why = why

    def compose(self) -> ComposeResult:
        with Vertical():
            yield Label(f"{self.why}\nStart the swarm anyway? A vehicle that loses its GCS may not fail safe.\n"
                        f"Type {OVERRIDE_WORD} and press enter to confirm; anything else or escape cancels.")
            yield Input(placeholder=OVERRIDE_WORD, id="confirm")

    def on_mount(self) -> None:
        self.query_one(Input).focus()

    def on_input_submitted(self, event: Input.Submitted) -> None:
        event.stop()
        self.dismiss(event.value.strip() == OVERRIDE_WORD)

    def action_cancel(self) -> None:
        self.dismiss(False)
