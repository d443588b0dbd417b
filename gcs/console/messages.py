"""App-level messages (messages up): what the main screen tells whoever listens."""

from __future__ import annotations

from dataclasses import dataclass

from textual.message import Message

from gcs.loop import GroupResult

from .tuning_edit import Change


@dataclass
class TuningChanged(Message):
    """The operator changed the tuning or the Couzin parameters; ``change`` says what."""

    change: Change


@dataclass
class ActionFinished(Message):
    """A group or one-vehicle action came back with its per-vehicle result table. ``verb`` is a
    key of ``verbs.FLEET`` (``sysid`` None) or of ``verbs.VEHICLE`` (for ``sysid``)."""

    verb: str
    result: GroupResult | None
    error: str = ""
    sysid: int | None = None
