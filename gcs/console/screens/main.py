"""The main screen: panels, every key handler, the 10 Hz refresh from the latest snapshot."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from rich.text import Text
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.widgets import Footer, RichLog, Static

from gcs.loop import LoopSnapshot
from gcs.targets import Groups

from ..commands import ActionCommands
from ..keymap import bindings
from ..map_render import MapLayers
from ..messages import ActionFinished, TuningChanged
from ..verbs import FLEET
from ..model import History, SafetyCounter, fleet_rows, swarm_summary, unsafe_agents
from ..oplog import OperatorLog, settings_record
from ..port_api import LoopPort, PortStatus
from ..tuning_edit import (
    Change,
    InvalidValue,
    Settings,
    TuningEditor,
    field_value,
    parse_value,
    with_value,
)
from ..widgets import FleetGrid, InfluencePanel, MapPanel, SwarmPanel, TuningPanel
from ..widgets._text import set_text
from ..widgets.preflight_panel import PreflightPanel
from .action_keys import ActionKeys
from .dialogs import ValuePrompt
from .help import HelpScreen
from .preflight_override import PreflightOverrideConfirm

MAP_PERIOD_S = 0.2  # wall seconds: the map redraws at 5 Hz
SPARK_PERIOD_S = 1.0  # the 60 s sparklines redraw once a second (loop time); the numbers at 10 Hz


@dataclass(frozen=True, slots=True)
class ConsoleSettings:
    takeoff_alt_m: float = 10.0
    takeoff_separation_m: float = 1.0
    refresh_hz: float = 10.0
    on_quit: str = "land"
    title: str = "swarmgcs console"
    autostart: bool = False  # arm, take off and start the swarm once the loop is ready
    auto_quit_s: float | None = None  # headless runs: quit after this many seconds
    ready_timeout_s: float = 180.0
    keymap: tuple[tuple[str, str], ...] = ()  # (binding id, keys) from the keymap file (keymap_file.py)
    keymap_file: str = ""  # where they came from (shown in the event log)
    groups: Groups = field(default_factory=Groups)  # the scenario's [groups]; more defined live (y)


def _time(snap: LoopSnapshot | None) -> str:
    return f"{snap.t_s:7.1f}" if snap is not None else "    -  "


class EventLog(RichLog):
    """The event pane. Not focusable: every key belongs to the screen's bindings."""

    can_focus = False


