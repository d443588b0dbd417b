"""The main screen's action keys: fleet-wide and one-vehicle verbs, their confirmations, their
results (per vehicle: in the grid's note column, the actions panel, the event log and the
operator log). ``ConsoleScreen`` derives from ``ActionKeys`` and provides ``port``, ``settings``,
``oplog`` and ``log_line``; the widgets it needs are a ``FleetGrid`` and a ``#actions`` Static."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from rich.text import Text
from textual.screen import Screen
from textual.widgets import Static

from gcs.loop import ActionRow, GroupResult, LoopSnapshot

from ..messages import ActionFinished
from ..verbs import FLEET, VEHICLE, Ask, Verb, ack_text
from ..widgets import FleetGrid
from ..widgets._text import set_text
from .dialogs import ConfirmAction, KillConfirm

if TYPE_CHECKING:
    from ..oplog import OperatorLog
    from ..port_api import LoopPort


@dataclass(frozen=True, slots=True)
class Note:
    """A vehicle's last action: sent (no answer yet, ``row`` None) or answered."""

    label: str
    row: ActionRow | None
    error: str = ""


def note_text(note: Note | None, excluded: bool) -> Text:
    out = Text()
    if excluded:
        out.append("out ", style="bold magenta")
    if note is None:
        return out
    if note.row is None and not note.error:
        out.append(f"{note.label} …", style="yellow")
    elif note.row is None:
        out.append(f"{note.label} ✗ error", style="bold red")
    elif note.row.ok:
        out.append(f"{note.label} ✓ {ack_text(note.row)}", style="green")
    else:
        out.append(f"{note.label} ✗ {ack_text(note.row)}", style="bold red")
    return out


def _targets(snap: LoopSnapshot | None, joins: bool) -> tuple[list[int], list[int]]:
    """What a fleet-wide verb will reach (as ``Gcs`` picks them) and whom it leaves out."""
    if snap is None:
        return [], []
    f = snap.fleet
    heard = [int(s) for s, dup in zip(f.sysid, f.duplicate, strict=True) if not dup]
    out = [s for s in heard if joins and s in snap.excluded]
    return [s for s in heard if s not in out], out


