"""The tuning panel: every editable field, the selected one highlighted, the last message."""

from __future__ import annotations

from rich.text import Text
from textual.widgets import Static

from ..tuning_edit import FIELDS, TuningEditor, field_value
from ._text import set_text


class TuningPanel(Static):
    DEFAULT_CSS = """
    TuningPanel { height: auto; }
    """

    def on_mount(self) -> None:
        self.border_title = "tuning"

    def update_from(self, editor: TuningEditor, applied_tick: int | None, pending: bool, message: Text | str) -> None:
        out = Text(no_wrap=True, overflow="ellipsis")
        for i, spec in enumerate(FIELDS):
            value = field_value(editor.settings, spec.key)
            steps = "cycle" if spec.choices else f"±{spec.fine:g}/{spec.coarse:g}"
            line = f"{'▶' if i == editor.selected else ' '} {spec.label:<6}{spec.text(value):>9} {spec.unit:<4} {steps}"
            out.append(line + "\n", style="reverse" if i == editor.selected else "")
        out.append("pending…" if pending else (f"in use since tick {applied_tick}" if applied_tick is not None else ""),
                   style="yellow" if pending else "green")
        out.append("\n")
        out.append(message if isinstance(message, Text) else Text(message))
        set_text(self, out)
