"""Every key of the console, in one table: the screen's bindings and the help screen both come
from here, so the help can never miss a key."""

from __future__ import annotations

from dataclasses import dataclass

from textual.binding import Binding

__all__ = ["GROUPS", "KEYS", "Key", "bindings"]


@dataclass(frozen=True, slots=True)
class Key:
    keys: str  # Textual key names, comma separated
    shown: str  # how the help screen prints them
    action: str
    help: str
    group: str


GROUPS = ("tuning", "actions", "operator (keyboard source)", "map and grid", "console")

KEYS: tuple[Key, ...] = (
    # tuning
    Key("up", "↑", "select_field(-1)", "select the previous tuning field", "tuning"),
    Key("down", "↓", "select_field(1)", "select the next tuning field", "tuning"),
    Key("left,left_square_bracket", "← [", "step(-1,0)", "selected field: fine step down", "tuning"),
    Key("right,right_square_bracket", "→ ]", "step(1,0)", "selected field: fine step up", "tuning"),
    Key("shift+left,left_curly_bracket", "shift+← {", "step(-1,1)", "selected field: coarse step down", "tuning"),
    Key("shift+right,right_curly_bracket", "shift+→ }", "step(1,1)", "selected field: coarse step up", "tuning"),
    Key("minus", "-", "alpha(-1,0)", "α fine step down (0.1)", "tuning"),
    Key("equals_sign", "=", "alpha(1,0)", "α fine step up (0.1)", "tuning"),
    Key("underscore", "_", "alpha(-1,1)", "α coarse step down (1)", "tuning"),
    Key("plus", "+", "alpha(1,1)", "α coarse step up (1)", "tuning"),
    Key("enter", "enter", "type_value", "type a value for the selected field", "tuning"),
    Key("u", "u", "undo", "undo the last tuning change", "tuning"),
    Key("1", "1", "preset('milling')", "preset milling (Δr_o 1, Δr_a 14)", "tuning"),
    Key("2", "2", "preset('parallel')", "preset parallel (Δr_o 12, Δr_a 14)", "tuning"),
    Key("3", "3", "preset('soft')", "preset soft (K 0.5 I, B 0.25 I)", "tuning"),
    Key("4", "4", "preset('stiff')", "preset stiff (K 2 I, B 1 I)", "tuning"),
    # actions
    Key("A", "A", "group('arm_all')", "arm all", "actions"),
    Key("T", "T", "group('takeoff_all')", "take off all (staggered heights)", "actions"),
    Key("S", "S", "group('start_swarm')", "start the swarm (OFFBOARD)", "actions"),
    Key("H", "H", "group('hold_all')", "hold all (leave the swarm, HOLD)", "actions"),
    Key("L", "L", "group('land_all')", "land all", "actions"),
    Key("R", "R", "group('rtl_all')", "return to launch, all", "actions"),
    Key("K", "K", "kill", "kill all: motors off (asks you to type KILL)", "actions"),
    Key("P", "P", "override_preflight", "start despite the pre-flight check (asks you to type OVERRIDE)", "actions"),
    # keyboard operator
    Key("v", "v", "hand_select", "switch the active hand (left/right)", "operator (keyboard source)"),
    Key("w", "w", "hand_move(1,0,0)", "active hand forward", "operator (keyboard source)"),
    Key("s", "s", "hand_move(-1,0,0)", "active hand back", "operator (keyboard source)"),
    Key("a", "a", "hand_move(0,-1,0)", "active hand left", "operator (keyboard source)"),
    Key("d", "d", "hand_move(0,1,0)", "active hand right", "operator (keyboard source)"),
    Key("r", "r", "hand_move(0,0,1)", "active hand up", "operator (keyboard source)"),
    Key("f", "f", "hand_move(0,0,-1)", "active hand down", "operator (keyboard source)"),
    Key("q", "q", "hand_rotate(1,0)", "active hand: yaw left", "operator (keyboard source)"),
    Key("e", "e", "hand_rotate(-1,0)", "active hand: yaw right", "operator (keyboard source)"),
    Key("z", "z", "hand_rotate(0,1)", "active hand: pitch up", "operator (keyboard source)"),
    Key("c", "c", "hand_rotate(0,-1)", "active hand: pitch down", "operator (keyboard source)"),
    Key("g", "g", "hand_engage", "engage/release the active hand", "operator (keyboard source)"),
    Key("b", "b", "hand_engage_both", "engage/release both hands", "operator (keyboard source)"),
    Key("0", "0", "hand_reset", "both hands back to the rest point", "operator (keyboard source)"),
    # map and grid
    Key("greater_than_sign,full_stop", "> .", "zoom(-1)", "map: zoom in", "map and grid"),
    Key("less_than_sign,comma", "< ,", "zoom(1)", "map: zoom out", "map and grid"),
    Key("m", "m", "follow", "map: follow the swarm on/off", "map and grid"),
    Key("o", "o", "sort_grid", "grid: sort worst first / by sysid", "map and grid"),
    # console
    Key("question_mark,f1", "? F1", "help", "this help", "console"),
    Key("ctrl+q", "ctrl+q", "app.quit", "quit (applies the quit policy: land or hold)", "console"),
)


def bindings() -> list[Binding]:
    return [Binding(k.keys, k.action, k.help, show=False, priority=False) for k in KEYS]