class ActionKeys(Screen[None]):
    port: LoopPort
    oplog: OperatorLog
    settings: Any

    def log_line(self, text: str, style: str = "") -> None:
        raise NotImplementedError

    def _init_actions(self) -> None:
        self.last_result: dict[str, GroupResult] = {}
        self.notes: dict[int, Note] = {}

    # ------------------------------------------------------------------ keys
    def action_fleet(self, name: str) -> None:
        verb = FLEET[name]
        kwargs: dict[str, object] = {}
        if name == "takeoff_all":
            kwargs = {"alt_m": self.settings.takeoff_alt_m, "separation_m": self.settings.takeoff_separation_m}
        if verb.ask == Ask.TYPED:
            self._ask_kill(verb, None, {"confirm": True})
            return
        if verb.ask == Ask.YES_NO:
            targets, left_out = _targets(self.port.latest(), verb.joins)
            detail = f"{len(targets)} vehicles: sysid {_ids(targets)}" if targets else "no vehicles heard yet"
            if left_out:
                detail += f"\nleft out (out of the swarm until rejoin): sysid {_ids(left_out)}"
            if name == "takeoff_all":
                detail += (f"\nheights {self.settings.takeoff_alt_m:g} m and up, "
                           f"{self.settings.takeoff_separation_m:g} m apart")

            def answered(yes: bool | None) -> None:
                if yes:
                    self._launch(verb, kwargs, None)
                else:
                    self._cancelled(verb, None, "not confirmed")
            self.app.push_screen(ConfirmAction(f"{verb.label}?", detail), answered)
            return
        self._launch(verb, kwargs, None)

    def action_vehicle(self, name: str) -> None:
        verb = VEHICLE[name]
        sysid = self._selected_vehicle()
        if sysid is None:
            return
        if verb.ask == Ask.TYPED:
            self._ask_kill(verb, sysid, {"confirm": True, "sysids": [sysid]})
            return
        self._launch(verb, {"sysids": [sysid]}, sysid)

    def _selected_vehicle(self) -> int | None:
        sysid = self.query_one(FleetGrid).selected
        snap = self.port.latest()
        if sysid is None or snap is None or sysid not in {int(s) for s in snap.fleet.sysid}:
            why = "select a vehicle first (j/k, or click its row)" if sysid is None else f"sysid {sysid} is not in the fleet"
            self.log_line(f"no vehicle action: {why}", "yellow")
            self._set_actions(Text(f"no vehicle action: {why}", style="yellow"))
            self.app.bell()
            return None
        return sysid

    def _ask_kill(self, verb: Verb, sysid: int | None, kwargs: dict[str, object]) -> None:
        def done(confirmed: bool | None) -> None:
            if confirmed:
                self._launch(verb, kwargs, sysid)
            else:
                self._cancelled(verb, sysid, "the word was not typed")
        self.app.push_screen(KillConfirm(sysid), done)

    def _cancelled(self, verb: Verb, sysid: int | None, why: str) -> None:
        who = f"sysid {sysid} " if sysid is not None else ""
        self.log_line(f"{who}{verb.label} cancelled: {why}; nothing sent", "yellow")
        self._set_actions(Text(f"{who}{verb.label} cancelled: nothing sent", style="yellow"))

    # ------------------------------------------------------------------ sending
    def _launch(self, verb: Verb, kwargs: dict[str, object], sysid: int | None) -> None:
        snap = self.port.latest()
        self.oplog.write("action", t_s=snap.t_s if snap else None, tick=snap.tick if snap else None,
                         verb=verb.port_verb, kwargs=kwargs)
        who = f"sysid {sysid} " if sysid is not None else ""
        self.log_line(f"→ {who}{verb.label}")
        self._set_actions(Text(f"{who}{verb.label}: sent, waiting for ACKs…", style="yellow"))
        targets = [sysid] if sysid is not None else _targets(snap, verb.joins)[0]
        for s in targets:
            self.notes[s] = Note(verb.label, None)
        self._refresh_notes()
        self.run_worker(self._run_action(verb, kwargs, sysid), group="actions",
                        exit_on_error=False)

    async def _run_action(self, verb: Verb, kwargs: dict[str, object], sysid: int | None) -> None:
        try:
            result = await self.port.act(verb.port_verb, **kwargs)
        except Exception as exc:  # noqa: BLE001 - shown to the operator, the console carries on
            self.post_message(ActionFinished(verb.name, None, f"{type(exc).__name__}: {exc}", sysid))
            return
        self.post_message(ActionFinished(verb.name, result, "", sysid))

    def on_action_finished(self, message: ActionFinished) -> None:
        verb = FLEET[message.verb] if message.sysid is None else VEHICLE[message.verb]
        who = f"sysid {message.sysid} " if message.sysid is not None else ""
        snap = self.port.latest()
        at = {"t_s": snap.t_s if snap else None, "tick": snap.tick if snap else None}
        if message.result is None:
            for s, note in list(self.notes.items()):
                if note.row is None and note.label == verb.label:
                    self.notes[s] = Note(verb.label, None, message.error)
            self._refresh_notes()
            self.log_line(f"{who}{verb.label}: failed: {message.error}", "red")
            self._set_actions(Text(f"{who}{verb.label}: failed: {message.error}", style="bold red"))
            self.oplog.write("action_result", **at, verb=verb.port_verb, error=message.error)
            return
        r = message.result
        self.last_result[message.verb] = r
        for row in r.rows:
            self.notes[row.sysid] = Note(verb.label, row)
        self._refresh_notes()
        self.oplog.write("action_result", **at, verb=verb.port_verb,
                         rows=[[row.sysid, row.ok, row.outcome, row.detail] for row in r.rows])
        if message.sysid is not None and len(r.rows) == 1:
            row = r.rows[0]
            tries = f" ({row.attempts} {'try' if row.attempts == 1 else 'tries'})" if row.attempts else ""
            line = f"{who}{verb.label}: {'✓' if row.ok else '✗'} {ack_text(row)}{tries}" + (
                f" {row.detail}" if row.detail and not row.ok and row.outcome != "rejected" else "")
            self.log_line(line, "" if row.ok else "red")
            self._set_actions(Text(line, style="green" if row.ok else "bold red"))
            return
        self.log_line(f"{verb.label}: {r.describe()}", "" if r.ok else "red")
        out = Text(f"{verb.label}: {len(r.succeeded)}/{len(r.rows)} ok\n", style="green" if r.ok else "bold red")
        for row in r.rows:
            out.append(f"{row.sysid}:{'✓' if row.ok else '✗ ' + ack_text(row)} ", style="green" if row.ok else "red")
        self._set_actions(out)

    # ------------------------------------------------------------------ showing
    def vehicle_notes(self, snap: LoopSnapshot | None) -> dict[int, Text]:
        excluded = set(snap.excluded) if snap is not None else set()
        return {s: note_text(self.notes.get(s), s in excluded) for s in set(self.notes) | excluded}

    def _refresh_notes(self) -> None:
        grid = self.query_one(FleetGrid)
        grid.update_rows(grid.rows_shown, self.vehicle_notes(self.port.latest()))

    def _set_actions(self, text: Text) -> None:
        set_text(self.query_one("#actions", Static), text)


def _ids(sysids: list[int]) -> str:
    return ", ".join(str(s) for s in sysids)
