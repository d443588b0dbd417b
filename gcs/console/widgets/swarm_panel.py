"""Swarm metrics with 60 s sparklines."""

from __future__ import annotations

import math

from textual.app import ComposeResult
from textual.containers import Vertical
from textual.widgets import Label, Sparkline, Static

from ..model import History, SwarmSummary
from ._text import set_text

SERIES = (("p_group", "p_group"), ("m_group", "m_group"), ("min_sep", "min sep"), ("offboard", "in OFFBOARD"))


def _f(x: float, spec: str = ".2f") -> str:
    return format(x, spec) if math.isfinite(x) else "-"


def autonomy_line(s: SwarmSummary) -> str:
    """The science's live figures when the loop has them (turn agreement, intrusion, bound binds:
    issue 18), else the autonomy figures the loop has always had (share and mean |α u|)."""
    live = "   ".join(f"{label} {'–' if v is None else _f(v)}" for label, v in s.live)
    return (live + "   " if live else "") + f"autonomy {_f(s.autonomy_share)}" + (
        "" if live else f"   |α u| mean {_f(s.mean_u)}")


class SwarmPanel(Vertical):
    DEFAULT_CSS = """
    SwarmPanel { height: auto; }
    SwarmPanel .spark-row { height: 1; layout: horizontal; }
    SwarmPanel .spark-row Label { width: 12; }
    SwarmPanel .spark-row Sparkline { width: 1fr; }
    """

    def compose(self) -> ComposeResult:
        yield Static(id="swarm-text")
        for key, label in SERIES:
            with Vertical(classes="spark-row"):
                yield Label(label)
                yield Sparkline([], id=f"spark-{key}")

    def on_mount(self) -> None:
        self.border_title = "swarm (60 s)"

    def update_from(self, s: SwarmSummary, safety_events: int, unsafe_now: int, running: bool,
                    history: History, sparklines: bool = True) -> None:
        c = s.centroid_ned
        text = (f"p_group {_f(s.p_group)}   m_group {_f(s.m_group)}   swarm {'on' if running else 'off'}\n"
                f"centroid N {_f(c[0], '.1f')} E {_f(c[1], '.1f')} D {_f(c[2], '.1f')} m\n"
                f"OFFBOARD {s.n_offboard}/{s.n_vehicles}   members {s.n_members}   "
                f"min sep {_f(s.min_separation_m)} m\n"
                f"safety events {safety_events}" + (f" ({unsafe_now} now)" if unsafe_now else "") +
                f"   tick {s.tick}  t {s.t_s:.1f} s\n" + autonomy_line(s))
        set_text(self.query_one("#swarm-text", Static), text)
        if sparklines:
            for key, _ in SERIES:
                self.query_one(f"#spark-{key}", Sparkline).data = history.values(key)
