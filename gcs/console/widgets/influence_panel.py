"""The influence panel: each hand's source, tracking, clutch, weight, and the size of |α u|."""

from __future__ import annotations

import numpy as np
from rich.text import Text
from textual.widgets import Static

from gcs.types import ControllerPair

from ..aids_text import direction_name, hand_key_help, plane_offset_text, push_text
from ._text import set_text


class InfluencePanel(Static):
    DEFAULT_CSS = """
    InfluencePanel { height: auto; }
    """

    def on_mount(self) -> None:
        self.border_title = "influence"

    def update_from(self, kind: str, pair: ControllerPair | None, centroid_ned: np.ndarray, mean_u: float,
                    max_u: float, active_hand: str | None, push_ned: np.ndarray | None = None,
                    toward_solid: int = 0, key_yaw_deg: float | None = None) -> None:
        """``key_yaw_deg``: the keyboard operator's yaw (the keys' labels), None for other kinds."""
        out = Text(no_wrap=True, overflow="ellipsis")
        out.append(f"source {kind}" + (f"   active hand {active_hand}" if active_hand else "") + "\n")
        for hand in ("left", "right"):
            pose = getattr(pair, hand) if pair is not None else None
            if pose is None:
                out.append(f"{hand:<5} -\n", style="dim")
                continue
            style = "bold" if pose.active_weight > 0 else "dim"
            out.append(f"{hand:<5} {'tracked' if pose.valid else 'LOST   '} "
                       f"{'ENGAGED' if pose.engaged else 'free   '} w {pose.weight:.2f} "
                       f"normal {direction_name(pose.normal_ned):<4} "
                       f"{plane_offset_text(pose.normal_ned, pose.pos_ned, centroid_ned)}\n", style=style)
            if key_yaw_deg is not None and hand == active_hand and pose.valid:
                out.append(f"  {hand_key_help(pose.normal_ned, key_yaw_deg)}\n", style="italic")
        # the push as the model applied it (after the law's bounds and what walls shed) beside
        # what the hands ask of each agent
        out.append(f"{push_text(push_ned)}  (hands ask |α u| mean {mean_u:.2f}, max {max_u:.2f})",
                   style="bold yellow" if push_ned is not None and np.linalg.norm(push_ned) > 1e-3 else "")
        if toward_solid:
            out.append(f"\n⚠ pulling {toward_solid} agent{'s' * (toward_solid != 1)} toward a wall", style="bold red")
        set_text(self, out)
