"""Every key of the console, in one table: the bindings (with their ids, which a keymap file
remaps), the footer, the help screen and the table in docs/console.md all come from here, so none
of them can miss a key (``python -m gcs.console.keys_doc`` prints the docs table).

Caps Lock: every letter key is bound in both cases to the same action, so Caps Lock changes
nothing; the fleet-wide actions sit on ctrl+ combinations (the same byte whatever the case), away
from the hand keys, and those that put vehicles in the air or in the swarm ask first.
"""

from __future__ import annotations

from dataclasses import dataclass

from textual.binding import Binding

__all__ = ["GROUPS", "KEYS", "Key", "binding_ids", "bindings", "shown"]


@dataclass(frozen=True, slots=True)
class Key:
    id: str  # binding id: what a keymap file names (docs/console.md)
    keys: str  # Textual key names, comma separated (the default)
    action: str
    help: str
    group: str
    footer: str = ""  # short label: shown in the footer when set
    scope: str = "screen"  # "screen": the main screen's bindings; "grid": the fleet grid's (when focused); "app"


def _both(letter: str) -> str:
    """A letter in both cases: Caps Lock must not change what a key does."""
    return f"{letter},{letter.upper()}"


GROUPS = ("vehicle (the selected row)", "fleet", "tuning", "operator (keyboard source)", "map and grid", "console")
_V, _F, _T, _O, _M, _C = GROUPS

