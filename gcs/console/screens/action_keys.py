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

import math

from gcs.loop import ActionRow, GroupResult, LoopSnapshot
from gcs.loop.waves import Spacing, SpacingKind, WavePlan, WaveProgress, plan_groups, plan_layers
from gcs.targets import Groups, TargetError, resolve, selection_text

from ..messages import ActionFinished
from ..verbs import FLEET, VEHICLE, Ask, Verb, ack_text
from ..widgets import FleetGrid
from ..widgets._text import set_text
from .dialogs import ConfirmAction, KillConfirm, ValuePrompt

WAVE_LAYER_M = 3.0  # altitude layers of a wave plan when the target has no groups
RTL_WAVE_SPACING_S = 10.0  # RTL waves go this long apart (link clock)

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


def _targets(snap: LoopSnapshot | None, joins: bool, ids: list[int] | None = None) -> tuple[list[int], list[int]]:
    """What a fleet verb will reach and whom it leaves out: for all (``ids`` None) as ``Gcs``
    picks them (heard, not duplicate; excluded ones left out of verbs that join); for a target,
    every sysid named, those not heard or duplicate listed as left out (the link sends them
    nothing)."""
    if snap is None:
        return [], list(ids or [])
    f = snap.fleet
    heard = [int(s) for s, dup in zip(f.sysid, f.duplicate, strict=True) if not dup]
    if ids is not None:
        return [s for s in ids if s in heard], [s for s in ids if s not in heard]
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
        self.marked: set[int] = set()  # space: the fleet actions go to these when any are marked
        self.groups: Groups = getattr(self.settings, "groups", Groups())  # scenario [groups] + defined live
        self.target_text = "all"  # t: all, 1-4,7 or a group name
        self._waves_shown: WaveProgress | None = None

    # ------------------------------------------------------------------ targets and groups
    def target(self) -> tuple[str, list[int] | None]:
        """What the fleet actions go to: (label, sysids); sysids None means all (as ``Gcs`` picks
        them). Raises TargetError when the target names no vehicle heard."""
        if self.marked:
            return f"marked {selection_text(self.marked)}", sorted(self.marked)
        if self.target_text == "all":
            return "all", None
        snap = self.port.latest()
        heard = [int(s) for s in snap.fleet.sysid] if snap is not None else []
        ids = resolve(self.target_text, self.groups, heard)
        group = self.groups.get(self.target_text)
        return (f"group {self.target_text} ({selection_text(ids)})" if group is not None else self.target_text), ids

    def _show_target(self) -> None:
        try:
            label = self.target()[0]
        except TargetError:
            label = f"{self.target_text} (none heard)"
        self.query_one(FleetGrid).set_marks(frozenset(self.marked), label)

    def action_mark_vehicle(self) -> None:
        sysid = self._selected_vehicle()
        if sysid is None:
            return
        self.marked.symmetric_difference_update({sysid})
        self._show_target()
        self.log_line(f"target: {self.target()[0]}" if self.marked else f"target: {self.target_text} (no marks)")

    def action_set_target(self) -> None:
        names = ", ".join(self.groups.names) or "none defined"

        def check(text: str) -> str:
            snap = self.port.latest()
            resolve(text, self.groups, [int(s) for s in snap.fleet.sysid] if snap is not None else [])
            return text.strip()  # TargetError is a ValueError: the prompt shows it and stays open

        def done(text: object) -> None:
            if text is None:
                return
            self.target_text = "all" if str(text).lower() == "all" else str(text)
            self.marked.clear()
            self._show_target()
            label = self.target()[0]
            self.log_line(f"target: {label}")
            self._set_actions(Text(f"fleet actions go to: {label}", style="cyan"))
        self.app.push_screen(ValuePrompt(f"target: all, sysids like 1-4,7, or a group ({names})", self.target_text,
                                         check), done)

    def action_define_group(self) -> None:
        try:
            label, ids = self.target()
        except TargetError as exc:
            self._refused(str(exc))
            return
        if ids is None:
            snap = self.port.latest()
            ids = [int(s) for s in snap.fleet.sysid] if snap is not None else []
        if not ids:
            self._refused("no vehicles to put in a group")
            return

        def check(text: str) -> str:
            self.groups.with_group(text.strip(), ids)  # raises TargetError (a ValueError) on a bad name
            return text.strip()

        def done(name: object) -> None:
            if name is None:
                return
            self.groups = self.groups.with_group(str(name), ids)
            self.marked.clear()
            self.target_text = str(name)
            self._show_target()
            self.log_line(f"group {name} = sysid {selection_text(ids)} (now the target)")
            snap = self.port.latest()
            self.oplog.write("group", t_s=snap.t_s if snap else None, tick=snap.tick if snap else None,
                             name=str(name), sysids=list(ids), groups=self.groups.to_table())
        self.app.push_screen(ValuePrompt(f"name for the group of sysid {selection_text(ids)} ({label})", "", check),
                             done)

    def _refused(self, why: str) -> None:
        self.log_line(f"no fleet action: {why}", "yellow")
        self._set_actions(Text(f"no fleet action: {why}", style="yellow"))
        self.app.bell()

    def _wave_plan(self, ids: list[int] | None) -> WavePlan:
        """Group by group when the target's vehicles are in groups, else altitude layers."""
        snap = self.port.latest()
        f = snap.fleet if snap is not None else None
        heard = [int(s) for s in f.sysid if not f.duplicate[f.slot_of(int(s))]] if f is not None else []
        targets = ids if ids is not None else heard
        if any(self.groups.group_of(s) is not None for s in targets):
            return plan_groups(self.groups, targets)
        if f is None:
            raise ValueError("no vehicles heard yet")
        alt = {int(s): -float(f.pos_ned[f.slot_of(int(s)), 2]) if int(s) in f.sysid else math.nan for s in targets}
        return plan_layers(alt, WAVE_LAYER_M)

    # ------------------------------------------------------------------ keys
    def action_fleet(self, name: str) -> None:
        verb = FLEET[name]
        kwargs: dict[str, object] = {}
        if name == "abort_waves":
            self._launch(verb, kwargs, None)
            return
        try:
            label, ids = self.target()
        except TargetError as exc:
            self._refused(str(exc))
            return
        if ids is not None:
            kwargs["sysids"] = ids
        if name == "takeoff_all":
            kwargs |= {"alt_m": self.settings.takeoff_alt_m, "separation_m": self.settings.takeoff_separation_m}
        if name in ("land_waves", "rtl_waves"):
            try:
                plan = self._wave_plan(ids)
            except ValueError as exc:
                self._refused(str(exc))
                return
            spacing = Spacing() if name == "land_waves" else Spacing(SpacingKind.TIME, RTL_WAVE_SPACING_S)
            kwargs = {"plan": plan, "spacing": spacing}
            detail = "\n".join(f"wave {k + 1} {n}: sysid {_ids(list(w))}"
                                for k, (n, w) in enumerate(zip(plan.names, plan.waves, strict=True)))
            detail += f"\n{spacing.describe()}; ctrl+b aborts the waves not yet sent"
            self._confirm(verb, kwargs, f"{verb.label} ({label})?", detail)
            return
        if verb.ask == Ask.TYPED:
            self._ask_kill(verb, None, {"confirm": True, **kwargs})
            return
        if verb.ask == Ask.YES_NO or ids is not None:
            targets, left_out = _targets(self.port.latest(), verb.joins, ids)
            detail = f"{len(targets)} vehicles: sysid {_ids(targets)}" if targets else "no vehicles heard yet"
            if left_out:
                detail += f"\nleft out (out of the swarm until rejoin, or not heard): sysid {_ids(left_out)}"
            if name == "takeoff_all":
                detail += (f"\nheights {self.settings.takeoff_alt_m:g} m and up, "
                           f"{self.settings.takeoff_separation_m:g} m apart")
            self._confirm(verb, kwargs, f"{verb.label}?" if ids is None else f"{verb.label}: {label}?", detail)
            return
        self._launch(verb, kwargs, None)

    def _confirm(self, verb: Verb, kwargs: dict[str, object], question: str, detail: str) -> None:
        def answered(yes: bool | None) -> None:
            if yes:
                self._launch(verb, kwargs, None)
            else:
                self._cancelled(verb, None, "not confirmed")
        self.app.push_screen(ConfirmAction(question, detail), answered)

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
        logged = {k: (v.describe() if isinstance(v, (WavePlan, Spacing)) else v) for k, v in kwargs.items()}
        self.oplog.write("action", t_s=snap.t_s if snap else None, tick=snap.tick if snap else None,
                         verb=verb.port_verb, kwargs=logged)
        who = f"sysid {sysid} " if sysid is not None else ""
        self.log_line(f"→ {who}{verb.label}")
        self._set_actions(Text(f"{who}{verb.label}: sent, waiting for ACKs…", style="yellow"))
        if sysid is not None:
            targets = [sysid]
        elif isinstance(kwargs.get("plan"), WavePlan):
            targets = [s for w in kwargs["plan"].waves for s in w]  # type: ignore[union-attr]
        elif verb.name == "abort_waves":
            targets = []
        else:
            targets = _targets(snap, verb.joins, kwargs.get("sysids"))[0]  # type: ignore[arg-type]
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
        self.oplog.write("action_result", **at, verb=verb.port_verb, rows=[_row_record(row) for row in r.rows],
                         send_skew_s=r.send_skew_s, ack_skew_s=r.ack_skew_s, proof_skew_s=r.proof_skew_s)
        if message.sysid is not None and len(r.rows) == 1:
            row = r.rows[0]
            tries = f" ({row.attempts} {'try' if row.attempts == 1 else 'tries'})" if row.attempts else ""
            line = f"{who}{verb.label}: {'✓' if row.ok else '✗'} {ack_text(row)}{tries}" + (
                f" {row.detail}" if row.detail and not row.ok and row.outcome != "rejected" else "")
            self.log_line(line, "" if row.ok else "red")
            self._set_actions(Text(line, style="green" if row.ok else "bold red"))
            return
        self.log_line(f"{verb.label}: {r.describe()}", "" if r.ok else "red")
        for row in r.rows:  # every vehicle's proof (or why not) on its own line
            self.log_line(f"  sysid {row.sysid:<3} {'✓' if row.ok else '✗'} {ack_text(row)}"
                          + (f"  {row.detail}" if row.detail and not row.ok else ""), "" if row.ok else "red")
        out = Text(f"{verb.label}: {len(r.succeeded)}/{len(r.rows)} ok\n", style="green" if r.ok else "bold red")
        for row in r.rows:
            out.append(f"{row.sysid}:{'✓' if row.ok else '✗ ' + ack_text(row)} ", style="green" if row.ok else "red")
        self._set_actions(out)

    # ------------------------------------------------------------------ showing
    def vehicle_notes(self, snap: LoopSnapshot | None) -> dict[int, Text]:
        """Each vehicle's note: its group, ``out`` when excluded, its last action and proof."""
        excluded = set(snap.excluded) if snap is not None else set()
        grouped = {s for _, ids in self.groups.table for s in ids}
        out = {}
        for s in set(self.notes) | excluded | grouped:
            group = self.groups.group_of(s)
            text = Text(f"{group[:6]} ", style="cyan") if group else Text()
            out[s] = text + note_text(self.notes.get(s), s in excluded)
        return out

    def _refresh_notes(self) -> None:
        grid = self.query_one(FleetGrid)
        grid.update_rows(grid.rows_shown, self.vehicle_notes(self.port.latest()))

    def _set_actions(self, text: Text) -> None:
        set_text(self.query_one("#actions", Static), text)

    # ------------------------------------------------------------------ waves
    def show_waves(self, snap: LoopSnapshot) -> None:
        """Per-wave progress from the snapshot: the actions panel, an event line and an operator
        log record on every change, each vehicle's note from its wave's rows."""
        progress = snap.waves
        if progress is None or progress == self._waves_shown:
            return
        before = self._waves_shown
        self._waves_shown = progress
        for k, w in enumerate(progress.waves):
            was = before.waves[k] if before is not None and before.action == progress.action and \
                len(before.waves) == len(progress.waves) else None
            if was is None or was.state != w.state:
                style = "red" if w.state == "failed" else "yellow" if w.state == "aborted" else ""
                self.log_line(f"{progress.action} wave {k + 1}/{len(progress.waves)} {w.name} "
                              f"[{selection_text(w.sysids)}]: {w.state}", style)
            for row in w.rows:
                self.notes[row.sysid] = Note(f"{progress.action} w{k + 1}", row)
        out = Text(progress.describe().split(": ", 1)[0] + "\n", style="green" if progress.ok else "yellow")
        for k, w in enumerate(progress.waves):
            out.append(f"{k + 1} {w.name} {w.state}: ", style="bold")
            rows = {r.sysid: r for r in w.rows}
            for s in w.sysids:
                row = rows.get(s)
                mark = "…" if row is None else ("✓" if row.ok else "✗ " + ack_text(row))
                out.append(f"{s}:{mark} ", style="green" if row is not None and row.ok else
                           "red" if row is not None else "")
            out.append("\n")
        self._set_actions(out)
        self._refresh_notes()
        self.oplog.write("waves", t_s=snap.t_s, tick=snap.tick, action=progress.action,
                         spacing=progress.spacing.describe(), aborted=progress.aborted, finished=progress.finished,
                         waves=[{"name": w.name, "sysids": list(w.sysids), "state": str(w.state),
                                 "rows": [_row_record(r) for r in w.rows]} for w in progress.waves])


def _row_record(row: ActionRow) -> list[object]:
    """One vehicle's result for operator.jsonl: sysid, ok, outcome, detail, what proved it, and the
    seconds from the first send to the ACK and to the observed change (None: none)."""
    def secs(v: float) -> float | None:
        return round(v, 4) if math.isfinite(v) else None
    return [row.sysid, row.ok, row.outcome, row.detail, row.proof, secs(row.ack_after_s), secs(row.proof_after_s)]


def _ids(sysids: list[int]) -> str:
    return ", ".join(str(s) for s in sysids)
