"""The pre-flight panel: each vehicle's failsafe parameters and verdict, from the snapshot's
``PreflightReport`` (gcs.loop.preflight). One line per vehicle; a refused vehicle shows why."""

from __future__ import annotations

from rich.text import Text
from textual.widgets import Static

from gcs.loop import PreflightReport

from ._text import set_text

MAX_REFUSED_SHOWN = 3
SHORT = {"COM_OF_LOSS_T": "OF_LOSS_T", "COM_OBL_RC_ACT": "OBL_ACT", "NAV_DLL_ACT": "DLL_ACT", "GF_ACTION": "GF_ACT"}


def preflight_text(report: PreflightReport | None) -> Text:
    if report is None or not report.verdicts:
        return Text("pre-flight: not checked yet (runs on connect and before take-off)", style="grey50")
    bad = report.refused()
    if not bad:
        head = Text(f"{len(report.verdicts)} vehicles fail safe ✓\n", style="green")
    elif report.override:
        head = Text(f"{len(bad)} would not fail safe: OVERRIDDEN by the operator\n", style="bold yellow")
    else:
        head = Text(f"{len(bad)} would not fail safe: swarm start refused (ctrl+g overrides)\n", style="bold red")
    out = head
    # every vehicle's values would not fit beside the grid: the first one's, then only the refused
    shown = [v for v in report.verdicts if not v.ok][:MAX_REFUSED_SHOWN] or list(report.verdicts[:1])
    for v in shown:
        vals = " ".join(f"{SHORT[name]} {'-' if x is None else f'{x:g}'}" for name, x in v.values)
        out.append(f"{v.sysid:>3} {'✓' if v.ok else '✗'} {vals} fence {v.fence}", style="" if v.ok else "red")
        if not v.ok:
            out.append(f"\n      {v.reason}", style="red")
        out.append("\n")
    if len(bad) > len(shown) and bad:
        out.append(f"  … {len(bad) - MAX_REFUSED_SHOWN} more refused (see the event log)\n", style="red")
    out.rstrip()
    return out


class PreflightPanel(Static):
    DEFAULT_CSS = """
    PreflightPanel { height: auto; max-height: 9; border: round $primary 60%; }
    """

    def on_mount(self) -> None:
        self.border_title = "pre-flight"
        set_text(self, preflight_text(None))

    def update_from(self, report: PreflightReport | None) -> None:
        set_text(self, preflight_text(report))
