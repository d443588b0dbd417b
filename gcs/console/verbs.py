"""What the console's action keys do: each verb, whom it is for, which ``LoopPort.act`` verb it
sends and what it asks first. Pure data and small pure functions (no Textual)."""

from __future__ import annotations

import dataclasses
import enum
import math
from dataclasses import dataclass

from gcs.loop import ActionRow

__all__ = ["FLEET", "KILL_WORD", "VEHICLE", "Ask", "Verb", "ack_text", "is_typed_kill", "proof_text"]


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
    # asks with its own typed word (screens/preflight_override.py), not through action_fleet
    Verb("override_preflight", "override_preflight", "pre-flight override"),
    # waves (gcs.loop.waves): planned from the target's groups, else altitude layers; asked y/n
    Verb("land_waves", "land_waves", "land in waves", Ask.YES_NO),
    Verb("rtl_waves", "rtl_waves", "RTL in waves", Ask.YES_NO),
    Verb("abort_waves", "abort_waves", "abort waves"),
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


def proof_text(row: ActionRow) -> str:
    """What proved a vehicle's result, short: ``AUTO_LAND 0.3s`` (the observed change and how long
    after the first send), ``landed``, ``verified``; "" when nothing was awaited."""
    if not row.proof:
        return ""
    what = row.proof.split(", then ")[-1].removeprefix("mode ")
    what = {"on the ground, disarmed": "landed"}.get(what, what)
    after = row.proof_after_s
    return f"{what} {after:.1f}s" if math.isfinite(after) else what


def ack_text(row: ActionRow) -> str:
    """One vehicle's result as the grid and the actions panel print it: ``accepted``,
    ``AUTO_LAND 0.3s`` (the state change that proved it), ``denied``, ``timeout (3 tries)``,
    ``no AUTO_LAND`` (ACCEPTED, but the state never changed), ``not sent``..."""
    if row.ok:
        return proof_text(row) or row.outcome.replace("_", " ")  # accepted, confirmed, overridden
    if row.outcome == "rejected":
        return _SHORT.get(row.detail.strip(), row.detail.strip().lower() or "rejected")
    if row.outcome == "timeout":
        return f"timeout ({row.attempts} tries)" if row.attempts > 1 else "timeout"
    if row.outcome == "not_sent":
        return "not sent"
    if row.outcome == "not_confirmed" and row.proof:
        return "no " + proof_text(dataclasses.replace(row, proof_s=math.nan))
    return row.outcome.replace("_", " ")
