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
        """Two fields a line (the influence keys first, then the Couzin ones), the selected one
        reversed, then its steps, whether the last change is in use, and the last message."""
        out = Text(no_wrap=True, overflow="ellipsis")
        half = (len(FIELDS) + 1) // 2
        for row in range(half):
            for col, i in enumerate((row, row + half)):
                if i >= len(FIELDS):
                    continue
                spec = FIELDS[i]
                cell = f"{'▶' if i == editor.selected else ' '}{spec.label:<6}{spec.text(field_value(editor.settings, spec.key)):>8} {spec.unit:<4}"
                out.append(("  " if col else "") + cell, style="reverse" if i == editor.selected else "")
            out.append("\n")
        sel = editor.field
        out.append(f"{sel.label}: " + ("a step cycles " + "/".join(sel.choices) if sel.choices else
                                       f"±{sel.fine:g} fine, ±{sel.coarse:g} coarse" + (", 0 = off" if sel.optional else "")),
                   style="dim")
        out.append("\n")
        out.append("pending…" if pending else (f"in use since tick {applied_tick}" if applied_tick is not None else ""),
                   style="yellow" if pending else "green")
        out.append("\n")
        out.append(message if isinstance(message, Text) else Text(message))
        set_text(self, out)