KEYS: tuple[Key, ...] = (
    # one vehicle: the row selected in the fleet grid
    Key("vehicle-next", _both("j"), "select_vehicle(1)", "select the next vehicle (↓ too while the grid has focus)",
        _V, "select"),
    Key("vehicle-previous", _both("k"), "select_vehicle(-1)", "select the previous vehicle (↑ too while the grid has "
        "focus)", _V),
    Key("grid-down", "down", "select(1)", "fleet grid focused (click it or tab): select the next vehicle", _V,
        scope="grid"),
    Key("grid-up", "up", "select(-1)", "fleet grid focused: select the previous vehicle", _V, scope="grid"),
    Key("grid-leave", "escape", "leave_grid", "fleet grid focused: give ↑ ↓ back to the tuning panel", _V,
        scope="grid"),
    Key("vehicle-land", _both("l"), "vehicle('land')", "land the selected vehicle", _V, "land"),
    Key("vehicle-hold", _both("h"), "vehicle('hold')", "hold the selected vehicle (PX4 Hold, out of the swarm set)", _V,
        "hold"),
    Key("vehicle-rtl", _both("n"), "vehicle('rtl')", "return the selected vehicle to launch", _V, "RTL"),
    Key("vehicle-leave", _both("i"), "vehicle('leave')", "the selected vehicle leaves the swarm (PX4 Hold; stays out "
        "until rejoin)", _V, "leave"),
    Key("vehicle-rejoin", _both("p"), "vehicle('rejoin')", "the selected vehicle rejoins the swarm (OFFBOARD again)", _V,
        "rejoin"),
    Key("vehicle-kill", "ctrl+x", "vehicle('kill')", "kill the selected vehicle: motors off (type its sysid or kill)",
        _V, "kill"),
    Key("vehicle-mark", "space", "mark_vehicle", "mark/unmark the selected vehicle (fleet actions go to the marked)", _V),
    # the fleet actions' target and groups
    Key("fleet-target", "slash", "set_target", "fleet actions' target: all, 1-4,7 or a group name",
        _F),
    Key("group-define", _both("y"), "define_group", "name a group: the marked vehicles (or the target)", _F),
    # the whole fleet, or the target (t, or the marked vehicles): a target other than all asks y/n first
    Key("fleet-arm", "ctrl+a", "fleet('arm_all')", "arm all, or the target (asks y/n)", _F, "arm all"),
    Key("fleet-takeoff", "ctrl+t", "fleet('takeoff_all')", "take off all, or the target, staggered heights (asks y/n)", _F,
        "take off"),
    Key("fleet-start", "ctrl+s", "fleet('start_swarm')", "start the swarm: OFFBOARD (asks y/n)", _F, "start"),
    Key("fleet-rtl", "ctrl+r", "fleet('rtl_all')", "return to launch, all or the target (asks y/n)", _F, "RTL all"),
    Key("fleet-hold", "ctrl+o", "fleet('hold_all')", "hold all, or the target (leave the swarm set, PX4 Hold)", _F),
    Key("fleet-land", "ctrl+l", "fleet('land_all')", "land all, or the target", _F),
    Key("fleet-kill", "ctrl+k", "fleet('kill_all')", "kill all, or the target: motors off (type KILL)", _F),
    Key("fleet-land-waves", "ctrl+w", "fleet('land_waves')", "land in waves: by group, else by altitude; each "
        "wave down before the next (y/n)", _F),
    Key("fleet-rtl-waves", "ctrl+e", "fleet('rtl_waves')", "RTL the target in waves, 10 s apart (asks y/n)", _F),
    Key("fleet-abort-waves", "ctrl+b", "fleet('abort_waves')", "abort the waves: send no further wave", _F),
    Key("fleet-preflight-override", "ctrl+g", "override_preflight",
        "pre-flight override: go although a vehicle would not fail safe (type OVERRIDE)", _F),
    # tuning
    Key("tuning-previous", "up", "select_field(-1)", "select the previous tuning field", _T),
    Key("tuning-next", "down", "select_field(1)", "select the next tuning field", _T),
    Key("tuning-fine-down", "left,left_square_bracket", "step(-1,0)", "selected field: fine step down", _T),
    Key("tuning-fine-up", "right,right_square_bracket", "step(1,0)", "selected field: fine step up", _T),
    Key("tuning-coarse-down", "shift+left,left_curly_bracket", "step(-1,1)", "selected field: coarse step down", _T),
    Key("tuning-coarse-up", "shift+right,right_curly_bracket", "step(1,1)", "selected field: coarse step up", _T),
    Key("alpha-fine-down", "minus", "alpha(-1,0)", "α fine step down (0.1)", _T),
    Key("alpha-fine-up", "equals_sign", "alpha(1,0)", "α fine step up (0.1)", _T),
    Key("alpha-coarse-down", "underscore", "alpha(-1,1)", "α coarse step down (1)", _T),
    Key("alpha-coarse-up", "plus", "alpha(1,1)", "α coarse step up (1)", _T),
    Key("tuning-type", "enter", "type_value", "type a value for the selected field", _T),
    Key("tuning-undo", _both("u"), "undo", "undo the last tuning change", _T),
    Key("preset-milling", "1", "preset('milling')", "preset milling (Δr_o 1, Δr_a 14)", _T),
    Key("preset-parallel", "2", "preset('parallel')", "preset parallel (Δr_o 12, Δr_a 14)", _T),
    Key("preset-soft", "3", "preset('soft')", "preset soft (K 0.5 I, B 0.25 I)", _T),
    Key("preset-stiff", "4", "preset('stiff')", "preset stiff (K 2 I, B 1 I)", _T),
    # keyboard operator
    Key("hand-switch", _both("v"), "hand_select", "switch the active hand (left/right)", _O),
    Key("hand-forward", _both("w"), "hand_move(1,0,0)", "active hand forward", _O),
    Key("hand-back", _both("s"), "hand_move(-1,0,0)", "active hand back", _O),
    Key("hand-left", _both("a"), "hand_move(0,-1,0)", "active hand left", _O),
    Key("hand-right", _both("d"), "hand_move(0,1,0)", "active hand right", _O),
    Key("hand-up", _both("r"), "hand_move(0,0,1)", "active hand up", _O),
    Key("hand-down", _both("f"), "hand_move(0,0,-1)", "active hand down", _O),
    Key("hand-yaw-left", _both("q"), "hand_rotate(1,0)", "active hand: yaw left", _O),
    Key("hand-yaw-right", _both("e"), "hand_rotate(-1,0)", "active hand: yaw right", _O),
    Key("hand-pitch-up", _both("z"), "hand_rotate(0,1)", "active hand: pitch up", _O),
    Key("hand-pitch-down", _both("c"), "hand_rotate(0,-1)", "active hand: pitch down", _O),
    Key("hand-engage", _both("g"), "hand_engage", "engage/release the active hand", _O),
    Key("hands-engage", _both("b"), "hand_engage_both", "engage/release both hands", _O),
    Key("hands-reset", "0", "hand_reset", "both hands back to the rest point", _O),
    # map and grid
    Key("map-zoom-in", "greater_than_sign,full_stop", "zoom(-1)", "map: zoom in", _M),
    Key("map-zoom-out", "less_than_sign,comma", "zoom(1)", "map: zoom out", _M),
    Key("map-follow", _both("m"), "follow", "map: follow the swarm on/off", _M),
    Key("grid-sort", _both("o"), "sort_grid", "grid: sort worst first / by sysid", _M),
    # console
    Key("help", "question_mark,f1", "help", "this help", _C, "help"),
    Key("screenshot", "f12", "screenshot", "save an SVG screenshot of the console into the run directory", _C),
    Key("quit", "ctrl+q", "quit", "quit (applies the quit policy: land or hold)", _C, scope="app"),
)

_SHOWN = {"question_mark": "?", "left_square_bracket": "[", "right_square_bracket": "]", "left_curly_bracket": "{",
          "right_curly_bracket": "}", "slash": "/", "minus": "-", "equals_sign": "=", "underscore": "_", "plus": "+",
          "greater_than_sign": ">", "full_stop": ".", "less_than_sign": "<", "comma": ",", "up": "↑", "down": "↓",
          "left": "←", "right": "→", "shift+left": "shift+←", "shift+right": "shift+→"}


def shown(keys: str) -> str:
    """How a key list is printed for people: ``l`` for ``l,L`` (both cases are bound), ``?`` for
    ``question_mark``."""
    out: list[str] = []
    for key in keys.split(","):
        key = key.strip()
        if len(key) == 1 and key.isupper() and key.lower() in out:
            continue
        out.append(_SHOWN.get(key, key))
    return " ".join(out)


def binding_ids(scope: str | None = None) -> list[str]:
    return [k.id for k in KEYS if scope is None or k.scope == scope]


def bindings(scope: str = "screen") -> list[Binding]:
    return [Binding(k.keys, k.action, k.footer or k.help, show=bool(k.footer), id=k.id, priority=scope == "app")
            for k in KEYS if k.scope == scope]
