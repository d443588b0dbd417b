"""The fleet grid: one row per vehicle, cells coloured by severity, one row selected.

Drawn as one ``rich.text.Text`` (fixed-width columns) rather than a DataTable: at 10 Hz and
64 vehicles a DataTable's per-cell rendering costs the UI thread several times more. It scrolls
when the rows do not fit.

The selection is a sysid, not a row index, so it stays on its vehicle when the rows are sorted or
the fleet changes. j/k (screen keys) move it from anywhere; while the grid has focus (a click, or
tab) ↑/↓ move it too and escape gives them back to the tuning panel. A click selects the row
under the mouse. Each row ends with the vehicle's note: ``out`` when the operator took it out of
the swarm, and its last action with the ACK (``land ✓ accepted``, ``hold ✗ denied``).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping

from rich.text import Text
from textual import events
from textual.app import ComposeResult
from textual.containers import Vertical, VerticalScroll
from textual.message import Message
from textual.geometry import Region
from textual.widgets import Static

from ..keymap import bindings
from ..model import COLUMNS, FleetRow, Severity
from ._text import set_text

SEVERITY_STYLE = {Severity.OK: "", Severity.WARN: "yellow", Severity.ERROR: "bold red",
                  Severity.FATAL: "bold white on red"}
WIDTHS = (3, 9, 3, 4, 5, 5, 5, 4, 6, 4, 5)  # per COLUMNS entry: 64 columns in all
LEFT = 4  # the first LEFT columns are left-aligned, the numbers right-aligned
MARK = "▶ "  # in front of the selected row; the second place holds "*" for a marked vehicle
NOTE_WIDTH = 26


def _cell(text: str, i: int) -> str:
    w = WIDTHS[i]
    text = text[:w]
    return (text.ljust(w) if i < LEFT else text.rjust(w)) + " "


class _Body(Static):
    """The rows; a click selects the row under the mouse."""

    def on_click(self, event: events.Click) -> None:
        grid = next((a for a in self.ancestors if isinstance(a, FleetGrid)), None)
        if grid is not None:
            grid.click_row(event.y)


class FleetGrid(Vertical):
    DEFAULT_CSS = """
    FleetGrid { height: auto; max-height: 55%; }
    FleetGrid:focus-within, FleetGrid:focus { border: round $accent; }
    FleetGrid #grid-head { height: 1; text-style: bold; }
    FleetGrid VerticalScroll { height: auto; max-height: 100%; }
    """
    BINDINGS = bindings("grid")

    can_focus = True

    class Selected(Message):
        """The operator selected another vehicle (or none)."""

        def __init__(self, sysid: int | None) -> None:
            super().__init__()
            self.sysid = sysid

    def __init__(self, **kwargs: object) -> None:
        super().__init__(**kwargs)  # type: ignore[arg-type]
        self.worst_first = False
        self.rows_shown: list[FleetRow] = []
        self.selected: int | None = None
        self.notes: Mapping[int, Text] = {}
        self.marked: frozenset[int] = frozenset()  # vehicles marked (space) as the fleet actions' target
        self.target_label = "all"  # what the fleet actions go to (shown under the grid)

    def compose(self) -> ComposeResult:
        head = Text(" " * len(MARK) + "".join(_cell(label, i) for i, (_, label) in enumerate(COLUMNS)) + "vehicle")
        yield Static(head, id="grid-head")
        with VerticalScroll(can_focus=False):
            yield _Body(id="grid-body")

    # ------------------------------------------------------------------ rows
    def update_rows(self, rows: list[FleetRow], notes: Mapping[int, Text] | None = None) -> None:
        if self.worst_first:
            rows = sorted(rows, key=lambda r: (-int(r.severity), r.sysid))
        self.rows_shown = rows
        if notes is not None:
            self.notes = notes
        self._draw()

    def _draw(self) -> None:
        rows = self.rows_shown
        body = Text(no_wrap=True, overflow="crop")
        for j, r in enumerate(rows):
            chosen = r.sysid == self.selected
            body.append(MARK[0] if chosen else " ", style="bold reverse" if chosen else None)
            body.append("*" if r.sysid in self.marked else " ", style="bold magenta" if r.sysid in self.marked
                        else "bold reverse" if chosen else None)
            for i, c in enumerate(r.cells):
                style = SEVERITY_STYLE[c.severity] or ""
                body.append(_cell(c.text, i), style=(style + " reverse").strip() if chosen else style or None)
            note = self.notes.get(r.sysid)
            if note is not None:
                body.append_text(note[:NOTE_WIDTH])
            if j < len(rows) - 1:
                body.append("\n")
        set_text(self.query_one("#grid-body", Static), body)
        counts = Counter(r.severity for r in rows)
        self.border_title = (f"fleet: {len(rows)} vehicles  ok {counts[Severity.OK]}  warn {counts[Severity.WARN]}  "
                             f"error {counts[Severity.ERROR]}  fatal {counts[Severity.FATAL]}"
                             + ("  (worst first)" if self.worst_first else ""))
        target = f"target: {self.target_label}  "
        if self.selected is None:
            self.border_subtitle = target + "j/k or click: select a vehicle"
        else:  # the selected vehicle's note, also when the grid is too narrow to show the note column
            note = self.notes.get(self.selected)
            self.border_subtitle = target + f"selected: sysid {self.selected}" + (
                f"  {note.plain}" if note and note.plain else "")

    def set_marks(self, marked: frozenset[int], target_label: str) -> None:
        if marked != self.marked or target_label != self.target_label:
            self.marked, self.target_label = marked, target_label
            self._draw()

    def row_texts(self) -> list[list[str]]:
        """The cells as shown (tests and screenshots read this)."""
        return [[c.text for c in r.cells] for r in self.rows_shown]

    # ------------------------------------------------------------------ selection
    def select_sysid(self, sysid: int | None) -> None:
        if sysid == self.selected:
            return
        self.selected = sysid
        self._draw()
        self._keep_visible()
        self.post_message(self.Selected(sysid))

    def move_selection(self, delta: int) -> None:
        """Next/previous row from the selected one (the first or last row when none is)."""
        ids = [r.sysid for r in self.rows_shown]
        if not ids:
            return
        if self.selected not in ids:
            self.select_sysid(ids[0] if delta > 0 else ids[-1])
            return
        k = ids.index(self.selected)
        self.select_sysid(ids[max(0, min(len(ids) - 1, k + delta))])

    def click_row(self, y: int) -> None:
        if 0 <= y < len(self.rows_shown):
            self.focus()
            self.select_sysid(self.rows_shown[y].sysid)

    def _keep_visible(self) -> None:
        ids = [r.sysid for r in self.rows_shown]
        if self.selected in ids:
            body = self.query_one("#grid-body", Static)
            self.query_one(VerticalScroll).scroll_to_region(Region(0, ids.index(self.selected), body.size.width or 1, 1),
                                                            animate=False)

    def action_select(self, delta: int) -> None:
        self.move_selection(delta)

    def action_leave_grid(self) -> None:
        self.screen.set_focus(None)
