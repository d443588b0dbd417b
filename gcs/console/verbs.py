"""What the console's action keys do: each verb, whom it is for, which ``LoopPort.act`` verb it
sends and what it asks first. Pure data and small pure functions (no Textual)."""

from __future__ import annotations

import enum
from dataclasses import dataclass

from gcs.loop import ActionRow

__all__ = ["FLEET", "KILL_WORD", "VEHICLE", "Ask", "Verb", "ack_text", "is_typed_kill"]


class Ask(enum.StrEnum):
    NOTHING = "nothing"
    YES_NO = "yes/no"  # a modal: y confirms, n or escape cancels
    TYPED = "typed"  # kill: the word (fleet: KILL; one vehicle: its sysid or "kill")


@dataclass(frozen=True, slots=True)
class Verb:
    name: str  # the console's name (keymap actions: fleet('arm_all'), vehicle('land'))
    port_verb: str  # what LoopPort.act is called with
    label: str
    ask: Ask = Ask.NOTHING
    joins: bool = False  # brings vehicles into the air or the swarm: excluded vehicles are left out


FLEET: dict[str, Verb] = {v.name: v for v in (
    Verb("arm_all", "arm_all", "arm all", Ask.YES_NO, joins=True),
    Verb("takeoff_all", "takeoff_all", "take off all", Ask.YES_NO, joins=True),
    Verb("start_swarm", "start_swarm", "start swarm", Ask.YES_NO, joins=True),
    Verb("rtl_all", "rtl_all", "RTL all", Ask.YES_NO),
    Verb("hold_all", "hold_all", "hold all"),
    Verb("land_all", "land_all", "land all"),
    Verb("kill_all", "kill_all", "KILL ALL", Ask.TYPED),
)}

VEHICLE: dict[str, Verb] = {v.name: v for v in (
    Verb("land", "land_all", "land"),
    Verb("hold", "hold_all", "hold"),
    Verb("rtl", "rtl_all", "RTL"),
    Verb("leave", "leave_swarm", "leave swarm"),
    Verb("rejoin", "rejoin_swarm", "rejoin swarm"),
    Verb("kill", "kill_all", "KILL", Ask.TYPED),
)}

KILL_WORD = "KILL"


def is_typed_kill(typed: str, sysid: int | None) -> bool:
    """The fleet-wide kill needs the word KILL; one vehicle's kill its sysid or the word kill (any
    case)."""
    text = typed.strip()
    if sysid is None:
        return text == KILL_WORD
    return text == str(sysid) or text.lower() == "kill"


_SHORT = {"TEMPORARILY_REJECTED": "temp. rejected", "UNSUPPORTED": "unsupported", "DENIED": "denied",
          "FAILED": "failed", "IN_PROGRESS": "in progress", "CANCELLED": "cancelled"}


def ack_text(row: ActionRow) -> str:
    """One vehicle's result as the grid and the actions panel print it: ``accepted``,
    ``denied``, ``timeout (3 tries)``, ``not sent``..."""
    if row.ok:
        return row.outcome.replace("_", " ")  # accepted, confirmed (by HEARTBEAT or state), overridden
    if row.outcome == "rejected":
        return _SHORT.get(row.detail.strip(), row.detail.strip().lower() or "rejected")
    if row.outcome == "timeout":
        return f"timeout ({row.attempts} tries)" if row.attempts > 1 else "timeout"
    if row.outcome == "not_sent":
        return "not sent"
    return row.outcome.replace("_", " ")