class ConsoleScreen(ActionKeys):
    BINDINGS = bindings()
    COMMANDS = {ActionCommands}  # ctrl+p: the vehicle and fleet actions by name
    AUTO_FOCUS = ""  # nothing: ↑ ↓ belong to the tuning panel until the grid is clicked or tabbed to
    DEFAULT_CSS = """
    ConsoleScreen #left { width: 3fr; }
    ConsoleScreen #right { width: 2fr; min-width: 44; }
    ConsoleScreen FleetGrid, ConsoleScreen MapPanel, ConsoleScreen SwarmPanel, ConsoleScreen TuningPanel,
    ConsoleScreen InfluencePanel, ConsoleScreen #actions, ConsoleScreen #log { border: round $primary 60%; }
    ConsoleScreen #status { height: 1; background: $boost; }
    ConsoleScreen #actions { height: auto; max-height: 8; }
    ConsoleScreen #log { height: 1fr; min-height: 4; }
    """

    def __init__(self, port: LoopPort, settings: ConsoleSettings, oplog: OperatorLog | None = None) -> None:
        super().__init__()
        self.port = port
        self.settings = settings
        self.oplog = oplog or OperatorLog(None)
        self.editor = TuningEditor(Settings(port.tuning, port.params))
        self.history = History(60.0)
        self.safety = SafetyCounter()
        self.unsafe_now = 0
        self.pending = False
        self.applied_tick: int | None = None
        self.message: Text | str = ""
        self.active_hand = "left"
        self.last_tick = -1
        self._spark_t_s = -math.inf
        self._map_wall_s = -math.inf
        self._init_actions()

    # ------------------------------------------------------------------ layout
    def compose(self) -> ComposeResult:
        yield Static(id="status")
        with Horizontal():
            with Vertical(id="left"):
                yield FleetGrid(id="grid")
                yield PreflightPanel(id="preflight")
                yield MapPanel(id="map")
            with Vertical(id="right"):
                yield SwarmPanel(id="swarm")
                yield TuningPanel(id="tuning")
                yield InfluencePanel(id="influence")
                yield Static("no actions yet: j/k or a click selects a vehicle; ? lists the keys", id="actions")
                yield EventLog(id="log", max_lines=1000, wrap=False, markup=False)
        yield Footer(compact=True)

    def on_mount(self) -> None:
        self.query_one("#actions", Static).border_title = "actions"
        self.query_one("#log", RichLog).border_title = "events"
        # a port without vehicles (the kinematic backend) has nothing to pre-flight
        self.query_one(PreflightPanel).display = getattr(self.port, "flies_vehicles", True)
        self._show_tuning()
        if self.settings.keymap:
            self.log_line(f"keys: {len(self.settings.keymap)} remapped by {self.settings.keymap_file or 'a keymap'} "
                          "(? shows them)")
        self.refresh_from_port()
        self.set_interval(1.0 / self.settings.refresh_hz, self.refresh_from_port)
        if self.settings.autostart:
            self.run_worker(self._autostart(), group="autostart", exit_on_error=False)

    async def _autostart(self) -> None:
        try:
            await self.port.wait_ready(self.settings.ready_timeout_s)
        except (TimeoutError, RuntimeError) as exc:
            self.log_line(f"autostart: {exc}", "red")
            return
        for verb, kwargs in (("arm_all", {}), ("takeoff_all", {"alt_m": self.settings.takeoff_alt_m,
                                                              "separation_m": self.settings.takeoff_separation_m}),
                             ("start_swarm", {})):
            self.log_line(f"autostart → {FLEET[verb].label}")
            snap = self.port.latest()
            self.oplog.write("action", t_s=snap.t_s if snap else None, tick=snap.tick if snap else None, verb=verb,
                             kwargs=kwargs, by="autostart")
            try:
                result = await self.port.act(verb, **kwargs)
            except Exception as exc:  # noqa: BLE001
                self.post_message(ActionFinished(verb, None, f"{type(exc).__name__}: {exc}"))
                return
            self.post_message(ActionFinished(verb, result))
            if not result.succeeded:
                self.log_line("autostart stopped: no vehicle succeeded", "red")
                return

    # ------------------------------------------------------------------ refresh (attributes down)
    def log_line(self, text: str, style: str = "") -> None:
        snap = self.port.latest()
        self.query_one("#log", RichLog).write(Text(f"{_time(snap)}  {text}", style=style))

    def refresh_from_port(self) -> None:
        for e in self.port.drain_events():
            who = f"sysid {e.sysid:<3} " if e.sysid else ""
            style = "red" if e.kind in ("lost", "error", "offboard_lost", "duplicate") else ""
            self.query_one("#log", RichLog).write(Text(f"{e.t_s:7.1f}  {who}{e.kind} {e.detail}".rstrip(), style=style))
        snap = self.port.latest()
        status = f"{self.settings.title} · loop {self.port.status}"
        if self.port.status_detail:
            status += f": {self.port.status_detail}"
        if snap is not None:
            status += (f" · tick {snap.tick} · t {snap.t_s:.1f} s · {snap.fleet.n} vehicles · "
                       f"compute {snap.tick_compute_s * 1e3:.1f} ms")
        status += f" · quit policy: {self.settings.on_quit} · ? help"
        dup = [int(s) for s, d in zip(snap.fleet.sysid, snap.fleet.duplicate, strict=True) if d] if snap else []
        if dup:  # an alarm until resolved: two senders claim these sysids (excluded from the swarm)
            status = f"DUPLICATE sysid {', '.join(map(str, dup))} (excluded) · " + status
        set_text(self.query_one("#status", Static),
                 Text(status, style="bold red" if self.port.status == PortStatus.FAILED or dup else ""))
        if snap is None or snap.tick == self.last_tick:
            return
        self.last_tick = snap.tick
        self.show_snapshot(snap)

    def show_snapshot(self, snap: LoopSnapshot) -> None:
        env = self.port.environment
        self.show_waves(snap)
        self.query_one(FleetGrid).update_rows(fleet_rows(snap, env), self.vehicle_notes(snap))
        self.query_one(PreflightPanel).update_from(snap.preflight)
        summary = swarm_summary(snap)
        self.unsafe_now = self.safety.update(snap, env)
        self.history.add(snap.t_s, p_group=summary.p_group, m_group=summary.m_group,
                         min_sep=summary.min_separation_m if math.isfinite(summary.min_separation_m) else 0.0,
                         offboard=float(summary.n_offboard))
        self.query_one(SwarmPanel).update_from(summary, self.safety.count, self.unsafe_now, snap.swarm_running,
                                               self.history, sparklines=snap.t_s - self._spark_t_s >= SPARK_PERIOD_S)
        if snap.t_s - self._spark_t_s >= SPARK_PERIOD_S:
            self._spark_t_s = snap.t_s
        if self.pending and snap.tuning.same_as(self.editor.settings.tuning) and snap.params == self.editor.settings.params:
            self.pending = False
            self.applied_tick = snap.tick
            self.log_line(f"tuning in use from tick {snap.tick}")
            self._show_tuning()
        source = self.port.source
        pair = source.last_pair if source is not None else None
        members = np.asarray(snap.members, dtype=bool)
        u = np.linalg.norm(snap.u_ned[members], axis=1) * snap.tuning.alpha if members.any() else np.zeros(1)
        keyboard = self._keyboard() is not None
        self.query_one(InfluencePanel).update_from(
            source.kind if source is not None else "none", pair, np.asarray(summary.centroid_ned), float(u.mean()),
            float(u.max()), self.active_hand if keyboard else None, push_ned=snap.push_ned,
            toward_solid=len(snap.pulled_toward_solid), key_yaw_deg=self._operator_yaw_deg() if keyboard else None)
        f = snap.fleet
        unsafe = unsafe_agents(snap, env)
        styles = tuple("bold red" if unsafe[k] else "grey50" if not f.link_ok[k] else
                       "bold green" if members[k] else "white" for k in range(f.n))
        heading = np.where(members[:, None], snap.heading_ned, np.nan_to_num(f.vel_ned)) if f.n else snap.heading_ned
        now = time.monotonic()
        if now - self._map_wall_s >= MAP_PERIOD_S:  # the map is the costliest panel to draw
            self._map_wall_s = now
            self.query_one(MapPanel).show(MapLayers(f.pos_ned, heading, styles, pair, env, push_ned=snap.push_ned))

    def _show_tuning(self) -> None:
        self.query_one(TuningPanel).update_from(self.editor, self.applied_tick, self.pending, self.message)

    # ------------------------------------------------------------------ tuning
    def _apply(self, change: Change) -> None:
        if change.tuning_changed:
            self.port.set_tuning(change.after.tuning)
        if change.params_changed:
            self.port.set_params(change.after.params)
        self.pending = True
        self.message = Text(change.what, style="green")
        snap = self.port.latest()
        self.oplog.write("tuning", t_s=snap.t_s if snap else None, tick=snap.tick if snap else None, what=change.what,
                         fields=[list(f) for f in change.fields],
                         settings=settings_record(change.after.tuning, change.after.params))
        self.log_line(f"tuning: {change.what}")
        self._show_tuning()
        self.post_message(TuningChanged(change))

    def _refuse(self, exc: Exception) -> None:
        self.message = Text(f"refused: {exc}", style="bold red")
        self.log_line(f"refused: {exc}", "red")
        self.app.bell()
        self._show_tuning()

    def action_select_field(self, delta: int) -> None:
        self.editor.select(delta)
        self._show_tuning()

    def action_step(self, direction: int, coarse: int) -> None:
        try:
            self._apply(self.editor.step(self.editor.field.key, direction, coarse=bool(coarse)))
        except InvalidValue as exc:
            self._refuse(exc)

    def action_alpha(self, direction: int, coarse: int) -> None:
        try:
            self._apply(self.editor.step("alpha", direction, coarse=bool(coarse)))
        except InvalidValue as exc:
            self._refuse(exc)

    def action_preset(self, name: str) -> None:
        try:
            self._apply(self.editor.preset(name))
        except InvalidValue as exc:
            self._refuse(exc)

    def action_undo(self) -> None:
        change = self.editor.undo()
        if change is None:
            self.message = "nothing to undo"
            self._show_tuning()
            return
        self._apply(change)

    def action_type_value(self) -> None:
        spec = self.editor.field

        def check(text: str) -> float:
            value = parse_value(text, spec.label, spec.choices)
            with_value(self.editor.settings, spec.key, value)  # raises InvalidValue (a ValueError)
            return value

        def done(value: float | None) -> None:
            if value is None:
                self.message = "typing cancelled"
                self._show_tuning()
                return
            self._apply(self.editor.set(spec.key, value))

        current = spec.text(field_value(self.editor.settings, spec.key))
        what = (", ".join(spec.choices) if spec.choices else
                f"{spec.unit or 'no unit'}, {spec.minimum:g}..{spec.maximum:g}" + (", 0: off" if spec.optional else ""))
        self.app.push_screen(ValuePrompt(f"{spec.label} ({what})", "" if current == "off" else current, check), done)

    # ------------------------------------------------------------------ pre-flight override
    def action_override_preflight(self) -> None:
        snap = self.port.latest()
        report = snap.preflight if snap is not None else None
        why = report.describe() if report is not None and report.verdicts else "pre-flight not checked yet"
        verb = FLEET["override_preflight"]

        def done(confirmed: bool | None) -> None:
            if confirmed:
                self._launch(verb, {"confirm": True}, None)
            else:
                self.log_line("pre-flight override cancelled: OVERRIDE was not typed; nothing sent", "yellow")
        self.app.push_screen(PreflightOverrideConfirm(why), done)

    # ------------------------------------------------------------------ keyboard operator
    def _keyboard(self) -> object | None:
        source = self.port.source
        if source is not None and source.kind == "keyboard":
            return source.source
        return None

    def _operator_yaw_deg(self) -> float:
        """The operator table's yaw (the keyboard hands' forward), 0 when the port has none."""
        op = getattr(getattr(self.port, "config", None), "operator", None) or {}
        return float(op.get("yaw_deg", 0.0))

    def _need_keyboard(self) -> object | None:
        kb = self._keyboard()
        if kb is None:
            kind = self.port.source.kind if self.port.source is not None else "none"
            self.message = f"the operator is '{kind}', not the keyboard: hand keys do nothing"
            self._show_tuning()
        return kb

    def _hand(self, verb: str, hand: str, **kwargs: int) -> bool:
        """Call the keyboard source's ``verb`` on ``hand`` and write the key to the operator log
        (``kind: hand``: the keys side file of a flight, beside the samples in inputs.jsonl)."""
        kb = self._need_keyboard()
        if kb is None:
            return False
        getattr(kb, verb)(hand, **kwargs)
        snap = self.port.latest()
        self.oplog.write("hand", t_s=snap.t_s if snap else None, tick=snap.tick if snap else None, verb=verb,
                         hand=hand, **kwargs)
        return True

    def action_hand_select(self) -> None:
        if self._need_keyboard() is not None:
            self.active_hand = "right" if self.active_hand == "left" else "left"
            snap = self.port.latest()
            self.oplog.write("hand", t_s=snap.t_s if snap else None, tick=snap.tick if snap else None, verb="select",
                             hand=self.active_hand)
            self.log_line(f"active hand: {self.active_hand}")

    def action_hand_move(self, forward: int, right: int, up: int) -> None:
        self._hand("move", self.active_hand, forward=forward, right=right, up=up)

    def action_hand_rotate(self, yaw: int, pitch: int) -> None:
        self._hand("rotate", self.active_hand, yaw=yaw, pitch=pitch)

    def action_hand_engage(self) -> None:
        if self._hand("toggle", self.active_hand):
            self.log_line(f"{self.active_hand} hand: {self._clutch_word(self.active_hand)}")

    def action_hand_engage_both(self) -> None:
        if self._hand("toggle", "both"):
            self.log_line(f"left hand: {self._clutch_word('left')}, right hand: {self._clutch_word('right')}")

    def _clutch_word(self, hand: str) -> str:
        """What the clutch now is ('engaged (fading in)' / 'free (fading out)'), as the keyboard holds it."""
        kb = self._keyboard()
        state = getattr(kb, "hand_state", None)
        if state is None:
            return "engage toggled"
        return "engaged (fading in)" if state(hand)[2] else "free (fading out)"

    def action_hand_reset(self) -> None:
        self._hand("reset", "both")

    # ------------------------------------------------------------------ map, grid, help
    def action_zoom(self, delta: int) -> None:
        self.query_one(MapPanel).zoom(delta)

    def action_follow(self) -> None:
        self.query_one(MapPanel).toggle_follow()

    def action_select_vehicle(self, delta: int) -> None:
        self.query_one(FleetGrid).move_selection(delta)

    def action_sort_grid(self) -> None:
        grid = self.query_one(FleetGrid)
        grid.worst_first = not grid.worst_first
        snap = self.port.latest()
        if snap is not None:
            grid.update_rows(fleet_rows(snap, self.port.environment))

    def action_screenshot(self) -> None:
        """An SVG of the screen as it is, into the run directory (Textual's own screenshot)."""
        snap = self.port.latest()
        name = f"console-t{snap.t_s:07.1f}.svg" if snap is not None else "console.svg"
        where = self.port.run_dir if self.port.run_dir is not None else None
        path = self.app.save_screenshot(name, str(where) if where is not None else None)
        self.log_line(f"screenshot: {path}")

    def action_help(self) -> None:
        self.app.push_screen(HelpScreen(getattr(self.app, "keymap", {})))
