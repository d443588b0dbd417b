"""Control messages from a page into the loop's operator: ``xr`` into the ``WebXRSource``,
``gamepad`` into the browser ``GamepadSource`` (docs/web.md, "Page -> server").

One ``InputRouter`` per server. It finds each input behind the loop's source (the console wraps
sources in taps: ``.source`` links), rate-limits each page with its own bucket, validates the
message with the source's own parser, hands it over (one owner at a time, the source decides) and
counts what happened in ``WebStats``. A refusal comes back as ``(code, detail)`` for the page's
``error`` reply; a dropped message over the rate limit gets no reply.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from .policy import RateBucket
from .stats import WebStats

__all__ = ["INPUTS", "InputKind", "InputRouter", "find_input"]


def find_input(source: Any, name: str) -> Any:
    """The source named ``name`` that takes ``push`` behind ``source`` (through ``.source``
    links: the console's tap, a recorder), else None. A source that reads its own device
    (``local_input``: a pad through evdev) ends the search: its input is not the browser's."""
    for _ in range(6):
        if source is None or getattr(source, "local_input", False):
            return None
        if getattr(source, "name", None) == name and hasattr(source, "push"):
            return source
        source = getattr(source, "source", None)
    return None


def _parse_xr(body: Mapping[str, Any]) -> Any:
    from vr_input.webxr import parse_xr_message

    return parse_xr_message(body)


def _parse_pad(body: Mapping[str, Any]) -> Any:
    from vr_input.gamepad import parse_gamepad_message

    return parse_gamepad_message(body)


@dataclass(frozen=True, slots=True)
class InputKind:
    source_name: str  # the operator source's ``name``
    message: str  # the page's message type; "<message>_release" lets go
    parse: Callable[[Mapping[str, Any]], Any]  # raises ValueError naming the field
    stat: str  # prefix of its WebStats counters
    unavailable: str  # the error code when the loop's operator is something else


INPUTS: tuple[InputKind, ...] = (
    InputKind("webxr", "xr", _parse_xr, "xr", "no_webxr_operator"),
    InputKind("gamepad", "gamepad", _parse_pad, "pad", "no_gamepad_operator"),
)


class InputRouter:
    def __init__(self, stats: WebStats, operator_kind: str, sinks: Mapping[str, Any]) -> None:
        self.stats = stats
        self.operator_kind = operator_kind
        self.sinks = {k.message: sinks.get(k.source_name) for k in INPUTS}
        self._kinds = {k.message: k for k in INPUTS}

    def sink(self, source_name: str) -> Any:
        return next((self.sinks[k.message] for k in INPUTS if k.source_name == source_name), None)

    def handle(self, owner: object, msg_type: str, body: Mapping[str, Any], bucket: RateBucket) -> tuple[str, str] | None:
        """Deliver one control message; ``(code, detail)`` when it is refused."""
        kind = self._kinds.get(msg_type.removesuffix("_release"))
        if kind is None:
            return None
        sink = self.sinks[kind.message]
        if msg_type.endswith("_release"):
            if sink is not None:
                sink.release(owner=owner)
            return None
        count = lambda what: setattr(self.stats, f"{kind.stat}_{what}", getattr(self.stats, f"{kind.stat}_{what}") + 1)  # noqa: E731
        if sink is None:
            count("unavailable")
            return kind.unavailable, f"the loop's operator is {self.operator_kind!r}, not {kind.source_name}"
        if not bucket.take():
            count("rate_limited")
            return None
        try:
            value = kind.parse(body)
        except ValueError as exc:
            self.stats.malformed += 1
            count("rejected")
            return "malformed", str(exc)
        if sink.push(value, owner=owner):
            count("accepted")
            return None
        count("busy")
        return "busy", f"another page holds the {kind.source_name} input"

    def release_all(self, owner: object) -> None:
        """A page went away: every input it owned lets go."""
        for sink in self.sinks.values():
            if sink is not None:
                sink.release(owner=owner)
